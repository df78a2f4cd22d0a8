"""The URDF XML readers (private: :func:`._urdf_parse.parse_chain` is the API).

The rotations of URDF angles (:func:`rpy_matrix`, :func:`axis_rotation`) and the readers of
one ``<joint>`` (its origin, axis and limits), one link's ``<inertial>`` and the whole file
(:func:`_load`), each checked: every error is one :class:`~closedchain.errors.UrdfError`
line naming the value and what was expected. Numbers only (no CasADi). Units: m, kg, rad.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UrdfError

MOVABLE = ("revolute", "continuous", "prismatic")


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation (3, 3) of URDF roll-pitch-yaw angles (rad): ``Rz(y) @ Ry(p) @ Rx(r)``.

    Parameters
    ----------
    rpy : array_like, shape (3,)
        (roll, pitch, yaw), rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` (rad) about the unit ``axis`` (3,) (Rodrigues).

    Parameters
    ----------
    axis : array_like, shape (3,)
        Unit axis.
    angle : float
        rad.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


@dataclass
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    rotation: np.ndarray
    translation: np.ndarray
    axis: np.ndarray
    limits: tuple[float, ...]  # lower, upper, velocity, effort


def _floats(element, attribute: str, count: int, default: str, where: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UrdfError(f"{where}: {attribute}={text!r}: expected {count} finite numbers")
    return np.array(values)


def _origin(element, where: str) -> tuple[np.ndarray, np.ndarray]:
    origin = element.find("origin")
    return (rpy_matrix(_floats(origin, "rpy", 3, "0 0 0", where)), _floats(origin, "xyz", 3, "0 0 0", where))


def _read_joint(element, path: Path) -> _Joint:
    name = element.get("name", "")
    where = f"{path.name}: joint {name!r}"
    kind = element.get("type", "")
    parent, child = element.find("parent"), element.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise UrdfError(f"{where}: expected a <parent link=...> and a <child link=...>")
    rotation, translation = _origin(element, where)
    axis = _floats(element.find("axis"), "xyz", 3, "1 0 0", where)
    if kind in MOVABLE and np.linalg.norm(axis) < 1e-12:
        raise UrdfError(f"{where}: axis {axis.tolist()}: expected a non-zero vector")
    limit = element.find("limit")
    values = []
    for key, default in (
        ("lower", -math.inf),
        ("upper", math.inf),
        ("velocity", math.inf),
        ("effort", math.inf),
    ):
        text = (
            None if limit is None or (kind == "continuous" and key in ("lower", "upper")) else limit.get(key)
        )
        values.append(default if text is None else float(_floats(limit, key, 1, "", f"{where} limit")[0]))
    return _Joint(
        name,
        kind,
        parent.get("link"),
        child.get("link"),
        rotation,
        translation,
        axis / max(np.linalg.norm(axis), 1e-300),
        tuple(values),
    )


def _read_inertial(link, path: Path):
    """(mass kg, centre of mass (3,) m, inertia about it (3, 3) kg m^2) in the link's frame,
    or None without an ``<inertial>``."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    where = f"{path.name}: link {link.get('name')!r} inertial"
    rotation, com = _origin(inertial, where)
    mass_element, tensor = inertial.find("mass"), inertial.find("inertia")
    if mass_element is None or tensor is None:
        raise UrdfError(f"{where}: expected <mass value=...> and <inertia ixx=... izz=...>")
    mass = float(_floats(mass_element, "value", 1, "", where)[0])
    i = {
        key: float(_floats(tensor, key, 1, "0", where)[0])
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    local = np.array(
        [[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]], [i["ixz"], i["iyz"], i["izz"]]]
    )
    if mass < 0.0:
        raise UrdfError(f"{where}: mass {mass}: expected a non-negative number (kg)")
    return mass, com, rotation @ local @ rotation.T


def _load(path: Path):
    if not path.is_file():
        raise UrdfError(f"URDF file {str(path)!r}: expected an existing file")
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError, UnicodeDecodeError) as error:
        raise UrdfError(f"URDF file {str(path)!r}: not readable XML ({error})") from None
    if root.tag != "robot":
        raise UrdfError(f"URDF file {str(path)!r}: root element <{root.tag}>: expected <robot>")
    links = {link.get("name"): link for link in root.findall("link")}
    joints = [_read_joint(element, path) for element in root.findall("joint")]
    return links, joints
