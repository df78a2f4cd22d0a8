"""3-D scenario files (TOML) <-> :class:`~.scenario3d.Scenario3D`, with one-line errors.

**Which files are 3-D**: a scenario file is a 3-D one when one of its ``[[arm]]`` tables
has a ``robot`` or a ``urdf`` key (an arm from a URDF); every other file is planar
(:mod:`.config`). :func:`~.mechanism3d_file.is_3d_document` is that rule; ``closedchain simulate`` dispatches
on it.

The mechanism's tables (``[mechanism]``, ``[[arm]]``, ``[object]``, ``[[grasp]]``) are
:mod:`.mechanism3d_file`'s. The others (SI units: m, kg, s, rad, N, N m; a rotation is a
unit quaternion ``[x, y, z, w]`` or a rotation matrix ``[[...], [...], [...]]`` (rows),
object to world; every key optional unless marked *)::

    [controller] position_poles = [[re, im], ...] (or one set per pose channel),
                 self_motion_poles, force_gain (k_F 1/s; or one per internal coordinate),
                 internal_setpoint = "squeeze N" (every tension -N, i.e. N newtons of
                 compression; every internal moment 0) or [t_1, ...] (one per internal
                 coordinate, N and N m; default all 0), self_motion = ["arm.joint", ...]
                 (one per redundant degree of freedom, e.g. each Panda's panda_joint7),
                 self_motion_setpoint = [...] (rad; default the start's angles),
                 orientation_reference (the chart's R_ref; default the path's start)
    [trajectory] kind* = "hold" (position*, orientation, duration) | "line_turn" (start*,
                 end*, duration*, axis, angle, start_orientation, profile) | "circle"
                 (center*, radius*, period*, normal, start_angle, turn_axis, turn_angle,
                 start_orientation, profile): closedchain.trajectories3d, of the centre of
                 mass and the rotation
    [simulation] ik_seed* = {arm = [q_1, ...], ...} (rad: where each arm's inverse
                 kinematics starts for the start pose; the path is then followed by
                 continuation), duration (default: the trajectory's), control_period
                 (default 1e-3), torque_limit (N m: one, or one per joint; default the
                 URDF's effort limits), rk4_substeps (default 4), plant = "reduced" |
                 "mujoco" | "pinocchio" (``--plant`` other than reduced overrides it),
                 initial_position (the centre of mass, m) and initial_orientation
                 (default: the path's start), input_delay (s, default 0) and
                 sensor_noise = {angle_std (rad), rate_std (rad/s), seed}: as planar
                 (closedchain.simulation.simulate; recorded in metrics.json)
    [limits]     as planar (closedchain.simulation.limits.RunLimits); tracking is the
                 centre of mass's error, the angle is that of R_d^T R

Unknown tables and keys, wrong types and bad values raise :class:`ConfigError` naming
the table, the key and the value. A scenario round-trips:
``parse_scenario_3d(scenario_document_3d(s)) == s`` (rotations are written as matrices).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .._checks import rotation_matrix
from ..errors import ClosedChainError, ConfigError
from ..model.internal3d import internal_names_3d
from ..model.urdf import quaternion_matrix
from ..simulation import RunLimits, SensorNoise
from ..trajectories3d import Circle3D, Hold3D, LineTurn3D
from ._config_build import _outer_loop
from ._schema3d import Scenario3DFile
from .config import _poles_document
from .mechanism3d_file import is_3d_document, mechanism3d_document, parse_mechanism3d, planar_only
from .schema import first_error
from .scenario3d import Scenario3D

__all__ = ["is_3d_document", "load_scenario_3d", "parse_scenario_3d", "planar_only", "scenario_document_3d"]

_TABLES = ("name", "mechanism", "arm", "object", "grasp", "controller", "trajectory", "simulation", "limits")
#: Scenario3D's keys that come from [controller] (its messages start with the key).
_CONTROLLER_KEYS = ("self_motion", "self_motion_setpoint", "internal_setpoint")


def _rotation(value, where: str) -> tuple:
    """A rotation matrix (tuple of rows) of a quaternion (x, y, z, w) or a matrix."""
    try:
        if value and not isinstance(value[0], list):
            return rotation_matrix(quaternion_matrix(value), where)
        return rotation_matrix(value, where)
    except ClosedChainError as error:
        raise ConfigError(f"{where} = {value!r}: {str(error).split(': ', 1)[-1]}") from None


def _trajectory(table):
    if table.kind == "hold":
        where = "[trajectory] orientation"
        return Hold3D(tuple(table.position), _rotation(table.orientation, where)), table.duration
    start = _rotation(table.start_orientation, "[trajectory] start_orientation")
    if table.kind == "line_turn":
        return LineTurn3D(
            tuple(table.start),
            tuple(table.end),
            table.duration,
            tuple(table.axis),
            table.angle,
            start,
            table.profile,
        ), table.duration
    return Circle3D(
        tuple(table.center),
        table.radius,
        tuple(table.normal),
        table.period,
        table.start_angle,
        tuple(table.turn_axis),
        table.turn_angle,
        start,
        table.profile,
    ), table.period


def _internal_setpoint(value, mechanism) -> tuple:
    names = internal_names_3d(mechanism)
    if value is None:
        return (0.0,) * len(names)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*squeeze\s+([-+0-9.eE]+)\s*", value)
        try:
            squeeze = float(match.group(1)) if match else float("nan")
        except ValueError:
            squeeze = float("nan")
        if not np.isfinite(squeeze) or squeeze < 0:
            raise ConfigError(
                f"[controller] internal_setpoint = {value!r}: expected 'squeeze N' "
                "(N >= 0 newtons of compression) or one number per internal "
                f"coordinate ({', '.join(names)})"
            )
        return tuple(-squeeze if n.startswith("tension") else 0.0 for n in names)
    if len(value) != len(names):
        raise ConfigError(
            f"[controller] internal_setpoint = {value!r}: expected {len(names)} "
            f"values (N, N m), one per internal coordinate ({', '.join(names)})"
        )
    return tuple(float(v) for v in value)


def _seeds(table, mechanism) -> tuple:
    names = [a.name for a in mechanism.arms]
    if sorted(table) != sorted(names):
        raise ConfigError(
            f"[simulation] ik_seed = {sorted(table)!r}: expected one seed per arm ({', '.join(names)})"
        )
    for arm in mechanism.arms:
        if len(table[arm.name]) != arm.n_joints:
            raise ConfigError(
                f"[simulation] ik_seed {arm.name} = {table[arm.name]!r}: expected "
                f"{arm.n_joints} angles (rad: {', '.join(arm.joint_names)})"
            )
    return tuple((a.name, tuple(float(v) for v in table[a.name])) for a in mechanism.arms)


def parse_scenario_3d(document: dict, *, source: str = "<config>", folder: str | Path = ".") -> Scenario3D:
    """Validate a parsed 3-D TOML ``document`` (relative urdf paths from ``folder``) and
    build its :class:`Scenario3D`.

    Parameters
    ----------
    document : dict
        The TOML tables (SI units: m, kg, s, rad, N, N m).
    source : str
        The file's name, for the messages.
    folder : str or Path
        Where relative urdf paths start.

    Returns
    -------
    Scenario3D

    Raises
    ------
    ConfigError
        One line naming ``source``, the table and the key: an unknown table or key, a
        wrong type or value, a scenario :class:`Scenario3D` rejects.
    """
    unknown = [k for k in document if k not in _TABLES]
    if unknown:
        raise ConfigError(
            f"{source}: unknown table or key {unknown[0]!r}; a 3-D scenario has "
            f"{', '.join(k if k == 'name' else f'[{k}]' for k in _TABLES)}"
        )
    mechanism = parse_mechanism3d(document, source=source, folder=folder)
    try:
        spec = Scenario3DFile.model_validate(document)
    except ValidationError as error:
        raise ConfigError(f"{source}: {first_error(error, document)}") from None
    where = "[controller]"
    try:
        controller, sim = spec.controller, spec.simulation
        outer = _outer_loop(controller)
        reference = (
            None
            if controller.orientation_reference is None
            else _rotation(controller.orientation_reference, "[controller] orientation_reference")
        )
        setpoint = _internal_setpoint(controller.internal_setpoint, mechanism)
        where = "[trajectory]"
        trajectory, default_duration = _trajectory(spec.trajectory)
        where = "[simulation]"
        scenario = Scenario3D(
            name=spec.name if spec.name is not None else Path(source).stem,
            mechanism=mechanism,
            trajectory=trajectory,
            duration=float(sim.duration if sim.duration is not None else default_duration),
            ik_seed=_seeds(sim.ik_seed, mechanism),
            outer_loop=outer,
            internal_setpoint=setpoint,
            self_motion=tuple(controller.self_motion),
            self_motion_setpoint=(
                None if controller.self_motion_setpoint is None else tuple(controller.self_motion_setpoint)
            ),
            orientation_reference=reference,
            control_period=float(sim.control_period),
            torque_limit=(
                sim.torque_limit if not isinstance(sim.torque_limit, list) else tuple(sim.torque_limit)
            ),
            rk4_substeps=sim.rk4_substeps,
            plant=sim.plant,
            limits=RunLimits(**spec.limits.model_dump()),
            initial_position=(None if sim.initial_position is None else tuple(sim.initial_position)),
            initial_orientation=(
                None
                if sim.initial_orientation is None
                else _rotation(sim.initial_orientation, "[simulation] initial_orientation")
            ),
            input_delay=float(sim.input_delay),
            sensor_noise=(None if sim.sensor_noise is None else SensorNoise(**sim.sensor_noise.model_dump())),
        )
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    except ClosedChainError as error:
        if str(error).split(" ", 1)[0] in _CONTROLLER_KEYS:  # Scenario3D's own checks
            where = "[controller]"
        raise ConfigError(f"{source}: {where} {error}") from None
    return scenario


def _matrix(rotation) -> list:
    return [list(row) for row in rotation]


def _trajectory_document(path) -> dict:
    if isinstance(path, Hold3D):
        return {"kind": "hold", "position": list(path.position), "orientation": _matrix(path.rotation)}
    if isinstance(path, LineTurn3D):
        return {
            "kind": "line_turn",
            "start": list(path.start),
            "end": list(path.end),
            "duration": path.duration,
            "axis": list(path.axis),
            "angle": path.angle,
            "start_orientation": _matrix(path.start_rotation),
            "profile": path.profile,
        }
    if isinstance(path, Circle3D):
        return {
            "kind": "circle",
            "center": list(path.center),
            "radius": path.radius,
            "period": path.period,
            "normal": list(path.normal),
            "start_angle": path.start_angle,
            "turn_axis": list(path.turn_axis),
            "turn_angle": path.turn_angle,
            "start_orientation": _matrix(path.start_rotation),
            "profile": path.profile,
        }
    raise ConfigError(f"trajectory {type(path).__name__}: not expressible in a scenario file")


def scenario_document_3d(scenario: Scenario3D) -> dict:
    """The scenario as a TOML-ready document (SI units, rotations as matrices) that
    :func:`parse_scenario_3d` reads back to an equal scenario.

    Parameters
    ----------
    scenario : Scenario3D

    Returns
    -------
    dict
        The tables (name, mechanism, arm, object, grasp, controller, trajectory,
        simulation, limits).

    Raises
    ------
    ConfigError
        A trajectory not expressible in a scenario file (a user's callable).
    """
    loop = scenario.outer_loop
    controller = {
        "position_poles": _poles_document(loop.position_poles),
        "force_gain": (loop.force_gain if not isinstance(loop.force_gain, tuple) else list(loop.force_gain)),
        "internal_setpoint": list(scenario.internal_setpoint),
        "self_motion": list(scenario.self_motion),
    }
    if loop.self_motion_poles is not None:
        controller["self_motion_poles"] = _poles_document(loop.self_motion_poles)
    if scenario.self_motion_setpoint is not None:
        controller["self_motion_setpoint"] = list(scenario.self_motion_setpoint)
    if scenario.orientation_reference is not None:
        controller["orientation_reference"] = _matrix(scenario.orientation_reference)
    limit = scenario.torque_limit
    simulation = {
        "ik_seed": {name: list(seed) for name, seed in scenario.ik_seed},
        "duration": scenario.duration,
        "control_period": scenario.control_period,
        "rk4_substeps": scenario.rk4_substeps,
        "plant": scenario.plant,
        **({} if limit is None else {"torque_limit": list(limit) if isinstance(limit, tuple) else limit}),
    }
    if scenario.initial_position is not None:
        simulation["initial_position"] = list(scenario.initial_position)
    if scenario.initial_orientation is not None:
        simulation["initial_orientation"] = _matrix(scenario.initial_orientation)
    if scenario.input_delay:
        simulation["input_delay"] = scenario.input_delay
    if scenario.sensor_noise is not None:
        simulation["sensor_noise"] = dataclasses.asdict(scenario.sensor_noise)
    return {
        "name": scenario.name,
        **mechanism3d_document(scenario.mechanism),
        "controller": controller,
        "trajectory": _trajectory_document(scenario.trajectory),
        "simulation": simulation,
        "limits": dataclasses.asdict(scenario.limits),
    }


def load_scenario_3d(path) -> Scenario3D:
    """Read and validate a 3-D scenario file (relative urdf paths from its folder).

    Parameters
    ----------
    path : str or Path
        A TOML file.

    Returns
    -------
    Scenario3D

    Raises
    ------
    ConfigError
        An unreadable file or a bad scenario (:func:`parse_scenario_3d`).
    """
    from .config import read_toml

    return parse_scenario_3d(read_toml(path), source=str(path), folder=Path(path).parent)
