"""Serial arms from URDF files: the description and its dynamics as CasADi graphs.

An :class:`UrdfArm` is data: a URDF file, the chain from ``base_link`` to ``tip_link``
(fixed joints merged, ``locked`` joints held at their values, e.g. a Panda's fingers;
see :mod:`._urdf_parse` for how the tree is reduced), the base's pose in the world and an
optional tip frame in the tip link's frame. It is parsed and checked at construction
(one :class:`~closedchain.errors.UrdfError` line naming the value and what was expected).

Conventions (SI units, world frame, fixed base):

* poses: a position (3,) m and an orientation as a unit quaternion ``(x, y, z, w)``
  (scalar last, as Pinocchio's ``XYZQUATToSE3`` and scipy's ``Rotation.from_quat``);
  ``base_orientation`` rotates base-link coordinates into world coordinates;
* joints ``q`` (n,) in chain order (``arm.joint_names``), rad or m; rates rad/s or m/s;
* Jacobians and drifts are *world-aligned at the tip point* (Pinocchio's
  LOCAL_WORLD_ALIGNED): rows ``(linear (3); angular (3))``, so ``J q_dot`` is the tip
  point's velocity (m/s) and the frame's angular velocity (rad/s), and ``J_dot q_dot`` the
  tip point's classical acceleration and the angular acceleration at ``q_ddot = 0``.

Every dynamics function takes numpy arrays (checked, returns numpy) or CasADi SX/MX
(returns a graph of the same type): one derivation, Featherstone's RNEA and CRBA
(:mod:`._spatial`), for the numbers and for every generated graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._types import Vector
from .._checks import as_vector
from ..errors import ParameterError
from . import _spatial
from ._ops import is_symbolic
from ._urdf_graphs import _columns, _evaluate, _function, _gravity, _mass_matrix, _rnea, _tip
from ._urdf_parse import SerialChain, checked_fields
from ._urdf_records import JointLimits, LinkFrames, TipPose
from ._urdf_robots import (  # noqa: F401
    EXAMPLE_ROBOTS,
    SHIPPED_ROBOTS,
    example_robot_urdf,
    finger_arm,
    panda_arm,
    shipped_urdf,
    ur5_arm,
)

__all__ = [
    "JointLimits",
    "LinkFrames",
    "TipPose",
    "UrdfArm",
    "bias_forces",
    "example_robot_urdf",
    "finger_arm",
    "inverse_dynamics",
    "link_frames",
    "mass_matrix",
    "panda_arm",
    "quaternion_matrix",
    "shipped_urdf",
    "tip_drift",
    "tip_jacobian",
    "tip_pose",
    "ur5_arm",
]

#: Default gravity (world, m/s^2): -z.
GRAVITY = (0.0, 0.0, -9.81)


def quaternion_matrix(quaternion) -> np.ndarray:
    """Rotation matrix of a unit quaternion (scalar last).

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        ``(x, y, z, w)``, unit norm within 1e-9.

    Returns
    -------
    ndarray, shape (3, 3)
        The rotation (rotated-frame coordinates to reference coordinates).

    Raises
    ------
    ParameterError
        The norm is not 1 within 1e-9 (the message gives the value and its norm).
    ShapeError
        Not 4 finite numbers.
    """
    x, y, z, w = as_vector(quaternion, 4, "quaternion (x, y, z, w)")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-9:
        raise ParameterError(
            f"quaternion (x, y, z, w) = {[x, y, z, w]}: expected a unit quaternion (norm {norm:.6g})"
        )
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class UrdfArm:
    """A fixed-base serial arm: the chain ``base_link`` -> ``tip_link`` of a URDF.

    Parsed and checked at construction.

    Parameters
    ----------
    urdf : str or path
        The URDF file.
    base_link, tip_link : str
        The chain's first and last links (URDF names).
    base_position : array_like, shape (3,)
        The base link's origin in the world, m.
    base_orientation : array_like, shape (4,)
        The base link's orientation in the world, unit quaternion ``(x, y, z, w)``.
    locked : mapping or tuple of (str, float)
        Joint name -> value (rad or m, within the joint's limits) for joints held fixed (on
        the chain or on a branch it carries); every other movable joint on a branch below the
        first arm joint must be locked.
    tip_position : array_like, shape (3,)
        The tip frame's origin in the tip link's frame, m.
    tip_orientation : array_like, shape (4,)
        The tip frame's orientation in the tip link's frame, ``(x, y, z, w)``.
    name : str
        A label (non-empty).

    Raises
    ------
    UrdfError
        A missing file, link or joint, or a tree the chain cannot be reduced from.
    ParameterError
        An empty name or link, a malformed ``locked``, a non-unit quaternion.
    ShapeError
        A position or quaternion of the wrong size.
    """

    urdf: str
    base_link: str
    tip_link: str
    base_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    locked: tuple[tuple[str, float], ...] = ()
    tip_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tip_orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    name: str = "arm"
    chain: SerialChain = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for key, value in checked_fields(self, quaternion_matrix).items():
            object.__setattr__(self, key, value)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm's joints (URDF names), base to tip: the order of q."""
        return tuple(body.name for body in self.chain.bodies)

    @property
    def n_joints(self) -> int:
        """The number of arm joints n_arm."""
        return len(self.chain.bodies)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """ "revolute" (continuous included) or "prismatic" per joint."""
        return tuple(body.kind for body in self.chain.bodies)

    @property
    def limits(self) -> JointLimits:
        """The URDF's joint limits (see :class:`JointLimits`)."""
        return JointLimits(
            *(
                np.array([getattr(b, key) for b in self.chain.bodies])
                for key in ("lower", "upper", "velocity", "effort")
            )
        )

    @property
    def mass(self) -> float:
        """Total moving mass (kg): every body after the first arm joint."""
        return float(sum(body.mass for body in self.chain.bodies))

    @property
    def base_rotation(self) -> np.ndarray:
        """The base link's rotation (3, 3) in the world."""
        return quaternion_matrix(self.base_orientation)


def mass_matrix(arm: UrdfArm, q: Vector):
    """Joint-space mass matrix M(q): CRBA (Featherstone 2008, Table 6.2).

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q : array_like, shape (n_arm,)
        Joints, rad or m; numpy (checked) or CasADi SX/MX (a graph back).

    Returns
    -------
    ndarray, shape (n_arm, n_arm)
        kg m^2 for revolute pairs (kg m, kg with prismatic joints).

    Raises
    ------
    ShapeError
        A numeric q of the wrong size.
    ParameterError
        A symbolic q of the wrong size.
    """
    (q,) = _columns(arm, [("q", q)])
    return _mass_matrix(arm, q) if is_symbolic(q) else _evaluate(arm, "mass_matrix", q)[0]


def bias_forces(arm: UrdfArm, q: Vector, q_dot: Vector, *, gravity=GRAVITY):
    """Bias forces h(q, q_dot) = C(q, q_dot) q_dot + g(q), so that ``M q_ddot + h = tau``:
    RNEA with q_ddot = 0 (Featherstone 2008, Table 5.1).

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q, q_dot : array_like, shape (n_arm,)
        Joints (rad or m) and rates (rad/s or m/s); numpy or CasADi.
    gravity : array_like, shape (3,)
        World frame, m/s^2 (default -9.81 z).

    Returns
    -------
    ndarray, shape (n_arm,)
        N m (N for prismatic joints).

    Raises
    ------
    ShapeError
        A numeric argument of the wrong size.
    """
    q, q_dot = _columns(arm, [("q", q), ("q_dot", q_dot)])
    gravity = _gravity(gravity)
    if is_symbolic(q) or is_symbolic(q_dot) or is_symbolic(gravity):
        return _rnea(arm, q, q_dot, None, gravity)
    return _evaluate(arm, "bias", q, q_dot, gravity)[0]


def inverse_dynamics(arm: UrdfArm, q: Vector, q_dot: Vector, q_ddot: Vector, *, gravity=GRAVITY):
    """Joint forces tau = M(q) q_ddot + h(q, q_dot): RNEA (Featherstone 2008, Table 5.1).

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q, q_dot, q_ddot : array_like, shape (n_arm,)
        Joints (rad or m), rates (rad/s or m/s), accelerations (rad/s^2 or m/s^2); numpy or
        CasADi.
    gravity : array_like, shape (3,)
        World frame, m/s^2.

    Returns
    -------
    ndarray, shape (n_arm,)
        N m (N for prismatic joints).

    Raises
    ------
    ShapeError
        A numeric argument of the wrong size.
    """
    q, q_dot, q_ddot = _columns(arm, [("q", q), ("q_dot", q_dot), ("q_ddot", q_ddot)])
    gravity = _gravity(gravity)
    if any(is_symbolic(v) for v in (q, q_dot, q_ddot, gravity)):
        return _rnea(arm, q, q_dot, q_ddot, gravity)
    return _evaluate(arm, "inverse", q, q_dot, q_ddot, gravity)[0]


def tip_pose(arm: UrdfArm, q: Vector) -> TipPose:
    """The tip frame in the world.

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q : array_like, shape (n_arm,)
        Joints, rad or m; numpy or CasADi.

    Returns
    -------
    TipPose
        position (3,) m and rotation (3, 3).
    """
    (q,) = _columns(arm, [("q", q)])
    if is_symbolic(q):
        return TipPose(*_tip(arm, q)[:2])
    return TipPose(*_evaluate(arm, "pose", q))


def link_frames(arm: UrdfArm, q: Vector) -> LinkFrames:
    """Every frame of the chain in the world, by the composition the tip pose uses
    (:func:`._spatial.link_frames`): its last frame is :func:`tip_pose`.

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q : array_like, shape (n_arm,)
        Joints, rad or m.

    Returns
    -------
    LinkFrames
        numpy in, numpy out (:class:`LinkFrames`); CasADi columns in: CasADi matrices,
        positions (3, n_arm + 2), rotations stacked (3 (n_arm + 2), 3), axes (3, n_arm).
    """
    (q,) = _columns(arm, [("q", q)])
    if is_symbolic(q):
        return LinkFrames(*_spatial.link_frames(arm.chain, arm.base_rotation, np.array(arm.base_position), q))
    origins, rotations, axes = (np.array(_function(arm, "frames")(q)[i].full()) for i in range(3))
    return LinkFrames(origins.T, rotations.reshape(-1, 3, 3), axes.T)


def tip_jacobian(arm: UrdfArm, q: Vector):
    """The tip's world-aligned Jacobian at the tip point (Pinocchio's LOCAL_WORLD_ALIGNED).

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q : array_like, shape (n_arm,)
        Joints, rad or m; numpy or CasADi.

    Returns
    -------
    ndarray, shape (6, n_arm)
        Rows (linear m/s; angular rad/s) per unit joint rate.
    """
    (q,) = _columns(arm, [("q", q)])
    return _tip(arm, q)[2] if is_symbolic(q) else _evaluate(arm, "jacobian", q)[0]


def tip_drift(arm: UrdfArm, q: Vector, q_dot: Vector):
    """J_dot(q, q_dot) q_dot, so that the tip's acceleration is ``J q_ddot + J_dot q_dot``
    (the closure's second derivative).

    Parameters
    ----------
    arm : UrdfArm
        The arm.
    q, q_dot : array_like, shape (n_arm,)
        Joints (rad or m) and rates (rad/s or m/s); numpy or CasADi.

    Returns
    -------
    ndarray, shape (6,)
        The tip point's classical acceleration (m/s^2) and the tip frame's angular
        acceleration (rad/s^2), world frame, at q_ddot = 0.
    """
    q, q_dot = _columns(arm, [("q", q), ("q_dot", q_dot)])
    if is_symbolic(q) or is_symbolic(q_dot):
        return _tip(arm, q, q_dot)[3]
    return _evaluate(arm, "drift", q, q_dot)[0]
