"""Rigid-motion helpers of :mod:`.closure3d` (private): the frame of a point triangle and
the angular velocity of three moving points, on CasADi columns."""

from __future__ import annotations

import casadi as ca
import numpy as np


def _unit(x):
    return x / ca.norm_2(x)


def _triangle(points):
    u1 = _unit(points[1] - points[0])
    n = _unit(ca.cross(u1, points[2] - points[0]))
    return ca.horzcat(u1, ca.cross(n, u1), n)


def _spin(points, rates):
    """The angular velocity w (3, 1) of a rigid motion from three of its points and their
    velocities: with r_i = P_i - P_0 and dv_i = V_i - V_0 = w x r_i (i = 1, 2),
    ``K w = sum r_i x dv_i``, ``K = sum (|r_i|^2 I - r_i r_i^T)`` (positive definite for
    points not on one line), solved by Cramer's rule on K's columns."""
    arms = [(p - points[0], v - rates[0]) for p, v in zip(points[1:], rates[1:])]
    rhs = sum(ca.cross(r, dv) for r, dv in arms)
    columns = [sum(ca.dot(r, r) * ca.DM(np.eye(3)[:, i]) - r * r[i] for r, _ in arms) for i in range(3)]
    det = ca.dot(columns[0], ca.cross(columns[1], columns[2]))
    return (
        ca.vertcat(*(ca.dot(rhs, ca.cross(columns[(i + 1) % 3], columns[(i + 2) % 3])) for i in range(3)))
        / det
    )
