"""A planar closed chain described as data: arms, an object, grasps, gravity.

Conventions (SI units; the plane is x-y, gravity along -y, angles counter-clockwise):

* An :class:`Arm` is a serial chain of revolute joints from a base at ``base`` with
  its x axis at ``base_angle``. Joint k turns link k relative to link k-1 (link 0 is
  the base frame): the absolute angle of link k is
  ``theta_k = base_angle + sum_{j <= k} (q_j + offset_j)``. Link k runs from joint k
  to joint k+1 (the last link ends at the arm's tip), ``length`` along its own x axis.
  Its centre of mass sits at ``com`` in the link frame (default: mid-link) with
  inertia ``inertia`` about it (kg m^2, about z).
* The object is a :class:`PointObject` (pose = position, 2 coordinates) or a
  :class:`RigidObject` (pose = position of its frame origin and its angle, 3
  coordinates; centre of mass ``com`` in the object frame).
* A :class:`Grasp` joins one arm's tip to a point of the object (object frame):
  ``pin`` - a revolute pair, 2 constraints, it transmits a force; ``rigid`` - a weld, 3
  constraints, force and moment; the tip angle is then the object angle + ``angle``.
* ``elbow`` of an arm (+1 or -1) chooses its assembly mode: the sign of the angle
  between the two segments of the arm's closed-form inverse kinematics (for a 2-R
  arm, the sign of its elbow angle q2).

Checked at construction (a one-line :class:`ParameterError` naming key and value):
positive lengths, non-negative link masses and inertias, a positive object mass (and
inertia), grasps of existing arms (one per arm) of kinds the object can take, enough
joints per arm for its grasp (a redundant arm's inertia invertible), the mobility.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .._checks import as_vector, non_negative, positive
from ..errors import ParameterError
from ._ops import is_symbolic

__all__ = ["Arm", "Grasp", "GraspKind", "JointRef", "Link", "Mechanism", "PointObject",
           "RigidObject", "as_mechanism"]


class GraspKind(str, Enum):
    """How a tip holds the object: ``PIN`` (force, 2 constraints) or ``RIGID`` (force and
    moment, 3 constraints)."""

    PIN = "pin"
    RIGID = "rigid"

    @property
    def constraints(self) -> int:
        return 2 if self is GraspKind.PIN else 3


def _pair(value, name: str) -> tuple[float, float]:
    return tuple(float(v) for v in as_vector(value, 2, name))


def _angle(value, name: str) -> float:
    return float(as_vector([value], 1, name)[0]) if not isinstance(value, bool) else _bad(
        name, value, "an angle (rad)")


def _bad(name, value, expected):
    raise ParameterError(f"{name} = {value!r}: expected {expected}")


def _mass(value, name: str, *, allow_zero: bool):
    """A mass (kg): a number, or a CasADi/sympy symbol (runtime inputs of generated code)."""
    if is_symbolic(value):
        if value.is_constant():                 # SX(3.0), sympy.Integer(3): a number in disguise
            _mass(float(value), name, allow_zero=allow_zero)
        return value
    return non_negative(value, name, "kg") if allow_zero else positive(value, name, "kg")


@dataclass(frozen=True)
class Link:
    """One link: ``length`` (m, joint axis to the next joint axis or tip), ``mass`` (kg,
    0 for the paper's massless links), ``com`` (m, centre of mass in the link frame;
    default ``(length / 2, 0)``) and ``inertia`` (kg m^2 about the centre of mass)."""

    length: float
    mass: float = 0.0
    com: tuple[float, float] | None = None
    inertia: float = 0.0

    def __post_init__(self):
        length = positive(self.length, "length", "m")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "mass", _mass(self.mass, "mass", allow_zero=True))
        object.__setattr__(self, "com", (length / 2.0, 0.0) if self.com is None
                           else _pair(self.com, "com"))
        object.__setattr__(self, "inertia", non_negative(self.inertia, "inertia", "kg m^2"))


@dataclass(frozen=True)
class Arm:
    """A planar serial chain of revolute joints (see the module docstring).

    name: unique label (used by grasps and in joint names ``name.k``, k from 1).
    links: one :class:`Link` per joint, base to tip. base (2,) m; base_angle rad.
    joint_offsets: rad per joint (default zeros). joint_limits: (low, high) rad per joint
    or None (unlimited). elbow: +1 or -1, the assembly mode of the inverse kinematics.
    """

    name: str
    links: tuple[Link, ...]
    base: tuple[float, float] = (0.0, 0.0)
    base_angle: float = 0.0
    joint_offsets: tuple[float, ...] | None = None
    joint_limits: tuple[tuple[float, float], ...] | None = None
    elbow: int = 1

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "." in self.name:
            _bad("arm name", self.name, "a non-empty string without '.'")
        where = f"arm {self.name!r}"
        links = tuple(self.links) if isinstance(self.links, (list, tuple)) else None
        if not links or not all(isinstance(link, Link) for link in links):
            _bad(f"{where} links", self.links, "a non-empty sequence of Link")
        n = len(links)
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "base", _pair(self.base, f"{where} base"))
        object.__setattr__(self, "base_angle", _angle(self.base_angle, f"{where} base_angle"))
        offsets = (0.0,) * n if self.joint_offsets is None else self.joint_offsets
        object.__setattr__(self, "joint_offsets", tuple(
            float(v) for v in as_vector(offsets, n, f"{where} joint_offsets")))
        if self.joint_limits is not None:
            limits = np.asarray(self.joint_limits, dtype=float)
            if limits.shape != (n, 2) or not np.all(limits[:, 0] < limits[:, 1]):
                _bad(f"{where} joint_limits", self.joint_limits,
                     f"{n} pairs (low, high) rad with low < high")
            object.__setattr__(self, "joint_limits", tuple(map(tuple, limits.tolist())))
        if isinstance(self.elbow, bool) or self.elbow not in (-1, 1):
            _bad(f"{where} elbow", self.elbow, "-1 or 1")
        object.__setattr__(self, "elbow", int(self.elbow))

    @property
    def joint_count(self) -> int:
        return len(self.links)

    @property
    def reach(self) -> float:
        """Largest distance (m) from the base to the tip: the sum of the link lengths."""
        return float(sum(link.length for link in self.links))


@dataclass(frozen=True)
class PointObject:
    """A point mass ``mass`` (kg); its pose is its position (x, y)."""

    mass: float = 10.0

    def __post_init__(self):
        object.__setattr__(self, "mass", _mass(self.mass, "object mass", allow_zero=False))

    pose_size = 2


@dataclass(frozen=True)
class RigidObject:
    """A rigid body: ``mass`` (kg), ``inertia`` (kg m^2, about its centre of mass) and
    ``com`` (m, centre of mass in the object frame). Pose: (x, y, angle) of its frame."""

    mass: float
    inertia: float
    com: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "mass", _mass(self.mass, "object mass", allow_zero=False))
        object.__setattr__(self, "inertia", positive(self.inertia, "object inertia", "kg m^2"))
        object.__setattr__(self, "com", _pair(self.com, "object com"))

    pose_size = 3


@dataclass(frozen=True)
class Grasp:
    """``arm``'s tip holds the object at ``point`` (m, object frame) by a ``kind`` pair;
    a rigid grasp fixes the tip angle at the object angle + ``angle`` (rad)."""

    arm: str
    point: tuple[float, float] = (0.0, 0.0)
    kind: GraspKind = GraspKind.PIN
    angle: float = 0.0

    def __post_init__(self):
        try:
            kind = GraspKind(self.kind)
        except ValueError:
            _bad(f"grasp of {self.arm!r} kind", self.kind, "'pin' or 'rigid'")
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "point", _pair(self.point, f"grasp of {self.arm!r} point"))
        object.__setattr__(self, "angle", _angle(self.angle, f"grasp of {self.arm!r} angle"))


@dataclass(frozen=True)
class JointRef:
    """One joint: ``arm`` name and 1-based ``index`` along it (written ``arm.index``)."""

    arm: str
    index: int

    def __str__(self) -> str:
        return f"{self.arm}.{self.index}"

    @classmethod
    def parse(cls, text) -> "JointRef":
        if isinstance(text, JointRef):
            return text
        parts = str(text).rsplit(".", 1)
        if len(parts) != 2 or not parts[1].isdigit():
            _bad("joint", text, "'arm.k' (an arm name and a 1-based joint number)")
        return cls(parts[0], int(parts[1]))


@dataclass(frozen=True)
class Mechanism:
    """A planar closed chain (frozen): ``arms``, ``object``, ``grasps`` (one per arm),
    ``gravity`` (m/s^2 along -y), the ``self_motion`` joints (names ``arm.k``: the chain's
    extra mobility beyond the object's pose, one joint per surplus degree of freedom),
    and ``coordinates``: the independent coordinates the reduced plant integrates -
    None for the object pose plus the self-motion joints, or an arm's name for that
    arm's joints (the arm must fix the object's pose alone, as the paper's left arm).
    """

    arms: tuple[Arm, ...]
    object: PointObject | RigidObject
    grasps: tuple[Grasp, ...]
    gravity: float = 9.81
    self_motion: tuple[str, ...] = ()
    coordinates: str | None = None
    name: str = field(default="mechanism", compare=False)
    _index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        arms, grasps = tuple(self.arms), tuple(self.grasps)
        if not arms or not all(isinstance(a, Arm) for a in arms):
            _bad("arms", self.arms, "a non-empty sequence of Arm")
        if not isinstance(self.object, (PointObject, RigidObject)):
            _bad("object", self.object, "a PointObject or a RigidObject")
        if not all(isinstance(g, Grasp) for g in grasps):
            _bad("grasps", self.grasps, "a sequence of Grasp")
        names = [a.name for a in arms]
        for name in names:
            if names.count(name) > 1:
                _bad("arm name", name, "unique arm names")
        object.__setattr__(self, "arms", arms)
        object.__setattr__(self, "grasps", grasps)
        object.__setattr__(self, "gravity", non_negative(self.gravity, "gravity", "m/s^2"))
        object.__setattr__(self, "_index", {a.name: i for i, a in enumerate(arms)})
        self._check_grasps()
        motion = tuple(str(JointRef.parse(j)) for j in self.self_motion)
        object.__setattr__(self, "self_motion", motion)
        for joint in motion:
            self.joint_index(joint)
            if motion.count(joint) > 1:
                _bad("self_motion", list(motion), "distinct joints")
        surplus = self.mobility - self.object.pose_size
        if surplus < 0:
            raise ParameterError(
                f"mobility = {self.mobility}: the grasps leave the chain fewer degrees of freedom "
                f"than the object's {self.object.pose_size} pose coordinates (over-constrained)")
        if len(motion) != surplus:
            raise ParameterError(
                f"self_motion = {list(motion)}: the chain has mobility {self.mobility}, "
                f"{surplus} more than the object's pose; expected {surplus} self-motion "
                f"joint(s) so that the actuators ({self.joint_count}) equal the outputs")
        for arm in arms:
            free = arm.joint_count - sum(1 for j in motion if j.split(".")[0] == arm.name)
            need = self.grasp_of(arm.name).kind.constraints
            if free != need:
                raise ParameterError(
                    f"self_motion = {list(motion)}: arm {arm.name!r} keeps {free} joint(s) "
                    f"free for its {self.grasp_of(arm.name).kind.value} grasp, which needs "
                    f"exactly {need}; name {arm.joint_count - need} of its joints")
        self._check_coordinates()
        self._check_redundant_inertia()

    def _check_redundant_inertia(self) -> None:
        """A redundant arm's joint-space inertia must be invertible: its self-motion is
        driven through M_i^-1 (``model/dynamics.py``), so massless links leave it undefined.
        Checked at a generic configuration (0.3 + 0.7 k rad at joint k)."""
        from .planar import ArmState
        for arm in self.arms:
            if arm.joint_count == self.grasp_of(arm.name).kind.constraints or any(
                    is_symbolic(x) for link in arm.links for x in (link.mass, link.inertia)):
                continue
            q = 0.3 + 0.7 * np.arange(arm.joint_count)
            eig = np.linalg.eigvalsh(np.array(ArmState(arm, q, 0.0 * q).dynamics_terms(0.0)[0],
                                              dtype=float))
            if eig[0] <= 1e-12 * max(eig[-1], 1e-300):
                grasp = self.grasp_of(arm.name).kind.value
                raise ParameterError(f"arm {arm.name!r}: {arm.joint_count} joints for a {grasp} "
                                     "grasp (redundant) but its links' inertia matrix is singular "
                                     f"(smallest eigenvalue {eig[0]:.3g} kg m^2): expected links "
                                     "with mass or inertia (the self-motion needs it)")

    def _check_grasps(self) -> None:
        held = {}
        for grasp in self.grasps:
            if grasp.arm not in self._index:
                _bad("grasp arm", grasp.arm, f"one of the arms {list(self._index)}")
            if grasp.arm in held:
                _bad("grasp arm", grasp.arm, "one grasp per arm (the tip holds one point)")
            held[grasp.arm] = grasp
        for arm in self.arms:
            if arm.name not in held:
                raise ParameterError(f"arm {arm.name!r} holds nothing: every arm must grasp "
                                     "the object (a free arm is not part of the closed chain)")
            need = held[arm.name].kind.constraints
            if arm.joint_count < need:
                raise ParameterError(
                    f"arm {arm.name!r} has {arm.joint_count} joint(s), but its "
                    f"{held[arm.name].kind.value} grasp constrains {need}: expected at least "
                    f"{need} joints")
        if isinstance(self.object, PointObject):
            for grasp in self.grasps:
                if grasp.kind is not GraspKind.PIN:
                    _bad(f"grasp of {grasp.arm!r} kind", grasp.kind.value,
                         "'pin' on a point object (a point mass takes no moment)")
                if grasp.point != (0.0, 0.0):
                    _bad(f"grasp of {grasp.arm!r} point", list(grasp.point),
                         "(0, 0) on a point object")
        elif not any(g.kind is GraspKind.RIGID for g in self.grasps):
            points = {g.point for g in self.grasps}
            if len(points) < 2:
                raise ParameterError(
                    "grasps: a rigid object held by pins needs at least two distinct grasp "
                    f"points (got {sorted(points)}); its rotation is otherwise free")

    def _check_coordinates(self) -> None:
        if self.coordinates is None:
            return
        arm = self.arm(self.coordinates)
        grasp = self.grasp_of(arm.name)
        if grasp.kind.constraints != self.object.pose_size or any(
                j.split(".")[0] == arm.name for j in self.self_motion):
            _bad("coordinates", self.coordinates,
                 "None or an arm whose grasp alone fixes the object's pose (a pin on a point "
                 "object, a rigid grasp on a rigid object) and has no self-motion joint")

    # ----------------------------------------------------------------- layout
    @property
    def joint_count(self) -> int:
        """n_q: all arm joints (= the actuators)."""
        return sum(a.joint_count for a in self.arms)

    @property
    def constraint_count(self) -> int:
        """n_c: the grasps' constraints (2 per pin, 3 per rigid grasp)."""
        return sum(g.kind.constraints for g in self.grasps)

    @property
    def mobility(self) -> int:
        """Degrees of freedom of the closed chain: n_q + pose size - n_c (independent
        constraints assumed; a degenerate grasp is caught where the matrices lose rank)."""
        return self.joint_count + self.object.pose_size - self.constraint_count

    @property
    def internal_count(self) -> int:
        """Internal-wrench coordinates: n_c - pose size (the grasp matrix's null space)."""
        return self.constraint_count - self.object.pose_size

    def arm(self, name: str) -> Arm:
        if name not in self._index:
            _bad("arm", name, f"one of {list(self._index)}")
        return self.arms[self._index[name]]

    def grasp_of(self, arm_name: str) -> Grasp:
        return next(g for g in self.grasps if g.arm == arm_name)

    def joint_slice(self, arm_name: str) -> slice:
        """Where ``arm_name``'s joints sit in q (arms in order, base to tip)."""
        start = sum(a.joint_count for a in self.arms[:self._index[self.arm(arm_name).name]])
        return slice(start, start + self.arm(arm_name).joint_count)

    def joint_index(self, joint) -> int:
        """Index in q of a joint ``arm.k`` (k from 1)."""
        ref = JointRef.parse(joint)
        arm = self.arm(ref.arm)
        if not 1 <= ref.index <= arm.joint_count:
            _bad("joint", str(ref), f"a joint number 1..{arm.joint_count} of arm {arm.name!r}")
        return self.joint_slice(ref.arm).start + ref.index - 1

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of q's entries in order: ``arm.k``."""
        return tuple(f"{a.name}.{k + 1}" for a in self.arms for k in range(a.joint_count))


def as_mechanism(model) -> Mechanism:
    """A :class:`Mechanism` from a Mechanism or the paper's :class:`~.fivebar.FiveBar` preset."""
    if isinstance(model, Mechanism):
        return model
    from .fivebar import FiveBar
    if isinstance(model, FiveBar):
        return model.mechanism()
    raise ParameterError(f"model = {model!r}: expected a Mechanism or a FiveBar")
