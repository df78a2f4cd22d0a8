"""Private helpers of :mod:`closedchain.analysis.scenario3d` (the public module is the API):
the checks of a scenario's fields, the closure's inverse kinematics and its locked
mechanism, the scenario's controller (one per distinct set of what it depends on), the
start at rest, the run and its metrics."""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING, Callable

import numpy as np

from .._checks import instance_of, non_negative, positive, sample_count
from ..control import ConstantForce
from ..control.controller3d import TrajectoryForceController3D
from ..errors import ParameterError
from ..model.assembly3d import assemble_3d
from ..model.mechanism3d import Mechanism3D
from ..model.statics3d import static_torques_3d
from ..simulation import SensorNoise
from ..simulation.plant3d import simulate_3d
from .metrics import TRACKING_AFTER, settling_time
from .plants3d import PLANTS_3D

if TYPE_CHECKING:
    from .scenario3d import Scenario3D, ScenarioRun3D, Start3D


def _check_fields(scenario: Scenario3D) -> None:
    """The checks of :class:`~closedchain.analysis.scenario3d.Scenario3D`'s fields (its
    ``Raises`` section)."""
    instance_of(scenario.mechanism, Mechanism3D, "mechanism")
    if scenario.plant not in PLANTS_3D:
        raise ParameterError(f"plant = {scenario.plant!r}: expected one of {', '.join(map(repr, PLANTS_3D))}")
    duration = positive(scenario.duration, "duration", "s")
    if scenario.control_period > duration:
        raise ParameterError(
            f"control_period = {scenario.control_period!r}: expected at most the duration {duration:g} s"
        )
    sample_count(duration, scenario.control_period)
    if not non_negative(scenario.input_delay, "input_delay", "s") < duration:
        raise ParameterError(
            f"input_delay = {scenario.input_delay!r}: expected less than the "
            f"duration {duration:g} s (no command would reach the plant)"
        )
    if scenario.sensor_noise is not None:
        instance_of(scenario.sensor_noise, SensorNoise, "sensor_noise")
    names = scenario.mechanism.joint_names
    for joint in scenario.self_motion:
        if joint not in names:
            raise ParameterError(
                f"self_motion = {list(scenario.self_motion)!r}: {joint!r} is "
                f"not a joint of the chain (expected arm.joint, e.g. "
                f"{names[-1]!r})"
            )
    setpoint = scenario.self_motion_setpoint
    if setpoint is not None and len(setpoint) != len(scenario.self_motion):
        raise ParameterError(
            f"self_motion_setpoint = {list(setpoint)!r}: "
            f"expected {len(scenario.self_motion)} angles (rad), one per "
            "self_motion joint"
        )
    if len(scenario.internal_setpoint) != scenario.mechanism.internal_count:
        raise ParameterError(
            f"internal_setpoint = {list(scenario.internal_setpoint)!r}: "
            f"expected {scenario.mechanism.internal_count} values"
        )
    scenario.torque_limits()


def _closure_configuration(mechanism: Mechanism3D, com, rotation, seeds, fixed=()) -> np.ndarray:
    """The body of :func:`~.scenario3d.closure_configuration`."""
    rotation = np.asarray(rotation, dtype=float)
    origin = np.asarray(com, dtype=float) - rotation @ np.array(mechanism.object.com)
    if not fixed:
        return assemble_3d(mechanism, origin, rotation, seeds)
    held = dict(fixed)
    names = mechanism.joint_names
    free = np.array([name not in held for name in names])
    flat = np.concatenate([np.asarray(s, dtype=float) for s in seeds])
    reduced = [
        flat[mechanism.joint_slice(a.name)][free[mechanism.joint_slice(a.name)]] for a in mechanism.arms
    ]
    q = np.array([held.get(name, 0.0) for name in names])
    q[free] = assemble_3d(_locked(mechanism, tuple(fixed)), origin, rotation, reduced)
    return q


@functools.lru_cache(maxsize=16)
def _start(scenario: Scenario3D) -> Start3D:
    from .scenario3d import Start3D, closure_configuration  # the public module's

    com, rotation = scenario.start_pose()
    q = closure_configuration(scenario.mechanism, com, rotation, scenario.seeds(), scenario.fixed_joints())
    names = scenario.mechanism.joint_names
    setpoint = (
        scenario.self_motion_setpoint
        if scenario.self_motion_setpoint is not None
        else tuple(float(q[names.index(j)]) for j in scenario.self_motion)
    )
    return Start3D(q, static_torques_3d(scenario.mechanism, q, scenario.internal_setpoint), setpoint)


@functools.lru_cache(maxsize=32)
def _locked(mechanism: Mechanism3D, fixed: tuple) -> Mechanism3D:
    """The mechanism with the joints ``fixed`` ((``arm.joint``, value rad), ...) locked."""
    arms = []
    for arm in mechanism.arms:
        extra = tuple(
            (name.split(".", 1)[1], value) for name, value in fixed if name.split(".", 1)[0] == arm.name
        )
        arms.append(dataclasses.replace(arm, locked=arm.locked + extra) if extra else arm)
    return dataclasses.replace(mechanism, arms=tuple(arms))


def _controller(scenario: Scenario3D) -> TrajectoryForceController3D:
    reference = tuple(map(tuple, scenario.chart_reference().tolist()))
    return _build_controller(
        scenario.mechanism,
        scenario.trajectory,
        scenario.outer_loop,
        scenario.internal_setpoint,
        scenario.self_motion,
        scenario.start().self_motion_setpoint,
        reference,
    )


@functools.lru_cache(maxsize=16)
def _build_controller(
    mechanism, trajectory, outer_loop, internal, joints, setpoint, reference
) -> TrajectoryForceController3D:
    """One controller per distinct set of what it depends on (scenarios that differ in
    their limits, duration or plant share it)."""
    return TrajectoryForceController3D(
        mechanism,
        trajectory,
        outer_loop=outer_loop,
        force_setpoint=ConstantForce(internal),
        self_motion=joints,
        self_motion_setpoint=setpoint or None,
        orientation_reference=reference,
    )


def _stat(values, mask, kind):
    if not mask.any():
        return None
    chosen = values[mask]
    return float(np.sqrt(np.mean(chosen**2)) if kind == "rms" else np.max(chosen))


def _metrics_3d(result, scenario) -> dict:
    """The body of :func:`~.scenario3d.run_metrics_3d`."""
    time = result.time
    tracking, angle, force = result.position_error, result.angle_error, result.force_error
    late = time >= TRACKING_AFTER - 1e-12
    every = np.ones(len(time), bool)
    any_samples = len(time) > 0
    metrics = {
        "status": result.status.value,
        "message": result.message,
        "failure": None if result.failure is None else result.failure.as_dict(),
        "samples": int(len(time)),
        "settle_time_position_s": settling_time(time, tracking, 1e-3) if result.completed else None,
        "tracking_rms_after_0.5s_m": _stat(tracking, late, "rms"),
        "tracking_max_after_0.5s_m": _stat(tracking, late, "max"),
        "angle_error_max_after_0.5s_rad": _stat(angle, late, "max"),
        "force_error_max_after_0.1s_N": _stat(force, time >= 0.1 - 1e-12, "max"),
        "force_error_max_after_0.5s_N": _stat(force, late, "max"),
        "force_error_max_N": _stat(force, every, "max"),
        "final_position_error_m": float(tracking[-1]) if any_samples else None,
        "peak_torque_Nm": np.abs(result.torque).max(axis=0).tolist() if any_samples else None,
        "torque_limit_Nm": scenario.torque_limits().tolist(),
        "max_condition_number": _stat(result.condition_number, every, "max"),
        "max_closure_error_m": _stat(result.closure_error, every, "max"),
        "input_delay_s": float(scenario.input_delay),
        "sensor_noise": None if scenario.sensor_noise is None else dataclasses.asdict(scenario.sensor_noise),
    }
    for key, value in metrics.items():
        if isinstance(value, float) and not np.isfinite(value):
            raise ValueError(f"metric {key} is not finite ({value})")
    return metrics


def _run(
    scenario: Scenario3D, plant: str | None, progress: Callable[[int, int], None] | None
) -> ScenarioRun3D:
    """The body of :func:`~.scenario3d.run_scenario_3d`."""
    from .path_checks3d import check_scenario_3d  # it imports the public module
    from .scenario3d import ScenarioRun3D  # the public module's

    check_scenario_3d(scenario)
    kind = plant or scenario.plant
    engine, controller = scenario.build(kind)
    start = scenario.start()
    result = simulate_3d(
        engine,
        controller,
        q0=start.q,
        tau0=start.tau,
        duration=scenario.duration,
        control_period=scenario.control_period,
        limits=scenario.limits,
        input_delay=scenario.input_delay,
        measurement_noise=scenario.measurement_noise(),
        progress=progress,
    )
    metrics = _metrics_3d(result, scenario)
    degrees = dict(
        zip((c.name for c in controller.system.channels), controller.linearization.relative_degrees)
    )
    return ScenarioRun3D(
        scenario, result, {**metrics, "plant": kind, "relative_degrees": degrees}, plant=kind
    )
