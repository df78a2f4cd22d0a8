"""A 3-D closed chain described as data: URDF arms, a rigid object in SE(3), grasps, gravity.

Conventions (SI units, world frame, the project's quaternion order ``(x, y, z, w)`` of
:mod:`.urdf`):

* the arms are :class:`~.urdf.UrdfArm` (fixed bases placed by their base pose); their
  joints, arm after arm, base to tip, are the chain's joint vector ``q`` (n,)
  (:attr:`Mechanism3D.joint_names`, each ``arm.joint``);
* the object is a :class:`RigidBody`: ``mass`` kg, centre of mass ``com`` (3,) m and
  ``inertia`` (3, 3) kg m^2 about it, both in object coordinates (the object frame);
* a :class:`Grasp3D` joins one arm's tip frame to a frame fixed in the object at
  ``position`` (3,) m and ``orientation`` (x, y, z, w) (object coordinates): ``rigid``
  (a weld, 6 constraints: the tip frame *is* the grasp frame, force and moment) or
  ``point`` (a ball joint, 3 constraints: the tip point is the grasp point, force only;
  the orientation is then unused);
* ``gravity`` (3,) m/s^2, a world vector (default -9.81 z).

Checked at construction, one :class:`~closedchain.errors.ParameterError` (or, for a vector
of the wrong size, ShapeError) line naming the key and the value: arms of :class:`UrdfArm`
with distinct names, a positive mass, a symmetric positive-definite inertia satisfying the
triangle inequalities (each principal moment at most the sum of the other two), one grasp
per arm naming it, unit quaternions, enough joints per arm for its grasp's constraints,
and a grasp matrix of full rank 6 (two point grasps leave the object free to spin about
their line: refused).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from .._checks import as_vector, positive
from ..errors import ParameterError
from .urdf import GRAVITY, UrdfArm, quaternion_matrix

__all__ = ["Grasp3D", "GraspKind3D", "Mechanism3D", "RigidBody"]


class GraspKind3D(str, Enum):
    """How a tip holds the object: ``RIGID`` (weld: force and moment, 6 constraints) or
    ``POINT`` (ball joint: force only, 3 constraints).
    """

    RIGID = "rigid"
    POINT = "point"

    @property
    def constraints(self) -> int:
        """The grasp's constraint count c: 6 (rigid) or 3 (point)."""
        return 6 if self is GraspKind3D.RIGID else 3


def _bad(name, value, expected):
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = " ".join(repr(value).split())
    raise ParameterError(f"{name} = {text}: expected {expected}")


def _vector(value, size, name) -> tuple:
    """A tuple of ``size`` finite floats (a one-line ShapeError naming ``name`` otherwise)."""
    return tuple(float(v) for v in as_vector(value, size, name))


def _unit_quaternion(value, name) -> tuple:
    quaternion = _vector(value, 4, name)
    try:
        quaternion_matrix(quaternion)
    except ParameterError as error:
        raise ParameterError(f"{name}: {error}") from None
    return quaternion


@dataclass(frozen=True)
class RigidBody:
    """The held object (checked at construction, see the module docstring).

    Parameters
    ----------
    mass : float
        kg, positive.
    inertia : array_like, shape (3, 3)
        kg m^2 about the centre of mass in object axes: symmetric positive definite,
        triangle inequalities; stored as a tuple of rows.
    com : array_like, shape (3,)
        Centre of mass in the object frame, m.

    Raises
    ------
    ParameterError
        A non-positive mass, or an inertia that is not a finite symmetric positive-definite
        (3, 3) matrix satisfying the triangle inequalities.
    ShapeError
        A com of the wrong size.
    """

    mass: float
    inertia: tuple
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "mass", positive(self.mass, "object mass", "kg"))
        object.__setattr__(self, "com", _vector(self.com, 3, "object com"))
        try:
            inertia = np.array(self.inertia, dtype=float)
        except (TypeError, ValueError):
            _bad("object inertia", self.inertia, "a (3, 3) matrix of numbers (kg m^2)")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            _bad("object inertia", self.inertia, "a finite (3, 3) matrix (kg m^2)")
        if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * np.abs(inertia).max()):
            _bad("object inertia", inertia.tolist(), "a symmetric matrix")
        moments = np.linalg.eigvalsh(inertia)
        if not moments[0] > 0.0:
            _bad(
                "object inertia",
                inertia.tolist(),
                f"a positive-definite matrix (principal moments {moments.tolist()} kg m^2)",
            )
        if moments[2] > moments[0] + moments[1] + 1e-12 * moments[2]:
            _bad(
                "object inertia",
                inertia.tolist(),
                "principal moments satisfying the "
                f"triangle inequality (got {moments.tolist()} kg m^2: the largest exceeds "
                "the sum of the other two)",
            )
        object.__setattr__(self, "inertia", tuple(map(tuple, inertia.tolist())))

    @classmethod
    def box(cls, mass: float, size, *, com=(0.0, 0.0, 0.0)) -> "RigidBody":
        """A homogeneous box.

        Parameters
        ----------
        mass : float
            kg.
        size : array_like, shape (3,)
            Edge lengths along the object's x, y, z axes, m.
        com : array_like, shape (3,)
            Its centre of mass in the object frame, m.

        Returns
        -------
        RigidBody
            Inertia ``m (b^2 + c^2, a^2 + c^2, a^2 + b^2) / 12``.
        """
        a, b, c = (positive(s, "box size", "m") for s in _vector(size, 3, "box size"))
        m = positive(mass, "object mass", "kg")
        inertia = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
        return cls(m, inertia, com)  # type: ignore[arg-type]  # a tuple after __post_init__

    @classmethod
    def sphere(cls, mass: float, radius: float, *, com=(0.0, 0.0, 0.0)) -> "RigidBody":
        """A homogeneous ball (inertia 2/5 m r^2 about every axis).

        Parameters
        ----------
        mass : float
            kg.
        radius : float
            m.
        com : array_like, shape (3,)
            Its centre of mass in the object frame, m.

        Returns
        -------
        RigidBody
            The ball.
        """
        r = positive(radius, "sphere radius", "m")
        m = positive(mass, "object mass", "kg")
        return cls(m, np.eye(3) * 0.4 * m * r * r, com)  # type: ignore[arg-type]  # (see box)


@dataclass(frozen=True)
class Grasp3D:
    """``arm``'s tip frame holds the object at a frame fixed in it, by a ``kind`` joint.

    Parameters
    ----------
    arm : str
        The arm's name.
    position : array_like, shape (3,)
        The grasp frame's origin in object coordinates, m.
    kind : GraspKind3D or str
        "rigid" (the tip frame is the grasp frame) or "point" (the tip point is the grasp
        point; the orientation is unused).
    orientation : array_like, shape (4,)
        The grasp frame's orientation in object coordinates, unit quaternion ``(x, y, z, w)``.

    Raises
    ------
    ParameterError
        An empty arm name, an unknown kind, a non-unit quaternion.
    ShapeError
        A position or orientation of the wrong size.
    """

    arm: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: GraspKind3D = GraspKind3D.RIGID
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self):
        if not isinstance(self.arm, str) or not self.arm:
            _bad("grasp arm", self.arm, "an arm's name")
        try:
            kind = GraspKind3D(self.kind)
        except ValueError:
            _bad(f"grasp of {self.arm!r} kind", self.kind, "'rigid' or 'point'")
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "position", _vector(self.position, 3, f"grasp of {self.arm!r} position"))
        object.__setattr__(
            self, "orientation", _unit_quaternion(self.orientation, f"grasp of {self.arm!r} orientation")
        )

    @property
    def rotation(self) -> np.ndarray:
        """The grasp frame's rotation (3, 3) in object coordinates."""
        return quaternion_matrix(self.orientation)


@dataclass(frozen=True)
class Mechanism3D:
    """A 3-D closed chain (see the module docstring for the checks).

    Parameters
    ----------
    arms : sequence of UrdfArm
        Distinct names.
    object : RigidBody
        The held object.
    grasps : sequence of Grasp3D
        One per arm, in any order; stored in arm order.
    gravity : array_like, shape (3,)
        World frame, m/s^2.

    Raises
    ------
    ParameterError
        Arms that are not distinct UrdfArm, grasps that are not one per arm, an arm with
        fewer joints than its grasp's constraints, or a grasp matrix of rank below 6.
    ShapeError
        A gravity of the wrong size.
    """

    arms: tuple
    object: RigidBody
    grasps: tuple
    gravity: tuple[float, float, float] = GRAVITY

    def __post_init__(self):
        arms = tuple(self.arms) if isinstance(self.arms, (list, tuple)) else ()
        if not arms or not all(isinstance(a, UrdfArm) for a in arms):
            _bad("arms", self.arms, "a non-empty sequence of UrdfArm")
        names = [a.name for a in arms]
        if len(set(names)) != len(names):
            _bad("arm names", names, "distinct names")
        if not isinstance(self.object, RigidBody):
            _bad("object", self.object, "a RigidBody")
        grasps = tuple(self.grasps) if isinstance(self.grasps, (list, tuple)) else None
        if grasps is None or not all(isinstance(g, Grasp3D) for g in grasps):
            _bad("grasps", self.grasps, "a sequence of Grasp3D")
        by_arm = {}
        for grasp in grasps:
            if grasp.arm not in names:
                _bad("grasp arm", grasp.arm, f"one of the arms {names}")
            if grasp.arm in by_arm:
                _bad("grasp arm", grasp.arm, "one grasp per arm")
            by_arm[grasp.arm] = grasp
        missing = [n for n in names if n not in by_arm]
        if missing:
            _bad("grasps", [g.arm for g in grasps], f"a grasp for every arm (missing {missing})")
        grasps = tuple(by_arm[n] for n in names)
        for arm, grasp in zip(arms, grasps):
            if arm.n_joints < grasp.kind.constraints:
                _bad(
                    f"grasp of {arm.name!r} kind",
                    grasp.kind.value,
                    f"a grasp its {arm.n_joints} joints can follow (a {grasp.kind.value} "
                    f"grasp needs {grasp.kind.constraints})",
                )
        object.__setattr__(self, "arms", arms)
        object.__setattr__(self, "grasps", grasps)
        object.__setattr__(self, "gravity", _vector(self.gravity, 3, "gravity"))
        from .internal3d import grasp_matrix_3d  # the rank check needs the grasp matrix

        rank = np.linalg.matrix_rank(grasp_matrix_3d(self, np.eye(3)), tol=1e-9)
        if rank < 6:
            _bad(
                "grasps",
                [(g.arm, g.kind.value, g.position) for g in grasps],
                f"grasps that fix the object's 6 degrees of freedom (grasp matrix rank "
                f"{rank}: e.g. point grasps need 3 points not on one line)",
            )

    @property
    def joint_names(self) -> tuple[str, ...]:
        """``arm.joint`` for every joint, arm after arm, base to tip: the order of q (n_q,)."""
        return tuple(f"{a.name}.{j}" for a in self.arms for j in a.joint_names)

    @property
    def joint_count(self) -> int:
        """The chain's joints n_q (all arms)."""
        return sum(a.n_joints for a in self.arms)

    @property
    def constraint_count(self) -> int:
        """Grasp constraints n_c (6 per rigid grasp, 3 per point grasp)."""
        return sum(g.kind.constraints for g in self.grasps)

    @property
    def internal_count(self) -> int:
        """Internal wrench coordinates n_int = n_c - 6 (the null space of the grasp matrix)."""
        return self.constraint_count - 6

    @property
    def self_motion_count(self) -> int:
        """Degrees of freedom left when the object is fixed: n_q - n_c."""
        return self.joint_count - self.constraint_count

    def joint_slice(self, name: str) -> slice:
        """The arm ``name``'s entries in q.

        Parameters
        ----------
        name : str
            An arm's name.

        Returns
        -------
        slice
            Into q (n_q,).

        Raises
        ------
        ParameterError
            No such arm.
        """
        start = 0
        for arm in self.arms:
            if arm.name == name:
                return slice(start, start + arm.n_joints)
            start += arm.n_joints
        raise ParameterError(f"arm {name!r}: no such arm (expected one of {[a.name for a in self.arms]})")

    def constraint_slices(self) -> tuple[slice, ...]:
        """Per grasp, its entries in the stacked grasp wrenches / closure errors.

        Returns
        -------
        tuple of slice
            Into a vector (n_c,), in grasp (arm) order.
        """
        out, start = [], 0
        for grasp in self.grasps:
            out.append(slice(start, start + grasp.kind.constraints))
            start += grasp.kind.constraints
        return tuple(out)
