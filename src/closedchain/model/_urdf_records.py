"""The records of :mod:`.urdf` (private: :mod:`closedchain.model.urdf` is the API).

:class:`JointLimits` (the URDF's limits per joint), :class:`LinkFrames` (every frame of the
chain in the world) and :class:`TipPose` (the tip frame), as :mod:`.urdf`'s functions
return them. SI units (m, rad, s, N, N m).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._types import Vector

__all__ = ["JointLimits", "LinkFrames", "TipPose"]


class JointLimits(NamedTuple):
    """The URDF's limits per joint, in chain order.

    Attributes
    ----------
    lower, upper : ndarray, shape (n_arm,)
        Position limits, rad or m; +-inf for a continuous joint.
    velocity : ndarray, shape (n_arm,)
        Rate limits, rad/s or m/s; +inf where the file gives none.
    effort : ndarray, shape (n_arm,)
        Force limits, N m or N; +inf where the file gives none.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class LinkFrames(NamedTuple):
    """Every frame of the chain in the world, base to tip.

    n_arm + 2 frames: the base link's, each joint's after its motion (the URDF child link's
    frame, fixed joints merged) and the tip frame.

    Attributes
    ----------
    positions : ndarray, shape (n_arm + 2, 3)
        The frames' origins, m.
    rotations : ndarray, shape (n_arm + 2, 3, 3)
        Frame coordinates to world coordinates.
    axes : ndarray, shape (n_arm, 3)
        Each joint's unit axis in the world.
    """

    positions: np.ndarray
    rotations: np.ndarray
    axes: np.ndarray


class TipPose(NamedTuple):
    """The tip frame in the world (CasADi expressions for symbolic joints).

    Attributes
    ----------
    position : ndarray, shape (3,)
        The tip point, m.
    rotation : ndarray, shape (3, 3)
        Tip-frame coordinates to world coordinates.
    """

    position: Vector
    rotation: Vector
