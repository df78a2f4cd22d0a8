"""Private checks of :class:`.mechanism.Mechanism` (a one-line ParameterError naming the key)."""

from __future__ import annotations

from typing import NoReturn

import numpy as np

from .._checks import as_vector, non_negative, positive
from ..errors import ParameterError
from ._ops import is_symbolic


def _bad(name, value, expected) -> NoReturn:
    raise ParameterError(f"{name} = {value!r}: expected {expected}")


def _check_redundant_inertia(mechanism) -> None:
    """A redundant arm's joint-space inertia must be invertible: its self-motion is
    driven through M_i^-1 (``model/dynamics.py``), so massless links leave it undefined.
    Checked at a generic configuration (0.3 + 0.7 k rad at joint k)."""
    from .planar import ArmState

    for arm in mechanism.arms:
        if arm.joint_count == mechanism.grasp_of(arm.name).kind.constraints or any(
            is_symbolic(x) for link in arm.links for x in (link.mass, link.inertia)
        ):
            continue
        q = 0.3 + 0.7 * np.arange(arm.joint_count)
        eig = np.linalg.eigvalsh(np.array(ArmState(arm, q, 0.0 * q).dynamics_terms(0.0)[0], dtype=float))
        if eig[0] <= 1e-12 * max(eig[-1], 1e-300):
            grasp = mechanism.grasp_of(arm.name).kind.value
            raise ParameterError(
                f"arm {arm.name!r}: {arm.joint_count} joints for a {grasp} "
                "grasp (redundant) but its links' inertia matrix is singular "
                f"(smallest eigenvalue {eig[0]:.3g} kg m^2): expected links "
                "with mass or inertia (the self-motion needs it)"
            )


def _check_grasps(mechanism) -> None:
    from .mechanism import GraspKind, PointObject

    held = {}
    for grasp in mechanism.grasps:
        if grasp.arm not in mechanism._index:
            _bad("grasp arm", grasp.arm, f"one of the arms {list(mechanism._index)}")
        if grasp.arm in held:
            _bad("grasp arm", grasp.arm, "one grasp per arm (the tip holds one point)")
        held[grasp.arm] = grasp
    for arm in mechanism.arms:
        if arm.name not in held:
            raise ParameterError(
                f"arm {arm.name!r} holds nothing: every arm must grasp "
                "the object (a free arm is not part of the closed chain)"
            )
        need = held[arm.name].kind.constraints
        if arm.joint_count < need:
            raise ParameterError(
                f"arm {arm.name!r} has {arm.joint_count} joint(s), but its "
                f"{held[arm.name].kind.value} grasp constrains {need}: expected at least "
                f"{need} joints"
            )
    if isinstance(mechanism.object, PointObject):
        for grasp in mechanism.grasps:
            if grasp.kind is not GraspKind.PIN:
                _bad(
                    f"grasp of {grasp.arm!r} kind",
                    grasp.kind.value,
                    "'pin' on a point object (a point mass takes no moment)",
                )
            if grasp.point != (0.0, 0.0):
                _bad(f"grasp of {grasp.arm!r} point", list(grasp.point), "(0, 0) on a point object")
    elif not any(g.kind is GraspKind.RIGID for g in mechanism.grasps):
        points = {g.point for g in mechanism.grasps}
        if len(points) < 2:
            raise ParameterError(
                "grasps: a rigid object held by pins needs at least two distinct grasp "
                f"points (got {sorted(points)}); its rotation is otherwise free"
            )


def _check_coordinates(mechanism) -> None:
    if mechanism.coordinates is None:
        return
    arm = mechanism.arm(mechanism.coordinates)
    grasp = mechanism.grasp_of(arm.name)
    if grasp.kind.constraints != mechanism.object.pose_size or any(
        j.split(".")[0] == arm.name for j in mechanism.self_motion
    ):
        _bad(
            "coordinates",
            mechanism.coordinates,
            "None or an arm whose grasp alone fixes the object's pose (a pin on a point "
            "object, a rigid grasp on a rigid object) and has no self-motion joint",
        )


def _pair(value, name: str) -> tuple[float, float]:
    x, y = (float(v) for v in as_vector(value, 2, name))
    return x, y


def _com(value, name: str) -> tuple:
    """An object's centre of mass (m): a pair of numbers, or of CasADi/sympy expressions
    (an estimator's first moment over its mass, :mod:`closedchain.control.inertial`)."""
    if isinstance(value, (tuple, list)) and len(value) == 2 and any(map(is_symbolic, value)):
        return tuple(value)
    return _pair(value, name)


def _angle(value, name: str) -> float:
    return (
        float(as_vector([value], 1, name)[0])
        if not isinstance(value, bool)
        else _bad(name, value, "an angle (rad)")
    )


def _mass(value, name: str, *, allow_zero: bool, unit: str = "kg"):
    """A mass (kg) or an inertia (``unit``): a number, or a CasADi/sympy symbol (runtime
    inputs of generated code, the parameters of an estimator)."""
    if is_symbolic(value):
        if value.is_constant():  # SX(3.0), sympy.Integer(3): a number in disguise
            _mass(float(value), name, allow_zero=allow_zero, unit=unit)
        return value
    return non_negative(value, name, unit) if allow_zero else positive(value, name, unit)


def _init_link(item) -> None:
    length = positive(item.length, "length", "m")
    object.__setattr__(item, "length", length)
    object.__setattr__(item, "mass", _mass(item.mass, "mass", allow_zero=True))
    object.__setattr__(item, "com", (length / 2.0, 0.0) if item.com is None else _pair(item.com, "com"))
    object.__setattr__(item, "inertia", non_negative(item.inertia, "inertia", "kg m^2"))


def _init_arm(item) -> None:
    from .mechanism import Link

    if not isinstance(item.name, str) or not item.name or "." in item.name:
        _bad("arm name", item.name, "a non-empty string without '.'")
    where = f"arm {item.name!r}"
    links = tuple(item.links) if isinstance(item.links, (list, tuple)) else None
    if not links or not all(isinstance(link, Link) for link in links):
        _bad(f"{where} links", item.links, "a non-empty sequence of Link")
    n = len(links)
    object.__setattr__(item, "links", links)
    object.__setattr__(item, "base", _pair(item.base, f"{where} base"))
    object.__setattr__(item, "base_angle", _angle(item.base_angle, f"{where} base_angle"))
    offsets = (0.0,) * n if item.joint_offsets is None else item.joint_offsets
    object.__setattr__(
        item, "joint_offsets", tuple(float(v) for v in as_vector(offsets, n, f"{where} joint_offsets"))
    )
    if item.joint_limits is not None:
        limits = np.asarray(item.joint_limits, dtype=float)
        if limits.shape != (n, 2) or not np.all(limits[:, 0] < limits[:, 1]):
            _bad(f"{where} joint_limits", item.joint_limits, f"{n} pairs (low, high) rad with low < high")
        object.__setattr__(item, "joint_limits", tuple(map(tuple, limits.tolist())))
    if isinstance(item.elbow, bool) or item.elbow not in (-1, 1):
        _bad(f"{where} elbow", item.elbow, "-1 or 1")
    object.__setattr__(item, "elbow", int(item.elbow))


def _init_grasp(item) -> None:
    from .mechanism import GraspKind

    try:
        kind = GraspKind(item.kind)
    except ValueError:
        _bad(f"grasp of {item.arm!r} kind", item.kind, "'pin' or 'rigid'")
    object.__setattr__(item, "kind", kind)
    object.__setattr__(item, "point", _pair(item.point, f"grasp of {item.arm!r} point"))
    object.__setattr__(item, "angle", _angle(item.angle, f"grasp of {item.arm!r} angle"))


def _init_mechanism(item) -> None:
    from .mechanism import Arm, Grasp, JointRef, PointObject, RigidObject

    arms, grasps = tuple(item.arms), tuple(item.grasps)
    if not arms or not all(isinstance(a, Arm) for a in arms):
        _bad("arms", item.arms, "a non-empty sequence of Arm")
    if not isinstance(item.object, (PointObject, RigidObject)):
        _bad("object", item.object, "a PointObject or a RigidObject")
    if not all(isinstance(g, Grasp) for g in grasps):
        _bad("grasps", item.grasps, "a sequence of Grasp")
    names = [a.name for a in arms]
    for name in names:
        if names.count(name) > 1:
            _bad("arm name", name, "unique arm names")
    object.__setattr__(item, "arms", arms)
    object.__setattr__(item, "grasps", grasps)
    object.__setattr__(item, "gravity", non_negative(item.gravity, "gravity", "m/s^2"))
    object.__setattr__(item, "_index", {a.name: i for i, a in enumerate(arms)})
    _check_grasps(item)
    motion = tuple(str(JointRef.parse(j)) for j in item.self_motion)
    object.__setattr__(item, "self_motion", motion)
    for joint in motion:
        item.joint_index(joint)
        if motion.count(joint) > 1:
            _bad("self_motion", list(motion), "distinct joints")
    surplus = item.mobility - item.object.pose_size
    if surplus < 0:
        raise ParameterError(
            f"mobility = {item.mobility}: the grasps leave the chain fewer degrees of freedom "
            f"than the object's {item.object.pose_size} pose coordinates (over-constrained)"
        )
    if len(motion) != surplus:
        raise ParameterError(
            f"self_motion = {list(motion)}: the chain has mobility {item.mobility}, "
            f"{surplus} more than the object's pose; expected {surplus} self-motion "
            f"joint(s) so that the actuators ({item.joint_count}) equal the outputs"
        )
    for arm in arms:
        free = arm.joint_count - sum(1 for j in motion if j.split(".")[0] == arm.name)
        need = item.grasp_of(arm.name).kind.constraints
        if free != need:
            raise ParameterError(
                f"self_motion = {list(motion)}: arm {arm.name!r} keeps {free} joint(s) "
                f"free for its {item.grasp_of(arm.name).kind.value} grasp, which needs "
                f"exactly {need}; name {arm.joint_count - need} of its joints"
            )
    _check_coordinates(item)
    _check_redundant_inertia(item)
