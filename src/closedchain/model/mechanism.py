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

from ..errors import ParameterError
from ._mechanism_checks import _bad, _init_arm, _init_grasp, _init_link, _init_mechanism, _mass, _com
from ._mechanism_lookup import _MechanismLookup

__all__ = [
    "Arm",
    "Grasp",
    "GraspKind",
    "JointRef",
    "Link",
    "Mechanism",
    "PointObject",
    "RigidObject",
    "as_mechanism",
]


class GraspKind(str, Enum):
    """How a tip holds the object: ``PIN`` (force, 2 constraints) or ``RIGID`` (force and
    moment, 3 constraints)."""

    PIN = "pin"
    RIGID = "rigid"

    @property
    def constraints(self) -> int:
        """Constraints the grasp imposes (and wrench entries it transmits): 2 or 3."""
        return 2 if self is GraspKind.PIN else 3


@dataclass(frozen=True)
class Link:
    """One link of an :class:`Arm`.

    Parameters
    ----------
    length : float
        Joint axis to the next joint axis or tip, m (> 0).
    mass : float
        kg (>= 0; 0 for the paper's massless links); a CasADi/sympy symbol is accepted.
    com : tuple of float, shape (2,), optional
        Centre of mass in the link frame, m; default ``(length / 2, 0)``.
    inertia : float
        About the centre of mass (z axis), kg m^2 (>= 0).

    Raises
    ------
    ParameterError
        A non-positive length, a negative mass or inertia (names the key and the value).
    """

    length: float
    mass: float = 0.0
    com: tuple[float, float] | None = None
    inertia: float = 0.0

    def __post_init__(self):
        _init_link(self)


@dataclass(frozen=True)
class Arm:
    """A planar serial chain of revolute joints (see the module docstring).

    Parameters
    ----------
    name : str
        Unique label (used by grasps and in joint names ``name.k``, k from 1; no ``.``).
    links : tuple of Link
        One per joint, base to tip.
    base : tuple of float, shape (2,)
        Base position, m.
    base_angle : float
        Angle of the base frame's x axis, rad.
    joint_offsets : tuple of float, shape (n_arm,), optional
        Offset per joint, rad (default zeros).
    joint_limits : tuple of (float, float), shape (n_arm, 2), optional
        (low, high) per joint, rad, low < high; None: unlimited.
    elbow : int
        +1 or -1, the assembly mode of the inverse kinematics.

    Raises
    ------
    ParameterError
        A bad name, links, limits or elbow (names the arm, the key and the value).
    ShapeError
        ``base`` or ``joint_offsets`` of the wrong size.
    """

    name: str
    links: tuple[Link, ...]
    base: tuple[float, float] = (0.0, 0.0)
    base_angle: float = 0.0
    joint_offsets: tuple[float, ...] = None  # type: ignore[assignment]  # None: zeros (init)
    joint_limits: tuple[tuple[float, float], ...] | None = None
    elbow: int = 1

    def __post_init__(self):
        _init_arm(self)

    @property
    def joint_count(self) -> int:
        """n_arm: the arm's joints (= links)."""
        return len(self.links)

    @property
    def reach(self) -> float:
        """Largest distance (m) from the base to the tip: the sum of the link lengths."""
        return float(sum(link.length for link in self.links))


@dataclass(frozen=True)
class PointObject:
    """A point mass; its pose is its position (x, y), m (``pose_size`` 2).

    Parameters
    ----------
    mass : float
        kg (> 0); a CasADi/sympy symbol is accepted.

    Raises
    ------
    ParameterError
        A non-positive mass.
    """

    mass: float = 10.0

    def __post_init__(self):
        object.__setattr__(self, "mass", _mass(self.mass, "object mass", allow_zero=False))

    pose_size = 2


@dataclass(frozen=True)
class RigidObject:
    """A rigid body; its pose is (x, y, angle) of its frame, m and rad (``pose_size`` 3).

    Parameters
    ----------
    mass : float
        kg (> 0); a CasADi/sympy symbol is accepted.
    inertia : float
        About its centre of mass, kg m^2 (> 0); a CasADi/sympy symbol is accepted.
    com : tuple of float, shape (2,)
        Centre of mass in the object frame, m; CasADi/sympy entries are accepted.

    Raises
    ------
    ParameterError
        A non-positive mass or inertia.
    """

    mass: float
    inertia: float
    com: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "mass", _mass(self.mass, "object mass", allow_zero=False))
        object.__setattr__(
            self, "inertia", _mass(self.inertia, "object inertia", allow_zero=False, unit="kg m^2")
        )
        object.__setattr__(self, "com", _com(self.com, "object com"))

    pose_size = 3


@dataclass(frozen=True)
class Grasp:
    """An arm's tip holding the object at a point.

    Parameters
    ----------
    arm : str
        The arm's name.
    point : tuple of float, shape (2,)
        Grasp point in the object frame, m ((0, 0) on a point object).
    kind : GraspKind or str
        ``"pin"`` or ``"rigid"``.
    angle : float
        A rigid grasp fixes the tip angle at the object angle + ``angle``, rad.

    Raises
    ------
    ParameterError
        An unknown kind, a bad point or angle.
    """

    arm: str
    point: tuple[float, float] = (0.0, 0.0)
    kind: GraspKind = GraspKind.PIN
    angle: float = 0.0

    def __post_init__(self):
        _init_grasp(self)


@dataclass(frozen=True)
class JointRef:
    """One joint, written ``arm.index``.

    Parameters
    ----------
    arm : str
        The arm's name.
    index : int
        1-based index along the arm.
    """

    arm: str
    index: int

    def __str__(self) -> str:
        return f"{self.arm}.{self.index}"

    @classmethod
    def parse(cls, text) -> "JointRef":
        """A joint from its name ``"arm.k"``.

        Parameters
        ----------
        text : str or JointRef

        Returns
        -------
        JointRef

        Raises
        ------
        ParameterError
            Not an arm name and a 1-based joint number.
        """
        if isinstance(text, JointRef):
            return text
        parts = str(text).rsplit(".", 1)
        if len(parts) != 2 or not parts[1].isdigit():
            _bad("joint", text, "'arm.k' (an arm name and a 1-based joint number)")
        return cls(parts[0], int(parts[1]))


@dataclass(frozen=True)
class Mechanism(_MechanismLookup):
    """A planar closed chain (frozen).

    Parameters
    ----------
    arms : tuple of Arm
    object : PointObject or RigidObject
    grasps : tuple of Grasp
        One per arm.
    gravity : float
        m/s^2 (>= 0) along -y.
    self_motion : tuple of str, shape (n_self,)
        Joints ``arm.k``: the chain's extra mobility beyond the object's pose, one joint
        per surplus degree of freedom.
    coordinates : str, optional
        The independent coordinates the reduced plant integrates: None for the object pose
        plus the self-motion joints, or an arm's name for that arm's joints (the arm must
        fix the object's pose alone, as the paper's left arm).
    name : str
        A label (not compared).

    Raises
    ------
    ParameterError
        Checked at construction (see the module docstring), naming the key and value.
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
        _init_mechanism(self)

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

    def joint_index(self, joint) -> int:
        """Index in q of a joint.

        Parameters
        ----------
        joint : str or JointRef
            ``arm.k`` (k from 1).

        Returns
        -------
        int
            0-based index into q (n_q,).

        Raises
        ------
        ParameterError
            No such arm or joint number.
        """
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
    """A :class:`Mechanism` from a Mechanism or the paper's :class:`~.fivebar.FiveBar` preset.

    Parameters
    ----------
    model : Mechanism or FiveBar

    Returns
    -------
    Mechanism

    Raises
    ------
    ParameterError
        Anything else.
    """
    if isinstance(model, Mechanism):
        return model
    from .fivebar import FiveBar

    if isinstance(model, FiveBar):
        return model.mechanism()
    raise ParameterError(f"model = {model!r}: expected a Mechanism or a FiveBar")
