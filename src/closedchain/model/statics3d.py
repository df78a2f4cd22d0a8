"""Static torques of a 3-D chain at rest: the load shared by the grasps plus a chosen
internal wrench (the start of a closed-loop run).

At rest (q_dot = 0, no accelerations) the object's Newton-Euler equations
(:mod:`.dynamics3d`) read ``G w = (-m g, 0)`` (the grasps carry the weight, no moment
about the centre of mass), and the internal coordinates are chosen: ``E w = t_d``
(:mod:`.internal3d`). ``[G; E]`` is invertible, so

    w = [G; E]^-1 ((-m g, 0), t_d),     tau_i = h_i(q_i, 0) + J_i^T w_i

(each arm's Lagrange equation ``M_i q_i'' + h_i = tau_i - J_i^T w_i`` at rest; h_i is then
gravity alone).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector
from ._ops import is_symbolic
from .closure3d import object_state_3d
from .internal3d import grasp_matrix_3d, internal_matrix_3d
from .mechanism3d import Mechanism3D
from .urdf import bias_forces, tip_jacobian

__all__ = ["static_torques_3d"]


def static_torques_3d(mechanism: Mechanism3D, q: Vector, internal: Vector = None):
    """Joint torques holding the object at rest with chosen internal coordinates (the module
    docstring's equations).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q : array_like, shape (n_q,)
        A closure-consistent configuration, rad or m; numpy or CasADi.
    internal : array_like, shape (n_int,), optional
        The internal wrench coordinates t_d (N, N m; :mod:`.internal3d`), default zero.

    Returns
    -------
    ndarray, shape (n_q,)
        tau, N m (N for prismatic joints). numpy in, numpy out; CasADi q (or internal) in, an
        SX column out (the same equations: the pre-run checks map it over a path).

    Raises
    ------
    ShapeError
        A numeric q or internal of the wrong size.
    """
    symbolic = is_symbolic(q) or is_symbolic(internal)
    n_int = mechanism.internal_count
    if symbolic:
        q = ca.vec(q) if is_symbolic(q) else ca.DM(as_vector(q, mechanism.joint_count, "q"))
        t_d: Vector = (
            ca.DM.zeros(n_int)
            if internal is None
            else (
                ca.vec(internal) if is_symbolic(internal) else ca.DM(as_vector(internal, n_int, "internal"))
            )
        )
        stack, solve, concat = ca.vertcat, ca.solve, ca.vertcat
    else:
        q = as_vector(q, mechanism.joint_count, "q")
        t_d = np.zeros(n_int) if internal is None else as_vector(internal, n_int, "internal")
        stack, solve = (lambda *m: np.vstack(m)), np.linalg.solve  # type: ignore[assignment]
        concat = lambda *v: np.concatenate(v)  # type: ignore[assignment]  # noqa: E731
    rotation = object_state_3d(mechanism, q).rotation
    rotation = rotation if symbolic else np.asarray(rotation, float)
    stacked = stack(grasp_matrix_3d(mechanism, rotation), internal_matrix_3d(mechanism, rotation))
    load = np.concatenate([-mechanism.object.mass * np.asarray(mechanism.gravity), np.zeros(3)])
    wrenches = solve(stacked, concat(load, t_d))
    tau = []
    for arm, grasp, rows in zip(mechanism.arms, mechanism.grasps, mechanism.constraint_slices()):
        q_i = q[mechanism.joint_slice(arm.name)]
        c = grasp.kind.constraints
        tau.append(
            bias_forces(arm, q_i, np.zeros(arm.n_joints), gravity=mechanism.gravity)
            + tip_jacobian(arm, q_i)[:c, :].T @ wrenches[rows]
        )
    return concat(*tau)
