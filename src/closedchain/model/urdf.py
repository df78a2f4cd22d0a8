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

import functools
import math
from dataclasses import dataclass, field
from importlib import metadata, resources
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector
from ..errors import MissingDependencyError, ParameterError, UrdfError
from . import _spatial
from ._ops import is_symbolic
from ._urdf_parse import SerialChain, parse_chain

__all__ = ["JointLimits", "LinkFrames", "TipPose", "UrdfArm", "bias_forces", "example_robot_urdf",
           "finger_arm", "inverse_dynamics", "link_frames", "mass_matrix", "panda_arm",
           "quaternion_matrix", "shipped_urdf", "tip_drift", "tip_jacobian", "tip_pose", "ur5_arm"]

#: Default gravity (world, m/s^2): -z.
GRAVITY = (0.0, 0.0, -9.81)


def quaternion_matrix(quaternion) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``(x, y, z, w)`` (scalar last); raises
    a one-line :class:`ParameterError` unless its norm is 1 within 1e-9."""
    x, y, z, w = as_vector(quaternion, 4, "quaternion (x, y, z, w)")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-9:
        raise ParameterError(f"quaternion (x, y, z, w) = {[x, y, z, w]}: expected a unit "
                             f"quaternion (norm {norm:.6g})")
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class JointLimits(NamedTuple):
    """The URDF's limits per joint (n,) each, in chain order: ``lower``, ``upper`` (rad or
    m; +-inf for a continuous joint), ``velocity`` (rad/s or m/s), ``effort`` (N m or N);
    +inf where the file gives none."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class LinkFrames(NamedTuple):
    """Every frame of the chain in the world, base to tip (n + 2 of them: the base link's,
    each joint's after its motion - the URDF child link's frame, fixed joints merged - and
    the tip frame): ``positions`` (n + 2, 3) m, ``rotations`` (n + 2, 3, 3) (frame
    coordinates to world coordinates), ``axes`` (n, 3) each joint's unit axis in the
    world."""

    positions: np.ndarray
    rotations: np.ndarray
    axes: np.ndarray


class TipPose(NamedTuple):
    """The tip frame in the world: ``position`` (3,) m and ``rotation`` (3, 3) (tip-frame
    coordinates to world coordinates); CasADi expressions for symbolic joints."""

    position: Vector
    rotation: Vector


@dataclass(frozen=True)
class UrdfArm:
    """A fixed-base serial arm: the chain ``base_link`` -> ``tip_link`` of the URDF at
    ``urdf``.

    base_position (3,) m and base_orientation (4,) unit quaternion (x, y, z, w): the base
    link's frame in the world. locked: joint name -> value (rad or m, within the joint's
    limits) for joints held fixed (on the chain or on a branch it carries); every other
    movable joint on a branch below the first arm joint must be locked. tip_position (3,)
    m and tip_orientation (4,) (x, y, z, w): the tip frame in the tip link's frame.
    name: a label. Parsed and checked at construction.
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
        for key in ("base_link", "tip_link", "name"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise ParameterError(f"{key} = {getattr(self, key)!r}: expected a non-empty "
                                     f"string")
        set_ = functools.partial(object.__setattr__, self)
        set_("urdf", str(self.urdf))
        items = self.locked.items() if isinstance(self.locked, dict) else self.locked
        locked = {}
        for item in items:
            if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)):
                raise ParameterError(f"locked = {self.locked!r}: expected a mapping joint "
                                     f"name -> value")
            locked[item[0]] = float(as_vector([item[1]], 1, f"locked[{item[0]!r}]")[0])
        set_("locked", tuple(sorted(locked.items())))
        for key, size in (("base_position", 3), ("base_orientation", 4), ("tip_position", 3),
                          ("tip_orientation", 4)):
            set_(key, tuple(float(v) for v in as_vector(getattr(self, key), size, key)))
        for key in ("base_orientation", "tip_orientation"):
            try:
                quaternion_matrix(getattr(self, key))
            except ParameterError as error:
                raise ParameterError(f"{key}: {error}") from None
        chain = parse_chain(self.urdf, self.base_link, self.tip_link, locked)
        tip = quaternion_matrix(self.tip_orientation)
        set_("chain", SerialChain(chain.bodies, chain.tip_rotation @ tip,
                                  chain.tip_translation + chain.tip_rotation
                                  @ np.array(self.tip_position)))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm's joints (URDF names), base to tip: the order of q."""
        return tuple(body.name for body in self.chain.bodies)

    @property
    def n_joints(self) -> int:
        return len(self.chain.bodies)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """"revolute" (continuous included) or "prismatic" per joint."""
        return tuple(body.kind for body in self.chain.bodies)

    @property
    def limits(self) -> JointLimits:
        """The URDF's joint limits (see :class:`JointLimits`)."""
        return JointLimits(*(np.array([getattr(b, key) for b in self.chain.bodies])
                             for key in ("lower", "upper", "velocity", "effort")))

    @property
    def mass(self) -> float:
        """Total moving mass (kg): every body after the first arm joint."""
        return float(sum(body.mass for body in self.chain.bodies))

    @property
    def base_rotation(self) -> np.ndarray:
        """The base link's rotation (3, 3) in the world."""
        return quaternion_matrix(self.base_orientation)


def _columns(arm: UrdfArm, values):
    """Joint vectors as CasADi columns (symbolic) or checked numpy arrays (n,)."""
    out = []
    for name, value in values:
        if is_symbolic(value):
            if value.shape not in ((arm.n_joints, 1), (1, arm.n_joints)):
                raise ParameterError(f"{name}: expected {arm.n_joints} entries, got shape "
                                     f"{value.shape}")
            out.append(ca.vec(value))
        else:
            out.append(as_vector(value, arm.n_joints, name))
    return out


def _gravity(gravity):
    return gravity if is_symbolic(gravity) else as_vector(gravity, 3, "gravity")


@functools.lru_cache(maxsize=16)
def _symbols(arm: UrdfArm) -> dict:
    """Every quantity's SX graph, built once per arm from shared symbols."""
    n = arm.n_joints
    q, q_dot, q_ddot = (ca.SX.sym(key, n) for key in ("q", "q_dot", "q_ddot"))
    g = ca.SX.sym("g", 3)
    position, rotation, jacobian, drift = _tip(arm, q, q_dot)
    origins, rotations, axes = _spatial.link_frames(arm.chain, arm.base_rotation,
                                                    np.array(arm.base_position), q)
    return dict(q=q, q_dot=q_dot, q_ddot=q_ddot, g=g, mass_matrix=_mass_matrix(arm, q),
                bias=_rnea(arm, q, q_dot, None, g), inverse=_rnea(arm, q, q_dot, q_ddot, g),
                position=position, rotation=rotation, jacobian=jacobian, drift=drift,
                origins=origins, rotations=rotations, axes=axes)


#: quantity -> (its inputs, its outputs) among :func:`_symbols`.
_QUANTITIES = {"mass_matrix": (("q",), ("mass_matrix",)),
               "bias": (("q", "q_dot", "g"), ("bias",)),
               "inverse": (("q", "q_dot", "q_ddot", "g"), ("inverse",)),
               "pose": (("q",), ("position", "rotation")),
               "frames": (("q",), ("origins", "rotations", "axes")),
               "jacobian": (("q",), ("jacobian",)),
               "drift": (("q", "q_dot"), ("drift",))}


@functools.lru_cache(maxsize=64)
def _function(arm: UrdfArm, quantity: str) -> ca.Function:
    """The SX function that evaluates one quantity numerically (CasADi's VM)."""
    graphs = _symbols(arm)
    inputs, outputs = _QUANTITIES[quantity]
    return ca.Function(quantity, [graphs[k] for k in inputs], [graphs[k] for k in outputs])


def _evaluate(arm, quantity, *args):
    result = _function(arm, quantity)(*args)
    if isinstance(result, ca.DM):
        result = [result]
    arrays = [np.array(value.full()) for value in result]
    return [a[:, 0] if a.shape[1] == 1 else a for a in arrays]


def _mass_matrix(arm, q: Vector):
    return _spatial.crba(arm.chain, q)


def _rnea(arm, q: Vector, q_dot: Vector, q_ddot: Vector, gravity):
    return _spatial.bias_and_inverse_dynamics(arm.chain, arm.base_rotation, q, q_dot,
                                              q_ddot, gravity)


def _tip(arm, q: Vector, q_dot: Vector=None):
    return _spatial.tip_kinematics(arm.chain, arm.base_rotation, np.array(arm.base_position),
                                   q, q_dot)


def mass_matrix(arm: UrdfArm, q: Vector):
    """Joint-space mass matrix M(q) (n, n) (kg m^2 for revolute pairs; kg m, kg with
    prismatic joints): CRBA (Featherstone 2008, Table 6.2). q (n,) rad or m."""
    (q,) = _columns(arm, [("q", q)])
    return _mass_matrix(arm, q) if is_symbolic(q) else _evaluate(arm, "mass_matrix", q)[0]


def bias_forces(arm: UrdfArm, q: Vector, q_dot: Vector, *, gravity=GRAVITY):
    """Bias forces h(q, q_dot) = C(q, q_dot) q_dot + g(q) (n,) N m or N, so that
    ``M q_ddot + h = tau``: RNEA with q_ddot = 0 (Featherstone 2008, Table 5.1).
    gravity (3,) m/s^2 in the world frame (default -9.81 z)."""
    q, q_dot = _columns(arm, [("q", q), ("q_dot", q_dot)])
    gravity = _gravity(gravity)
    if is_symbolic(q) or is_symbolic(q_dot) or is_symbolic(gravity):
        return _rnea(arm, q, q_dot, None, gravity)
    return _evaluate(arm, "bias", q, q_dot, gravity)[0]


def inverse_dynamics(arm: UrdfArm, q: Vector, q_dot: Vector, q_ddot: Vector, *, gravity=GRAVITY):
    """Joint forces tau = M(q) q_ddot + h(q, q_dot) (n,) N m or N: RNEA (Featherstone
    2008, Table 5.1). q, q_dot, q_ddot (n,); gravity (3,) m/s^2, world frame."""
    q, q_dot, q_ddot = _columns(arm, [("q", q), ("q_dot", q_dot), ("q_ddot", q_ddot)])
    gravity = _gravity(gravity)
    if any(is_symbolic(v) for v in (q, q_dot, q_ddot, gravity)):
        return _rnea(arm, q, q_dot, q_ddot, gravity)
    return _evaluate(arm, "inverse", q, q_dot, q_ddot, gravity)[0]


def tip_pose(arm: UrdfArm, q: Vector) -> TipPose:
    """The tip frame in the world at q (n,): position (3,) m, rotation (3, 3)."""
    (q,) = _columns(arm, [("q", q)])
    if is_symbolic(q):
        return TipPose(*_tip(arm, q)[:2])
    return TipPose(*_evaluate(arm, "pose", q))


def link_frames(arm: UrdfArm, q: Vector) -> LinkFrames:
    """Every frame of the chain in the world at q (n,) rad or m (:class:`LinkFrames`), by
    the composition the tip pose uses (:func:`._spatial.link_frames`): its last frame is
    :func:`tip_pose`. numpy in, numpy out (CasADi columns in: CasADi matrices, positions
    (3, n + 2), rotations stacked (3 (n + 2), 3), axes (3, n))."""
    (q,) = _columns(arm, [("q", q)])
    if is_symbolic(q):
        return LinkFrames(*_spatial.link_frames(arm.chain, arm.base_rotation,
                                                np.array(arm.base_position), q))
    origins, rotations, axes = (np.array(_function(arm, "frames")(q)[i].full())
                                for i in range(3))
    return LinkFrames(origins.T, rotations.reshape(-1, 3, 3), axes.T)


def tip_jacobian(arm: UrdfArm, q: Vector):
    """The tip's world-aligned Jacobian (6, n) at q (n,): rows (linear m/s; angular rad/s)
    per unit joint rate, at the tip point (Pinocchio's LOCAL_WORLD_ALIGNED)."""
    (q,) = _columns(arm, [("q", q)])
    return _tip(arm, q)[2] if is_symbolic(q) else _evaluate(arm, "jacobian", q)[0]


def tip_drift(arm: UrdfArm, q: Vector, q_dot: Vector):
    """J_dot(q, q_dot) q_dot (6,): the tip point's classical acceleration (m/s^2) and the
    tip frame's angular acceleration (rad/s^2), world frame, at q_ddot = 0; so that the tip's
    acceleration is ``J q_ddot + J_dot q_dot`` (the closure's second derivative)."""
    q, q_dot = _columns(arm, [("q", q), ("q_dot", q_dot)])
    if is_symbolic(q) or is_symbolic(q_dot):
        return _tip(arm, q, q_dot)[3]
    return _evaluate(arm, "drift", q, q_dot)[0]


#: Packaged robots of ``example-robot-data``: name -> path below its ``robots`` folder.
EXAMPLE_ROBOTS = {"panda": "panda_description/urdf/panda.urdf",
                  "ur5": "ur_description/urdf/ur5_robot.urdf"}


def example_robot_urdf(robot: str) -> Path:
    """The path of a URDF shipped by the ``example-robot-data`` package (found through the
    installed distribution, no network): ``robot`` is a name of :data:`EXAMPLE_ROBOTS`
    ("panda", "ur5") or a path below the package's ``robots`` folder. One-line errors for
    a missing package or file."""
    relative = EXAMPLE_ROBOTS.get(robot, robot)
    try:
        files = metadata.distribution("example-robot-data").files or []
    except metadata.PackageNotFoundError:
        raise MissingDependencyError(
            "example-robot-data is not installed: pip install 'closedchain[urdf]'") from None
    suffix = "example-robot-data/robots/" + relative
    for file in files:
        if str(file).replace("\\", "/").endswith(suffix):
            path = Path(file.locate())
            if path.is_file():
                return path
    raise UrdfError(f"robot {robot!r}: no file robots/{relative} in the installed "
                    f"example-robot-data (known names: {', '.join(EXAMPLE_ROBOTS)})")


def panda_arm(*, tip_link: str = "panda_hand", finger_opening: float = 0.0, **options):
    """A Franka Emika Panda (example-robot-data) from ``panda_link0`` to ``tip_link``
    (``panda_hand`` by default; the hand and fingers carried as a rigid load), the two
    finger joints locked at ``finger_opening`` m each (0 to 0.04). ``options``: the other
    :class:`UrdfArm` fields (base pose, tip offset, name)."""
    locked = {"panda_finger_joint1": finger_opening, "panda_finger_joint2": finger_opening}
    return UrdfArm(str(example_robot_urdf("panda")), "panda_link0", tip_link,
                   locked=tuple(locked.items()), **options)


def ur5_arm(*, tip_link: str = "tool0", **options):
    """A Universal Robots UR5 (example-robot-data) from ``base_link`` to ``tip_link``
    (``tool0`` by default). ``options``: the other :class:`UrdfArm` fields."""
    return UrdfArm(str(example_robot_urdf("ur5")), "base_link", tip_link, **options)


#: Robots whose URDF closedchain ships (package data ``closedchain/robots``): name -> file.
SHIPPED_ROBOTS = {"finger": "finger3.urdf"}


def shipped_urdf(robot: str) -> Path:
    """The path of a URDF shipped with closedchain (:data:`SHIPPED_ROBOTS`: "finger"),
    found through the installed package (``importlib.resources``, no network)."""
    if robot not in SHIPPED_ROBOTS:
        raise UrdfError(f"robot {robot!r}: not shipped with closedchain (expected one of "
                        f"{', '.join(SHIPPED_ROBOTS)})")
    path = Path(str(resources.files("closedchain").joinpath("robots", SHIPPED_ROBOTS[robot])))
    if not path.is_file():
        raise UrdfError(f"robot {robot!r}: {path} is missing from the installed closedchain")
    return path


def finger_arm(**options):
    """closedchain's 3-DOF finger (``robots/finger3.urdf``: abduction, proximal and distal
    flexion; aluminium capsule links, 78 g moving) from ``palm`` to ``fingertip`` (the
    apex of the distal link, 0.108 m above the palm at q = 0, the knuckle 0.09 m out on
    the palm's x axis). ``options``: the other :class:`UrdfArm` fields (base pose: the
    palm's; tip offset; name)."""
    return UrdfArm(str(shipped_urdf("finger")), "palm", "fingertip", **options)
