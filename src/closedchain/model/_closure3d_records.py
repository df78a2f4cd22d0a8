"""The records of :mod:`.closure3d` (private: :mod:`closedchain.model.closure3d` is the API).

:class:`ObjectState3D` (the object's pose and twist in the world) and :class:`TipTerms`
(one arm's tip pose, Jacobian and drift), as :mod:`.closure3d`'s functions build them.
Units: m, s, rad.
"""

from __future__ import annotations

from typing import NamedTuple

from .._types import Vector

__all__ = ["ObjectState3D", "TipTerms"]


class ObjectState3D(NamedTuple):
    """The object in the world (numpy, or CasADi for symbolic joints).

    Attributes
    ----------
    position : ndarray, shape (3,)
        Its frame's origin, m.
    rotation : ndarray, shape (3, 3)
        Object to world coordinates.
    com : ndarray, shape (3,)
        Its centre of mass, m.
    velocity : ndarray, shape (3,)
        The centre of mass's velocity, m/s (None without q_dot).
    angular_velocity : ndarray, shape (3,)
        rad/s (None without q_dot).
    """

    position: Vector
    rotation: Vector
    com: Vector
    velocity: Vector = None
    angular_velocity: Vector = None


class TipTerms(NamedTuple):
    """One arm's tip at (q_i, q_dot_i), CasADi.

    Attributes
    ----------
    position : casadi.SX, shape (3, 1)
        m, world.
    rotation : casadi.SX, shape (3, 3)
        Tip to world coordinates.
    jacobian : casadi.SX, shape (6, n_arm)
        World-aligned (linear; angular).
    drift : casadi.SX, shape (6, 1)
        J_dot q_dot (None without rates).
    """

    position: Vector
    rotation: Vector
    jacobian: Vector
    drift: Vector
