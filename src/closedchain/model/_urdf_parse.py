"""URDF file -> the serial chain between two links, as numbers (no CasADi here).

Reads the XML with :mod:`xml.etree` and reduces the kinematic tree to what the dynamics
of one fixed-base serial arm need (:class:`SerialChain`):

* the path of joints from ``base_link`` down to ``tip_link`` (the tip must be a
  descendant of the base); its revolute, continuous and prismatic joints are the arm's
  joints, its fixed joints and locked joints (a given value) are rigid transforms;
* one rigid *body* per arm joint: the joint's child link with every link rigidly attached
  to it (fixed or locked joints, on the path or branching off it, e.g. a Panda's hand and
  locked fingers below ``panda_link8``), their inertials summed in the joint's frame;
* the links rigidly attached to the base (before the first arm joint) and any branch off
  them carry no dynamics (the base is fixed) and are not read.

Conventions (URDF): a joint's frame is its child link's frame, placed by ``<origin xyz
rpy>`` in the parent link's frame (rotation ``Rz(yaw) Ry(pitch) Rx(roll)``); a revolute
joint turns about ``<axis>`` (normalised, default x), a prismatic one slides along it.
Every error is one :class:`UrdfError` line naming the value and what was expected. The
XML readers and the URDF rotations are in :mod:`._urdf_xml`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._checks import as_vector
from ..errors import ParameterError, UrdfError
from ._urdf_xml import MOVABLE, _Joint, _load, _read_inertial, axis_rotation, rpy_matrix

__all__ = ["Body", "SerialChain", "parse_chain", "rpy_matrix"]

KNOWN = (*MOVABLE, "fixed")
#: Entries of a fixed rotation this close to 0 or +-1 are snapped (cos(pi/2) = 6e-17):
#: the graph then drops the multiplications by them; the change is below 1e-14.
SNAP = 1e-14


def _snap(array: np.ndarray) -> np.ndarray:
    out = np.array(array, dtype=float)
    for target in (0.0, 1.0, -1.0):
        out[np.abs(out - target) < SNAP] = target
    return out


@dataclass(frozen=True)
class Body:
    """One arm joint and the rigid body it moves, in the joint's frame.

    Attributes
    ----------
    name : str
        The joint's name.
    kind : str
        "revolute" (continuous included) or "prismatic".
    axis : ndarray, shape (3,)
        Unit, joint frame.
    rotation : ndarray, shape (3, 3)
        The joint frame at q = 0 in the previous body's frame (the base link's for the
        first).
    translation : ndarray, shape (3,)
        m, with ``rotation``.
    mass : float
        kg.
    first_moment : ndarray, shape (3,)
        kg m (mass times the centre of mass).
    inertia : ndarray, shape (3, 3)
        kg m^2 about the joint frame's origin.
    lower, upper : float
        rad or m: the URDF's limits (+-inf where it gives none).
    velocity, effort : float
        rad/s or m/s, and N m or N: the URDF's limits (+inf where it gives none).
    """

    name: str
    kind: str
    axis: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    mass: float
    first_moment: np.ndarray
    inertia: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class SerialChain:
    """The arm's bodies, base to tip, and the tip frame in the last body's frame:
    ``tip_rotation`` (3, 3), ``tip_translation`` (3,) m.

    Attributes
    ----------
    bodies : tuple of Body
        Base to tip, one per arm joint.
    tip_rotation : ndarray, shape (3, 3)
        The tip frame in the last body's frame.
    tip_translation : ndarray, shape (3,)
        m.
    """

    bodies: tuple[Body, ...]
    tip_rotation: np.ndarray
    tip_translation: np.ndarray


def _motion(joint: _Joint, value: float) -> tuple[np.ndarray, np.ndarray]:
    """The rigid transform of a joint held at ``value`` (its origin, then its motion)."""
    if joint.kind == "prismatic":
        return joint.rotation, joint.translation + joint.rotation @ (joint.axis * value)
    if joint.kind in ("revolute", "continuous"):
        return joint.rotation @ axis_rotation(joint.axis, value), joint.translation
    return joint.rotation, joint.translation


def _path(joints, base_link: str, tip_link: str, links, path: Path) -> list[_Joint]:
    for link in (base_link, tip_link):
        if link not in links:
            raise UrdfError(
                f"{path.name}: link {link!r}: not in the file (links: {', '.join(sorted(links))})"
            )
    by_child = {joint.child: joint for joint in joints}
    chain: list[_Joint] = []
    link = tip_link
    while link != base_link:
        if link not in by_child:
            raise UrdfError(
                f"{path.name}: tip_link {tip_link!r}: expected a descendant of "
                f"base_link {base_link!r} (no serial chain between them)"
            )
        chain.insert(0, by_child[link])
        link = by_child[link].parent
    return chain


def parse_chain(path, base_link: str, tip_link: str, locked: dict[str, float]) -> SerialChain:
    """The serial chain from ``base_link`` to ``tip_link`` of the URDF at ``path``, with the
    joints named in ``locked`` held at their values (rad or m). See the module docstring.

    Parameters
    ----------
    path : str or Path
        The URDF file.
    base_link, tip_link : str
        The chain's ends (the tip a descendant of the base).
    locked : dict of str to float
        Joint name -> its held value, rad or m.

    Returns
    -------
    SerialChain

    Raises
    ------
    UrdfError
        An unreadable file, a missing link or joint, a tip not below the base, a bad
        number, axis, inertia or joint type (one line naming it).
    """
    path = Path(path)
    links, joints = _load(path)
    chain = _path(joints, base_link, tip_link, links, path)
    children: dict[str, list[_Joint]] = {}
    for joint in joints:
        children.setdefault(joint.parent, []).append(joint)
    used: set[str] = set()

    def check(joint: _Joint) -> None:
        used.add(joint.name)
        if joint.kind not in KNOWN:
            raise UrdfError(
                f"{path.name}: joint {joint.name!r} type {joint.kind!r}: expected "
                f"revolute, continuous, prismatic or fixed"
            )
        if joint.name in locked:
            low, high = joint.limits[:2]
            if joint.kind == "fixed" or not low - 1e-12 <= locked[joint.name] <= high + 1e-12:
                raise UrdfError(
                    f"{path.name}: locked joint {joint.name!r} = "
                    f"{locked[joint.name]!r}: expected a movable joint and a value "
                    f"in [{low}, {high}]"
                )

    def rigid(joint: _Joint) -> bool:
        return joint.kind == "fixed" or joint.name in locked

    bodies: list[dict] = []
    frame_r, frame_p = np.eye(3), np.zeros(3)  # current link in the current body's frame
    on_path = {joint.name for joint in chain}

    def attach(link: str, rotation, translation) -> None:
        """Add ``link`` (at rotation, translation in the body frame) and every link rigidly
        attached to it off the path to the current body."""
        body = bodies[-1]
        inertial = _read_inertial(links[link], path) if link in links else None
        if inertial is not None:
            mass, com, tensor = inertial
            c = rotation @ com + translation
            body["mass"] += mass
            body["first_moment"] += mass * c
            body["inertia"] += rotation @ tensor @ rotation.T + mass * (c @ c * np.eye(3) - np.outer(c, c))
        for joint in children.get(link, []):
            if joint.name in on_path:
                continue
            check(joint)
            if not rigid(joint):
                raise UrdfError(
                    f"{path.name}: joint {joint.name!r} ({joint.kind}) branches off "
                    f"the chain {base_link!r} -> {tip_link!r}: expected it locked "
                    f"(locked={{{joint.name!r}: value}})"
                )
            r, p = _motion(joint, locked.get(joint.name, 0.0))
            attach(joint.child, rotation @ r, rotation @ p + translation)

    for joint in chain:
        check(joint)
        r, p = (
            _motion(joint, locked.get(joint.name, 0.0))
            if rigid(joint)
            else (joint.rotation, joint.translation)
        )
        r, p = frame_r @ r, frame_r @ p + frame_p
        if rigid(joint):
            frame_r, frame_p = r, p
            if bodies:
                attach(joint.child, frame_r, frame_p)
            continue
        if _read_inertial(links[joint.child], path) is None:
            raise UrdfError(
                f"{path.name}: link {joint.child!r} (moved by joint "
                f"{joint.name!r}): expected an <inertial> (mass, inertia)"
            )
        low, high, velocity, effort = joint.limits
        bodies.append(
            dict(
                name=joint.name,
                kind="prismatic" if joint.kind == "prismatic" else "revolute",
                axis=_snap(joint.axis),
                rotation=_snap(r),
                translation=_snap(p),
                mass=0.0,
                first_moment=np.zeros(3),
                inertia=np.zeros((3, 3)),
                lower=low,
                upper=high,
                velocity=velocity,
                effort=effort,
            )
        )
        frame_r, frame_p = np.eye(3), np.zeros(3)
        attach(joint.child, frame_r, frame_p)
    if not bodies:
        raise UrdfError(
            f"{path.name}: chain {base_link!r} -> {tip_link!r}: expected at least "
            f"one revolute, continuous or prismatic joint that is not locked"
        )
    unknown = sorted(set(locked) - used)
    if unknown:
        raise UrdfError(
            f"{path.name}: locked joint {unknown[0]!r}: not in the chain "
            f"{base_link!r} -> {tip_link!r} or a branch it carries"
        )
    return SerialChain(tuple(Body(**body) for body in bodies), _snap(frame_r), _snap(frame_p))


def checked_fields(arm, quaternion_matrix) -> dict:
    """The :class:`~.urdf.UrdfArm` fields ``arm`` is given, checked and normalized, and its
    parsed ``chain`` (the tip frame folded in): {field: value}. One-line ParameterError /
    ShapeError / UrdfError naming the field otherwise."""
    for key in ("base_link", "tip_link", "name"):
        if not isinstance(getattr(arm, key), str) or not getattr(arm, key):
            raise ParameterError(f"{key} = {getattr(arm, key)!r}: expected a non-empty string")
    out: dict = {}
    set_ = out.__setitem__
    set_("urdf", str(arm.urdf))
    items = arm.locked.items() if isinstance(arm.locked, dict) else arm.locked
    locked = {}
    for item in items:
        if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)):
            raise ParameterError(f"locked = {arm.locked!r}: expected a mapping joint name -> value")
        locked[item[0]] = float(as_vector([item[1]], 1, f"locked[{item[0]!r}]")[0])
    set_("locked", tuple(sorted(locked.items())))
    for key, size in (
        ("base_position", 3),
        ("base_orientation", 4),
        ("tip_position", 3),
        ("tip_orientation", 4),
    ):
        set_(key, tuple(float(v) for v in as_vector(getattr(arm, key), size, key)))
    for key in ("base_orientation", "tip_orientation"):
        try:
            quaternion_matrix(getattr(arm, key))
        except ParameterError as error:
            raise ParameterError(f"{key}: {error}") from None
    chain = parse_chain(arm.urdf, arm.base_link, arm.tip_link, locked)
    tip = quaternion_matrix(arm.tip_orientation)
    set_(
        "chain",
        SerialChain(
            chain.bodies,
            chain.tip_rotation @ tip,
            chain.tip_translation + chain.tip_rotation @ np.array(arm.tip_position),
        ),
    )
    return out
