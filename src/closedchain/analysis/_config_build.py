"""The planar scenario's parts from its validated tables (private: :mod:`.config` is the API).

:func:`~.config.parse_scenario` validates a TOML document against
:class:`~.schema.ScenarioFile`; these build, from its tables, the mechanism (``[[arm]]``,
``[object]``, ``[[grasp]]`` or the five-bar preset), the outer loop's poles and gains, the
trajectory and the :class:`~.scenario.Scenario` with its ``[simulation]``, ``[limits]`` and
``[actuator_failure]``, each problem a one-line :class:`ConfigError`. Moved here so that
the file module stays small. Units: m, kg, s, rad, N, N m.
"""

from __future__ import annotations

import dataclasses

from .._checks import sample_count
from ..control import OuterLoop
from ..control.actuator_loss import ActuatorFailure
from ..errors import ClosedChainError, ConfigError, ParameterError
from ..model import FiveBar
from ..model.mechanism import Arm, Grasp, GraspKind, Link, Mechanism, PointObject, RigidObject
from ..simulation import RunLimits, SensorNoise
from ..trajectories import Circle, FigureEight, Hold, Line, Trajectory, Turning
from .actuator_loss import detection_from_table
from .schema import ScenarioFile
from .scenario import Scenario

_PRESET_KEYS = ("base_separation", "left_links", "right_links", "object_mass", "elbow_signs")


def _mechanism(spec: ScenarioFile) -> Mechanism:
    table = spec.mechanism
    preset = {k: getattr(table, k) for k in _PRESET_KEYS if getattr(table, k) is not None}
    if not spec.arm:
        if spec.object is not None or spec.grasp:
            raise ConfigError("[object] and [[grasp]] need [[arm]] tables")
        # (ignores here) the schema checked each list's length; the dataclasses convert at init
        five = FiveBar(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in preset.items()},  # type: ignore[arg-type]
            gravity=table.gravity,
        )
        return five.mechanism()
    if preset:
        raise ConfigError(
            f"[mechanism] {', '.join(preset)}: the five-bar preset's keys cannot go with [[arm]] tables"
        )
    if spec.object is None:
        raise ConfigError("[object]: missing (the mechanism has [[arm]] tables)")
    arms = tuple(
        Arm(
            a.name,
            tuple(
                Link(
                    k.length,
                    k.mass,
                    None if k.com is None else tuple(k.com),  # type: ignore[arg-type]
                    k.inertia,
                )
                for k in a.links
            ),
            tuple(a.base),  # type: ignore[arg-type]
            a.base_angle,
            None if a.joint_offsets is None else tuple(a.joint_offsets),  # type: ignore[arg-type]
            None if a.joint_limits is None else tuple(map(tuple, a.joint_limits)),  # type: ignore[arg-type]
            a.elbow,
        )
        for a in spec.arm
    )
    obj = spec.object
    if obj.kind == "point":
        if obj.inertia is not None or obj.com != [0.0, 0.0]:
            raise ConfigError("[object] inertia, com: a point object has neither")
        body = PointObject(obj.mass)
    else:
        if obj.inertia is None:
            raise ConfigError("[object] inertia: missing; a rigid object needs it (kg m^2)")
        body = RigidObject(obj.mass, obj.inertia, tuple(obj.com))  # type: ignore[arg-type, assignment]
    grasps = tuple(Grasp(g.arm, tuple(g.point), GraspKind(g.kind), g.angle) for g in spec.grasp)  # type: ignore[arg-type]
    return Mechanism(
        arms,
        body,
        grasps,
        gravity=table.gravity,
        self_motion=tuple(table.self_motion),
        coordinates=table.coordinates,
        name=spec.name or "mechanism",
    )


def _poles(value):
    if value is None:
        return None
    if value and isinstance(value[0][0], list):
        return tuple(tuple(complex(re, im) for re, im in channel) for channel in value)
    return tuple(complex(re, im) for re, im in value)


def _outer_loop(table) -> OuterLoop:
    options = {}
    if table.position_poles is not None:
        options["position_poles"] = _poles(table.position_poles)
    if table.self_motion_poles is not None:
        options["self_motion_poles"] = _poles(table.self_motion_poles)
    if table.force_gain is not None:
        options["force_gain"] = (
            table.force_gain if not isinstance(table.force_gain, list) else tuple(table.force_gain)
        )
    return OuterLoop(**options)


def _trajectory(table):
    kind = table.kind
    path: Trajectory
    if kind == "line":
        path, duration = (
            Line(tuple(table.start), tuple(table.end), table.duration, table.profile),
            table.duration,
        )
    elif kind == "circle":
        path, duration = (
            Circle(tuple(table.center), table.radius, table.period, table.start_angle, table.direction),
            table.period,
        )
    elif kind == "figure_eight":
        path, duration = (
            FigureEight(tuple(table.center), table.half_width, table.half_height, table.period),
            table.period,
        )
    else:
        path, duration = Hold(tuple(table.point)), table.duration
    if table.rotation is not None:
        rotation = table.rotation
        path = Turning(path, rotation.start_angle, rotation.end_angle, rotation.duration, rotation.profile)
    return path, duration


def _scenario(spec, name, mechanism, outer, trajectory, default_duration, friction=None) -> Scenario:
    sim, controller = spec.simulation, spec.controller
    duration = float(sim.duration if sim.duration is not None else default_duration)
    period = float(sim.control_period)
    if period > duration:
        raise ConfigError(
            f"[simulation] control_period = {period!r}: expected at most the duration {duration:g} s"
        )
    try:
        sample_count(
            duration,
            period,
            name="duration" if sim.duration is not None else "duration (not given: the trajectory's)",
        )
    except ParameterError as error:
        raise ConfigError(f"[simulation] {error}") from None
    size = mechanism.object.pose_size
    start = (
        sim.initial_position
        if sim.initial_position is not None
        else trajectory.sample(0.0).pose_jet(size)[0].tolist()
    )
    if len(start) != size:
        raise ConfigError(
            f"[simulation] initial_position = {start!r}: expected {size} values "
            f"(the object's pose: {'x, y, angle' if size == 3 else 'x, y'})"
        )
    motion = tuple(sim.initial_self_motion or ())
    if len(motion) != len(mechanism.self_motion):
        raise ConfigError(
            f"[simulation] initial_self_motion = {list(motion)!r}: expected "
            f"{len(mechanism.self_motion)} angles (rad) for "
            f"{', '.join(mechanism.self_motion) or 'no self-motion joints'}"
        )
    scenario = Scenario(
        name=name,
        trajectory=trajectory,
        initial_position=tuple(float(v) for v in start),
        duration=duration,
        mechanism=mechanism,
        nominal_mass=controller.nominal_mass,
        nominal_inertia=controller.nominal_inertia,
        controller_links=controller.links,
        outer_loop=outer,
        force_setpoint=tuple(controller.force_setpoint or (1.0, 1.5)),
        internal_forces=controller.internal_forces,
        motion=controller.motion,
        initial_self_motion=motion,
        nominal_com=controller.nominal_com,
        self_motion_setpoint=(
            None if controller.self_motion_setpoint is None else tuple(controller.self_motion_setpoint)
        ),
        control_period=period,
        torque_limit=(
            sim.torque_limit if not isinstance(sim.torque_limit, list) else tuple(sim.torque_limit)
        ),
        initial_torques=sim.initial_torques,
        rk4_substeps=sim.rk4_substeps,
        method=sim.integrator,
        limits=RunLimits(**spec.limits.model_dump()),
        input_delay=float(sim.input_delay),
        sensor_noise=(None if sim.sensor_noise is None else SensorNoise(**sim.sensor_noise.model_dump())),
        gain_design=controller.gain_design,
        friction=friction,
    )
    if scenario.input_delay >= duration:
        raise ConfigError(
            f"[simulation] input_delay = {scenario.input_delay!r}: expected less "
            f"than the duration {duration:g} s (no command would reach the plant)"
        )
    try:
        controller = scenario.controller()  # outputs, counts, set-point sizes: its checks
    except ClosedChainError as error:
        raise ConfigError(f"[controller] {error}") from None
    return _with_failure(spec, scenario, controller)


def _with_failure(spec, scenario: Scenario, controller) -> Scenario:
    """The scenario with its ``[actuator_failure]``, checked against the chain and the run."""
    table = spec.actuator_failure
    if table is None:
        return scenario
    try:
        failure = ActuatorFailure(
            table.time,
            table.joint,
            table.mode,
            table.switch,
            None if table.keep is None else tuple(table.keep),
        )
        failure.check(controller.system, scenario.duration)
        detection = detection_from_table(table, failure, scenario.control_period)
    except ClosedChainError as error:
        raise ConfigError(str(error).replace("actuator_failure ", "[actuator_failure] ", 1)) from None
    return dataclasses.replace(scenario, actuator_failure=failure, failure_detection=detection)
