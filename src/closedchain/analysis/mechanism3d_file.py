"""The 3-D mechanism's tables in a scenario file (TOML), both ways.

Mirrors the planar ``[[arm]]`` / ``[object]`` / ``[[grasp]]`` schema (:mod:`.schema`,
:mod:`.config`), with URDF arms and a rigid body in SE(3)::

    [mechanism]
    gravity = [0.0, 0.0, -9.81]          # m/s^2, world (default)

    [[arm]]
    name = "left"
    robot = "panda"                      # "panda" | "ur5" (example-robot-data) | "finger"
                                         # (closedchain's robots/finger3.urdf), or
    # urdf = "arm.urdf"                  # a file (relative to the scenario's folder)
    base_link = "panda_link0"            # defaults of the robot; required with urdf
    tip_link = "panda_hand"
    base_position = [0.0, -0.45, 0.0]    # m
    base_orientation = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]   # x, y, z, w
    locked = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }      # the robot's default
    # tip_position = [0, 0, 0.1034]; tip_orientation = [0, 0, 0, 1]

    [object]
    mass = 2.0                           # kg
    size = [0.1, 0.3, 0.1]               # m, a homogeneous box; or
    # inertia = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]   # kg m^2 about the com
    com = [0.0, 0.0, 0.0]                # m, object frame

    [[grasp]]
    arm = "left"
    position = [0.0, -0.15, 0.0]         # m, object frame
    kind = "rigid"                       # or "point"
    orientation = [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]       # x, y, z, w

Every table is closed to unknown keys; each problem is one :class:`ConfigError` line
naming the table, the key and the value. The scenario's other tables (controller,
trajectory, simulation) are the next step's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, ValidationError

from ..errors import ClosedChainError, ConfigError
from ..model.mechanism3d import Grasp3D, Mechanism3D, RigidBody
from ..model.urdf import GRAVITY, SHIPPED_ROBOTS, UrdfArm, example_robot_urdf, shipped_urdf
from .schema import Number, Positive, Table, first_error

__all__ = ["is_3d_document", "mechanism3d_document", "parse_mechanism3d", "planar_only"]

Triple = Annotated[list[Number], Field(min_length=3, max_length=3)]
Quaternion = Annotated[list[Number], Field(min_length=4, max_length=4)]
#: robot -> (base_link, tip_link, default locked joints).
ROBOTS = {
    "panda": ("panda_link0", "panda_hand", {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}),
    "ur5": ("base_link", "tool0", {}),
    "finger": ("palm", "fingertip", {}),
}


def is_3d_document(document: dict) -> bool:
    """The rule that makes a scenario file 3-D: an ``[[arm]]`` table with a ``robot`` or a
    ``urdf`` key (an arm from a URDF). Every other file is planar (:mod:`.config`).

    Parameters
    ----------
    document : dict
        A parsed TOML file.

    Returns
    -------
    bool
    """
    arms = document.get("arm")
    return isinstance(arms, list) and any(isinstance(a, dict) and ("robot" in a or "urdf" in a) for a in arms)


def planar_only(document: dict, source: str) -> None:
    """A one-line ConfigError for a 3-D document where only planar scenarios are read.

    Parameters
    ----------
    document : dict
        A parsed TOML file.
    source : str
        Its name, for the message.

    Raises
    ------
    ConfigError
        ``document`` is 3-D (:func:`is_3d_document`).
    """
    if is_3d_document(document):
        raise ConfigError(
            f"{source}: a 3-D scenario (an [[arm]] with robot or urdf): only "
            "`closedchain simulate` and `validate` run 3-D scenarios so far"
        )


class Arm3DFile(Table):
    name: str
    robot: Literal["panda", "ur5", "finger"] | None = None
    urdf: str | None = None
    base_link: str | None = None
    tip_link: str | None = None
    base_position: Triple = [0.0, 0.0, 0.0]
    base_orientation: Quaternion = [0.0, 0.0, 0.0, 1.0]
    locked: dict[str, Number] | None = None
    tip_position: Triple = [0.0, 0.0, 0.0]
    tip_orientation: Quaternion = [0.0, 0.0, 0.0, 1.0]


class Object3DFile(Table):
    mass: Positive
    size: Annotated[list[Positive], Field(min_length=3, max_length=3)] | None = None
    inertia: Annotated[list[Triple], Field(min_length=3, max_length=3)] | None = None
    com: Triple = [0.0, 0.0, 0.0]


class Grasp3DFile(Table):
    arm: str
    position: Triple = [0.0, 0.0, 0.0]
    kind: Literal["rigid", "point"] = "rigid"
    orientation: Quaternion = [0.0, 0.0, 0.0, 1.0]


class Mechanism3DTable(Table):
    gravity: Triple = list(GRAVITY)


class Mechanism3DFile(Table):
    mechanism: Mechanism3DTable = Mechanism3DTable()
    arm: Annotated[list[Arm3DFile], Field(min_length=1)]
    object: Object3DFile
    grasp: Annotated[list[Grasp3DFile], Field(min_length=1)]


def _arm(table: Arm3DFile, index: int, folder: Path) -> UrdfArm:
    where = f"[arm {index}]"
    if (table.robot is None) == (table.urdf is None):
        raise ConfigError(
            f"{where} robot, urdf: expected exactly one of them (got "
            f"robot = {table.robot!r}, urdf = {table.urdf!r})"
        )
    if table.robot is not None:
        base, tip, locked = ROBOTS[table.robot]
        path = str(
            shipped_urdf(table.robot) if table.robot in SHIPPED_ROBOTS else example_robot_urdf(table.robot)
        )
    else:
        # (ignores here) the schema gives urdf or robot; the lengths are checked there
        base = tip = None  # type: ignore[assignment]  # schema-checked; converted at init
        locked = {}
        path = str(folder / table.urdf)  # type: ignore[operator]  # schema-checked; converted at init
        for key in ("base_link", "tip_link"):
            if getattr(table, key) is None:
                raise ConfigError(f"{where} {key}: missing (an arm from urdf needs it)")
    locked = locked if table.locked is None else table.locked
    try:
        return UrdfArm(
            path,
            table.base_link or base,
            table.tip_link or tip,  # type: ignore[arg-type]
            base_position=tuple(table.base_position),  # type: ignore[arg-type]
            base_orientation=tuple(table.base_orientation),  # type: ignore[arg-type]
            locked=tuple(locked.items()),
            tip_position=tuple(table.tip_position),  # type: ignore[arg-type]
            tip_orientation=tuple(table.tip_orientation),  # type: ignore[arg-type]
            name=table.name,
        )
    except ClosedChainError as error:
        raise ConfigError(f"{where} {error}") from None


def parse_mechanism3d(document: dict, *, source: str = "<config>", folder: str | Path = ".") -> Mechanism3D:
    """The :class:`Mechanism3D` of a parsed TOML ``document``'s ``[mechanism]``,
    ``[[arm]]``, ``[object]`` and ``[[grasp]]`` tables (other tables ignored; relative
    ``urdf`` paths from ``folder``).

    Parameters
    ----------
    document : dict
        A parsed TOML file (SI units: m, kg, kg m^2, rad, m/s^2).
    source : str
        Its name, for the messages.
    folder : str or Path
        Where relative urdf paths start.

    Returns
    -------
    Mechanism3D

    Raises
    ------
    ConfigError
        One line naming ``source``, the table and the key (a bad or missing URDF too).
    """
    keys = ("mechanism", "arm", "object", "grasp")
    part = {k: v for k, v in document.items() if k in keys}
    try:
        spec = Mechanism3DFile.model_validate(part)
    except ValidationError as error:
        raise ConfigError(f"{source}: {first_error(error, part)}") from None
    where = "[[arm]]"
    try:
        arms = tuple(_arm(a, i + 1, Path(folder)) for i, a in enumerate(spec.arm))
        obj = spec.object
        if (obj.size is None) == (obj.inertia is None):
            raise ConfigError("[object] size, inertia: expected exactly one of them")
        where = "[object]"
        # (ignores here) the schema checked the lengths and kinds; converted at init
        body = (
            RigidBody.box(obj.mass, tuple(obj.size), com=tuple(obj.com))
            if obj.size
            else RigidBody(obj.mass, tuple(map(tuple, obj.inertia)), tuple(obj.com))  # type: ignore[arg-type]
        )
        where = "[[grasp]]"
        grasps = tuple(
            Grasp3D(g.arm, tuple(g.position), g.kind, tuple(g.orientation))  # type: ignore[arg-type]
            for g in spec.grasp
        )
        where = "[mechanism]"
        return Mechanism3D(arms, body, grasps, gravity=tuple(spec.mechanism.gravity))  # type: ignore[arg-type]
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    except ClosedChainError as error:
        raise ConfigError(f"{source}: {where} {error}") from None


def mechanism3d_document(mechanism: Mechanism3D) -> dict:
    """The tables of ``mechanism`` (explicit: urdf paths, links, locked joints, inertia)
    that :func:`parse_mechanism3d` reads back to an equal description.

    Parameters
    ----------
    mechanism : Mechanism3D

    Returns
    -------
    dict
        The ``mechanism``, ``arm``, ``object`` and ``grasp`` tables (SI units).
    """
    arms = [
        {
            "name": a.name,
            "urdf": a.urdf,
            "base_link": a.base_link,
            "tip_link": a.tip_link,
            "base_position": list(a.base_position),
            "base_orientation": list(a.base_orientation),
            "locked": dict(a.locked),
            "tip_position": list(a.tip_position),
            "tip_orientation": list(a.tip_orientation),
        }
        for a in mechanism.arms
    ]
    body = mechanism.object
    return {
        "mechanism": {"gravity": list(mechanism.gravity)},
        "arm": arms,
        "object": {"mass": body.mass, "inertia": [list(r) for r in body.inertia], "com": list(body.com)},
        "grasp": [
            {
                "arm": g.arm,
                "position": list(g.position),
                "kind": g.kind.value,
                "orientation": list(g.orientation),
            }
            for g in mechanism.grasps
        ],
    }
