"""Scenario files (TOML) <-> :class:`~.scenario.Scenario`, with one-line errors.

Tables and keys (SI units: m, kg, s, rad, N, N m; every key optional unless marked *):

    name = "..."
    [[arm]]      name*, links* = [{length*, mass, com = [x, y], inertia}, ...], base = [x, y],
                 base_angle, joint_offsets = [...], joint_limits = [[lo, hi], ...], elbow = 1 | -1
    [object]     kind = "point" | "rigid", mass*, inertia (rigid*), com = [x, y]
    [[grasp]]    arm*, point = [x, y] (object frame), kind = "pin" | "rigid", angle
    [mechanism]  gravity, self_motion = ["arm.k", ...], coordinates = "arm" (the reduced
                 plant integrates that arm's joints; default: the object pose)
                 -- or, without [[arm]], the paper's five-bar: base_separation, left_links =
                 [l1, l2], right_links = [l3, l4], object_mass, gravity, elbow_signs = [s2, s4]
    [controller] nominal_mass, nominal_inertia, nominal_com = [x, y], links = "plant" | "massless",
                 position_poles = [[re, im], ...] (or one such list per motion channel),
                 self_motion_poles, force_gain (or one per internal channel),
                 force_setpoint = [...] (one per internal coordinate),
                 internal_forces = "paper" | "virtual_linkage", motion = "object" | "arm",
                 self_motion_setpoint = [...], gain_design = "continuous" | "sampled" (the
                 outer loop re-designed for the control period and input delay), integral,
                 integral_pole, anti_windup (see .remedy_options)
    [adaptation] the object-mass (and inertia) estimator: gain, initial_mass, mass_bounds,
                 parameters, initial_inertia, inertia_bounds, prior_spread, com_radius (.remedy_options)
    [trajectory] kind* = "line" (start*, end*, duration*, profile) | "circle" (center*,
                 radius*, period*, start_angle, direction) | "figure_eight" (center*,
                 half_width*, half_height*, period*) | "hold" (point*, duration);
                 [trajectory.rotation] end_angle*, duration*, start_angle, profile (rigid objects)
    [simulation] initial_position = [x, y (, angle)], initial_self_motion = [...], duration,
                 control_period, torque_limit (or one per joint), initial_torques =
                 "equilibrium" | "zero", rk4_substeps, integrator = "rk4" | "solve_ivp",
                 input_delay (s, default 0), sensor_noise = {angle_std (rad), rate_std
                 (rad/s), seed} (noise on the measured joint angles and rates; default none)
    [limits]     tracking_tolerance_m, angle_tolerance_rad, force_tolerance_N, tracking_after_s,
                 force_after_s, divergence_factor_tracking, divergence_factor_force,
                 closure_limit_m (when a run has failed or missed its tolerances:
                 closedchain.simulation.limits)
    [friction]   setpoint = "online" | "constant", margin (N, default 0.5), [[friction.contact]]
                 grasp*, normal* = [x, y] (object frame, into the object), mu*, crush_limit*
                 (N): one point contact per grasp (see :mod:`.friction`)
    [sweep]      read by ``closedchain sweep`` only (see :mod:`.sweep`)
    [actuator_failure] time* (s, within the run), joint* = "arm.k", mode = "zero" | "stuck",
                 switch = true | false (the controller switches to the reduced outputs at
                 the failure, or keeps commanding the dead joint), keep = [names] (the
                 internal coordinates kept; default the best-conditioned; closedchain.
                 control.actuator_loss), detect = "declared" | "residual" (threshold N m,
                 consecutive, window, armed_after s, time_constant s: failure_detection)

Defaults are the paper's (Section IV): the five-bar, its poles, k_F = 300 1/s and F_I,d =
(1.0, 1.5) N; a missing initial_position starts on the path, a missing duration is the
line's duration or one period. Unknown keys, wrong types and bad values raise
:class:`ConfigError` whose one-line message names the file, the key and the value. A
scenario round-trips: ``parse_scenario(scenario_document(s)) == s``.
"""

from __future__ import annotations

import dataclasses
import math
import stat
import tomllib
from pathlib import Path

from pydantic import ValidationError

from ..errors import ClosedChainError, ConfigError
from ..model.mechanism import Mechanism, PointObject
from ..trajectories import Circle, FigureEight, Hold, Line, Turning
from ._config_build import _mechanism, _outer_loop, _scenario, _trajectory
from .actuator_loss import failure_document
from .friction import friction_document, friction_spec
from .mechanism3d_file import is_3d_document, planar_only
from . import remedy_options as remedies
from .schema import MAGNITUDE, MAX_SUBSTEPS, ScenarioFile, first_error, is_number
from .scenario import Scenario

__all__ = [
    "MAGNITUDE",
    "MAX_SUBSTEPS",
    "dump_scenario",
    "is_3d_document",
    "is_number",
    "load_scenario",
    "parse_scenario",
    "read_toml",
    "scenario_document",
]


def parse_scenario(document: dict, *, source: str = "<config>") -> Scenario:
    """Validate a parsed TOML ``document`` and build its :class:`Scenario`.

    Parameters
    ----------
    document : dict
        The parsed TOML (tables and keys: the module docstring; SI units).
    source : str
        The file's name in messages (its stem: the default scenario name).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        One line naming ``source``, the key and the value (3-D: :mod:`.config3d`).
    """
    planar_only(document, source)  # a 3-D file: closedchain.analysis.config3d
    try:
        spec = ScenarioFile.model_validate(document)
    except ValidationError as error:
        raise ConfigError(f"{source}: {first_error(error, document)}") from None
    name = spec.name if spec.name is not None else Path(source).stem
    where = "[mechanism]"
    try:
        mechanism = _mechanism(spec)
        where = "[controller]"
        outer = _outer_loop(spec.controller)
        integral = remedies.integral_option(spec.controller)
        where = "[adaptation]"
        adaptation = remedies.adaptation_option(spec.adaptation)
        where = "[trajectory]"
        trajectory, default_duration = _trajectory(spec.trajectory)
        where = "[friction]"
        friction = friction_spec(spec.friction, mechanism)
        where = "[simulation]"
        return remedies.with_remedies(
            _scenario(spec, name, mechanism, outer, trajectory, default_duration, friction),
            integral,
            adaptation,
        )
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None
    except ClosedChainError as error:
        raise ConfigError(f"{source}: {where} {error}") from None


# ----------------------------------------------------------------------- writing
def _trajectory_document(trajectory) -> dict:
    rotation = None
    if isinstance(trajectory, Turning):
        rotation = {
            "start_angle": trajectory.start_angle,
            "end_angle": trajectory.end_angle,
            "duration": trajectory.duration,
            "profile": trajectory.profile,
        }
        trajectory = trajectory.path
    if isinstance(trajectory, Line):
        table = {
            "kind": "line",
            "start": list(trajectory.start),
            "end": list(trajectory.end),
            "duration": trajectory.duration,
            "profile": trajectory.profile,
        }
    elif isinstance(trajectory, Circle):
        table = {
            "kind": "circle",
            "center": list(trajectory.center),
            "radius": trajectory.radius,
            "period": trajectory.period,
            "start_angle": trajectory.start_angle,
            "direction": trajectory.direction,
        }
    elif isinstance(trajectory, FigureEight):
        table = {
            "kind": "figure_eight",
            "center": list(trajectory.center),
            "half_width": trajectory.half_width,
            "half_height": trajectory.half_height,
            "period": trajectory.period,
        }
    elif isinstance(trajectory, Hold):
        table = {"kind": "hold", "point": list(trajectory.point)}
    else:
        raise ConfigError(
            f"trajectory {type(trajectory).__name__}: not expressible in a scenario file (a Python callable)"
        )
    return {**table, **({"rotation": rotation} if rotation else {})}


def _mechanism_document(mechanism: Mechanism) -> dict:
    arms = [
        {
            "name": a.name,
            "base": list(a.base),
            "base_angle": a.base_angle,
            "elbow": a.elbow,
            "joint_offsets": list(a.joint_offsets),
            # com: None at input, a pair after Link's init (type: ignore below)
            "links": [
                {
                    "length": k.length,
                    "mass": k.mass,
                    "com": list(k.com),  # type: ignore[arg-type]
                    "inertia": k.inertia,
                }
                for k in a.links
            ],
            **({"joint_limits": [list(j) for j in a.joint_limits]} if a.joint_limits else {}),
        }
        for a in mechanism.arms
    ]
    obj = mechanism.object
    body = (
        {"kind": "point", "mass": obj.mass}
        if isinstance(obj, PointObject)
        else {"kind": "rigid", "mass": obj.mass, "inertia": obj.inertia, "com": list(obj.com)}
    )
    grasps = [
        {"arm": g.arm, "point": list(g.point), "kind": g.kind.value, "angle": g.angle}
        for g in mechanism.grasps
    ]
    table = {"gravity": mechanism.gravity, "self_motion": list(mechanism.self_motion)}
    if mechanism.coordinates is not None:
        table["coordinates"] = mechanism.coordinates
    return {"mechanism": table, "arm": arms, "object": body, "grasp": grasps}


def _poles_document(poles) -> list:
    if poles and not isinstance(poles[0], complex):
        return [_poles_document(channel) for channel in poles]
    return [[p.real, p.imag] for p in poles]


def scenario_document(scenario: Scenario) -> dict:
    """The scenario as a TOML-ready document (SI units): what :func:`parse_scenario` reads
    back to an equal scenario; also stored beside every run's metrics.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict
    """
    loop = scenario.outer_loop
    controller = {
        "links": scenario.controller_links,
        "position_poles": _poles_document(loop.position_poles),
        "force_gain": (loop.force_gain if not isinstance(loop.force_gain, tuple) else list(loop.force_gain)),
        "force_setpoint": list(scenario.force_setpoint),
        "gain_design": scenario.gain_design,
    }
    optional = {
        "nominal_mass": scenario.nominal_mass,
        "nominal_inertia": scenario.nominal_inertia,
        "internal_forces": getattr(scenario.internal_forces, "value", scenario.internal_forces),
        "motion": scenario.motion,
        "nominal_com": list(scenario.nominal_com or ()) or None,
        "self_motion_setpoint": (
            None if scenario.self_motion_setpoint is None else list(scenario.self_motion_setpoint)
        ),
    }
    if loop.self_motion_poles is not None:
        optional["self_motion_poles"] = _poles_document(loop.self_motion_poles)
    optional.update(remedies.integral_document(scenario.integral))
    controller.update({k: v for k, v in optional.items() if v is not None})
    simulation = {
        "initial_position": list(scenario.initial_position),
        "duration": scenario.duration,
        "control_period": scenario.control_period,
        "torque_limit": (
            scenario.torque_limit
            if not isinstance(scenario.torque_limit, tuple)
            else list(scenario.torque_limit)
        ),
        "initial_torques": scenario.initial_torques,
        "rk4_substeps": scenario.rk4_substeps,
        "integrator": scenario.method,
        "input_delay": scenario.input_delay,
    }
    if scenario.sensor_noise is not None:
        simulation["sensor_noise"] = dataclasses.asdict(scenario.sensor_noise)
    if scenario.initial_self_motion:
        simulation["initial_self_motion"] = list(scenario.initial_self_motion)
    failure = scenario.actuator_failure
    return {
        "name": scenario.name,
        **_mechanism_document(scenario.mechanism),
        "controller": controller,
        "trajectory": _trajectory_document(scenario.trajectory),
        "simulation": simulation,
        "limits": dataclasses.asdict(scenario.limits),
        **({"friction": friction_document(scenario.friction)} if scenario.friction else {}),
        **(
            {}
            if failure is None
            else {"actuator_failure": failure_document(failure, scenario.failure_detection)}
        ),
        **remedies.adaptation_document(scenario.adaptation),
    }


def dump_scenario(scenario: Scenario) -> str:
    """The scenario as TOML text (see :func:`scenario_document`).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        A value of the document is not finite (TOML would write inf or nan).
    """
    import tomli_w

    document = scenario_document(scenario)
    for value in _numbers(document):
        if not math.isfinite(value):
            raise ConfigError(f"scenario {scenario.name!r}: a value is not finite ({value})")
    return tomli_w.dumps(document)


def _numbers(value):
    if isinstance(value, dict):
        for item in value.values():
            yield from _numbers(item)
    elif isinstance(value, list):
        for item in value:
            yield from _numbers(item)
    elif isinstance(value, float):
        yield value


def read_toml(path, what: str = "scenario file") -> dict:
    """The parsed TOML document at ``path`` (UTF-8; a byte-order mark is accepted).

    Parameters
    ----------
    path : str or Path
    what : str
        What it is, in messages.

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        ``path`` is "-", missing, unreadable, not a regular file, or not valid TOML.
    """
    if str(path) == "-":
        raise ConfigError(
            f"-: reading the {what} from standard input is not supported; give its "
            "path (./- for a file named -)"
        )
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {what}: {error.strerror}") from None
    if not stat.S_ISREG(mode):
        kind = (
            "a folder"
            if stat.S_ISDIR(mode)
            else "a FIFO (named pipe)"
            if stat.S_ISFIFO(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "not a regular file"
        )
        raise ConfigError(f"{path}: is {kind}, not a {what} (expected a TOML file)")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a BOM is not an error
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {what}: {error.strerror}") from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        A missing or malformed file.
    """
    return parse_scenario(read_toml(path), source=str(path))
