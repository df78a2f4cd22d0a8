"""A complete 3-D simulation scenario: the chain, the controller's settings, the task, the run.

A :class:`Scenario3D` is what a 3-D TOML file describes (:mod:`.config3d`). The run starts
at rest with the object's centre of mass and rotation at the path's start (or
``initial_position`` / ``initial_orientation``), the joints from the closed chain's
inverse kinematics (:func:`closure_configuration`, seeded by ``ik_seed``), and the static
torques holding the object with the internal set-point
(:func:`~closedchain.model.statics3d.static_torques_3d`). Self-motion joints given a
set-point are held at it in that inverse kinematics (locked, the others solved); without
one the set-point is the start's angles. :func:`.path_checks3d.check_scenario_3d`
rejects a task the chain cannot do before anything runs; :func:`run_scenario_3d` runs it.

Plants: ``reduced`` (:class:`~closedchain.simulation.plant3d.ReducedPlant3D`), and the
engines ``mujoco`` / ``pinocchio``, looked up by name (:data:`ENGINE_PLANTS`, with
ReducedPlant3D's interface) so that they are used once installed in this build.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np

from .._checks import instance_of, non_negative, positive, sample_count
from ..control import ConstantForce, OuterLoop
from ..control.controller3d import TrajectoryForceController3D
from ..errors import ConfigError, ParameterError
from ..model.assembly3d import assemble_3d
from ..model.mechanism3d import Mechanism3D
from ..model.statics3d import static_torques_3d
from ..simulation import RunLimits, SensorNoise
from ..simulation.plant3d import ReducedPlant3D, SimulationResult3D, simulate_3d
from .metrics import TRACKING_AFTER, settling_time

__all__ = ["ENGINE_PLANTS", "PLANTS_3D", "Scenario3D", "ScenarioRun3D", "Start3D",
           "closure_configuration", "make_plant_3d", "plant_class_3d", "run_metrics_3d", "run_scenario_3d"]

PLANTS_3D = ("reduced", "mujoco", "pinocchio")
#: plant -> (module, class) of the engines' 3-D plants, constructed as
#: ``cls(mechanism, torque_limit=...)``.
ENGINE_PLANTS = {"mujoco": ("closedchain.simulation.mujoco3d", "MujocoPlant3D"),
                 "pinocchio": ("closedchain.simulation.pinocchio_plant3d", "PinocchioPlant3D")}


@functools.lru_cache(maxsize=32)
def _locked(mechanism: Mechanism3D, fixed: tuple) -> Mechanism3D:
    """The mechanism with the joints ``fixed`` ((``arm.joint``, value rad), ...) locked."""
    arms = []
    for arm in mechanism.arms:
        extra = tuple((name.split(".", 1)[1], value) for name, value in fixed
                      if name.split(".", 1)[0] == arm.name)
        arms.append(dataclasses.replace(arm, locked=arm.locked + extra) if extra else arm)
    return dataclasses.replace(mechanism, arms=tuple(arms))


def closure_configuration(mechanism: Mechanism3D, com, rotation, seeds, fixed=()) -> np.ndarray:
    """Joints q (n,) rad of the closed chain with the object's centre of mass at ``com``
    (3,) m and its rotation ``rotation`` (3, 3), by :func:`~closedchain.model.assembly3d.
    assemble_3d` from ``seeds`` (one (n_i,) per arm), the joints ``fixed`` ((``arm.joint``,
    value rad), ...) held at their values. Raises its one-line UnreachableError."""
    rotation = np.asarray(rotation, dtype=float)
    origin = np.asarray(com, dtype=float) - rotation @ np.array(mechanism.object.com)
    if not fixed:
        return assemble_3d(mechanism, origin, rotation, seeds)
    held = dict(fixed)
    names = mechanism.joint_names
    free = np.array([name not in held for name in names])
    flat = np.concatenate([np.asarray(s, dtype=float) for s in seeds])
    reduced = [flat[mechanism.joint_slice(a.name)][free[mechanism.joint_slice(a.name)]]
               for a in mechanism.arms]
    q = np.array([held.get(name, 0.0) for name in names])
    q[free] = assemble_3d(_locked(mechanism, tuple(fixed)), origin, rotation, reduced)
    return q


class Start3D(NamedTuple):
    """The run's start at rest: joints q (n,) rad, torques tau (n,) N m, and the
    self-motion set-point (rad, one per self-motion joint)."""

    q: np.ndarray
    tau: np.ndarray
    self_motion_setpoint: tuple


@dataclass(frozen=True)
class Scenario3D:
    """Everything one 3-D closed-loop run needs (frozen; SI units; see :mod:`.config3d`).

    mechanism: the :class:`Mechanism3D` (plant and controller). trajectory: a 3-D
    trajectory (``sample(t)``, :mod:`closedchain.trajectories3d`) of the centre of mass
    and the rotation. duration, control_period: s. ik_seed: ((arm, (n_i,) rad), ...) in
    arm order. outer_loop: poles and k_F. internal_setpoint: t_d (n_c - 6,) N, N m.
    self_motion: ``arm.joint`` names; self_motion_setpoint: rad (None: the start's).
    orientation_reference: the chart's R_ref (3, 3) (None: the path's start). torque_limit:
    N m, one or one per joint (None: the URDF's effort limits). rk4_substeps: per period.
    plant: one of :data:`PLANTS_3D`. limits: :class:`~closedchain.simulation.RunLimits`.
    initial_position (3,) m, initial_orientation (3, 3): the start (None: the path's).
    input_delay: s between computing a command and applying it (< duration). sensor_noise:
    a :class:`~closedchain.simulation.SensorNoise` on the measured joint angles and rates
    (None: none); both as the planar scenario's (:func:`~closedchain.simulation.simulate`).
    """

    name: str
    mechanism: Mechanism3D
    trajectory: Any         # a closedchain.trajectories3d trajectory: sample(t) -> PoseSample3D
    duration: float
    ik_seed: tuple
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    internal_setpoint: tuple = ()
    self_motion: tuple = ()
    self_motion_setpoint: tuple | None = None
    orientation_reference: tuple | None = None
    control_period: float = 1e-3
    torque_limit: float | tuple | None = None
    rk4_substeps: int = 4
    plant: str = "reduced"
    limits: RunLimits = field(default_factory=RunLimits)
    initial_position: tuple | None = None
    initial_orientation: tuple | None = None
    input_delay: float = 0.0
    sensor_noise: SensorNoise | None = None

    def __post_init__(self):
        instance_of(self.mechanism, Mechanism3D, "mechanism")
        if self.plant not in PLANTS_3D:
            raise ParameterError(f"plant = {self.plant!r}: expected one of "
                                 f"{', '.join(map(repr, PLANTS_3D))}")
        duration = positive(self.duration, "duration", "s")
        if self.control_period > duration:
            raise ParameterError(f"control_period = {self.control_period!r}: expected at most "
                                 f"the duration {duration:g} s")
        sample_count(duration, self.control_period)
        if not non_negative(self.input_delay, "input_delay", "s") < duration:
            raise ParameterError(f"input_delay = {self.input_delay!r}: expected less than the "
                                 f"duration {duration:g} s (no command would reach the plant)")
        if self.sensor_noise is not None:
            instance_of(self.sensor_noise, SensorNoise, "sensor_noise")
        names = self.mechanism.joint_names
        for joint in self.self_motion:
            if joint not in names:
                raise ParameterError(f"self_motion = {list(self.self_motion)!r}: {joint!r} is "
                                     f"not a joint of the chain (expected arm.joint, e.g. "
                                     f"{names[-1]!r})")
        if self.self_motion_setpoint is not None and len(self.self_motion_setpoint) != len(
                self.self_motion):
            raise ParameterError(f"self_motion_setpoint = {list(self.self_motion_setpoint)!r}: "
                                 f"expected {len(self.self_motion)} angles (rad), one per "
                                 "self_motion joint")
        if len(self.internal_setpoint) != self.mechanism.internal_count:
            raise ParameterError(f"internal_setpoint = {list(self.internal_setpoint)!r}: "
                                 f"expected {self.mechanism.internal_count} values")
        self.torque_limits()

    def measurement_noise(self) -> np.ndarray | None:
        """The run's noise rows (samples, 2 n) rad, rad/s (:meth:`SensorNoise.samples`, one
        row per control sample), or None without sensor noise."""
        if self.sensor_noise is None:
            return None
        samples = sample_count(self.duration, self.control_period) + 1
        return self.sensor_noise.samples(samples, self.mechanism.joint_count)

    def torque_limits(self) -> np.ndarray:
        """The torque limit per joint (n,) N m: ``torque_limit``, or the URDF's efforts."""
        n = self.mechanism.joint_count
        if self.torque_limit is None:
            return np.concatenate([arm.limits.effort for arm in self.mechanism.arms])
        limit = np.atleast_1d(np.asarray(self.torque_limit, dtype=float))
        if limit.shape not in ((1,), (n,)):
            raise ParameterError(f"torque_limit = {list(limit)!r}: expected one value or {n} "
                                 f"(one per joint: {', '.join(self.mechanism.joint_names)})")
        return np.broadcast_to(limit, (n,)).copy()

    def seeds(self) -> list[np.ndarray]:
        return [np.array(seed, dtype=float) for _, seed in self.ik_seed]

    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre of mass (3,) m, rotation (3, 3)) of the start."""
        sample = self.trajectory.sample(0.0)
        return (np.array(self.initial_position if self.initial_position is not None
                         else sample.position, dtype=float),
                np.array(self.initial_orientation if self.initial_orientation is not None
                         else sample.rotation, dtype=float))

    def fixed_joints(self, setpoint=None) -> tuple:
        """((``arm.joint``, rad), ...) the inverse kinematics holds: the self-motion set-point."""
        setpoint = self.self_motion_setpoint if setpoint is None else setpoint
        return () if setpoint is None else tuple(zip(self.self_motion, map(float, setpoint)))

    def start(self) -> Start3D:
        """The start at rest (:class:`Start3D`); UnreachableError where it does not exist."""
        return _start(self)

    def chart_reference(self) -> np.ndarray:
        """R_ref (3, 3) of the controller's chart."""
        return np.array(self.orientation_reference if self.orientation_reference is not None
                        else self.trajectory.sample(0.0).rotation, dtype=float)

    def controller(self) -> TrajectoryForceController3D:
        """The scenario's controller (built once per scenario: its graphs take seconds)."""
        return _controller(self)

    def build(self, plant: str | None = None):
        """(plant, controller); ``plant`` (default the scenario's) one of PLANTS_3D."""
        return make_plant_3d(plant or self.plant, self.mechanism, torque_limit=tuple(
            self.torque_limits()), substeps=self.rk4_substeps), self.controller()


@functools.lru_cache(maxsize=16)
def _start(scenario: Scenario3D) -> Start3D:
    com, rotation = scenario.start_pose()
    q = closure_configuration(scenario.mechanism, com, rotation, scenario.seeds(),
                              scenario.fixed_joints())
    names = scenario.mechanism.joint_names
    setpoint = (scenario.self_motion_setpoint if scenario.self_motion_setpoint is not None
                else tuple(float(q[names.index(j)]) for j in scenario.self_motion))
    return Start3D(q, static_torques_3d(scenario.mechanism, q, scenario.internal_setpoint),
                   setpoint)


def _controller(scenario: Scenario3D) -> TrajectoryForceController3D:
    reference = tuple(map(tuple, scenario.chart_reference().tolist()))
    return _build_controller(scenario.mechanism, scenario.trajectory, scenario.outer_loop,
                             scenario.internal_setpoint, scenario.self_motion,
                             scenario.start().self_motion_setpoint, reference)


@functools.lru_cache(maxsize=16)
def _build_controller(mechanism, trajectory, outer_loop, internal, joints, setpoint,
                      reference) -> TrajectoryForceController3D:
    """One controller per distinct set of what it depends on (scenarios that differ in
    their limits, duration or plant share it)."""
    return TrajectoryForceController3D(
        mechanism, trajectory, outer_loop=outer_loop, force_setpoint=ConstantForce(internal),
        self_motion=joints, self_motion_setpoint=setpoint or None,
        orientation_reference=reference)


def plant_class_3d(kind: str):
    """The class of the 3-D plant ``kind`` (:data:`PLANTS_3D`); an engine that is not in
    this build is a one-line ConfigError."""
    if kind == "reduced":
        return ReducedPlant3D
    if kind not in ENGINE_PLANTS:
        raise ConfigError(f"plant {kind!r}: expected one of {', '.join(map(repr, PLANTS_3D))}")
    module, name = ENGINE_PLANTS[kind]
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        raise ConfigError(f"plant {kind!r} for a 3-D scenario: not available in this build "
                          f"({module}.{name} is missing)") from None


def make_plant_3d(kind: str, mechanism: Mechanism3D, *, torque_limit, substeps: int = 4):
    """The 3-D plant ``kind`` of ``mechanism`` (:func:`plant_class_3d`); torque_limit N m,
    substeps: the reduced plant's RK4 steps per period."""
    cls = plant_class_3d(kind)
    if cls is ReducedPlant3D:
        return cls(mechanism, torque_limit=torque_limit, substeps=substeps)
    return cls(mechanism, torque_limit=torque_limit)


@dataclass(frozen=True)
class ScenarioRun3D:
    """A 3-D scenario with its result (:class:`SimulationResult3D`) and metrics (JSON-ready)."""

    scenario: Scenario3D
    result: SimulationResult3D
    metrics: dict
    plant: str = "reduced"


def run_scenario_3d(scenario: Scenario3D, *, plant: str | None = None,
                    progress: Callable[[int, int], None] | None = None) -> ScenarioRun3D:
    """Check, build and simulate ``scenario`` on ``plant`` (default the scenario's)."""
    from .path_checks3d import check_scenario_3d
    check_scenario_3d(scenario)
    kind = plant or scenario.plant
    engine, controller = scenario.build(kind)
    start = scenario.start()
    result = simulate_3d(engine, controller, q0=start.q, tau0=start.tau,
                         duration=scenario.duration, control_period=scenario.control_period,
                         limits=scenario.limits, input_delay=scenario.input_delay,
                         measurement_noise=scenario.measurement_noise(), progress=progress)
    metrics = run_metrics_3d(result, scenario)
    degrees = dict(zip((c.name for c in controller.system.channels),
                       controller.linearization.relative_degrees))
    return ScenarioRun3D(scenario, result, {**metrics, "plant": kind,
                                            "relative_degrees": degrees}, plant=kind)


def _stat(values, mask, kind):
    if not mask.any():
        return None
    chosen = values[mask]
    return float(np.sqrt(np.mean(chosen ** 2)) if kind == "rms" else np.max(chosen))


def run_metrics_3d(result: SimulationResult3D, scenario: Scenario3D) -> dict:
    """Metrics of a 3-D run (JSON-ready; SI units), the planar keys where they apply:
    status, message, failure, samples, settle_time_position_s (centre of mass within 1 mm
    of the desired one from then on), tracking_{rms,max}_after_0.5s_m,
    angle_error_max_after_0.5s_rad (of R_d^T R), force_error_max_after_{0.1,0.5}s_N,
    force_error_max_N (|t - t_d|), final_position_error_m, peak_torque_Nm and
    torque_limit_Nm (per joint), max_condition_number, max_closure_error_m; input_delay_s
    and sensor_noise (angle_std rad, rate_std rad/s, seed; None) of the scenario."""
    time = result.time
    tracking, angle, force = result.position_error, result.angle_error, result.force_error
    late = time >= TRACKING_AFTER - 1e-12
    every = np.ones(len(time), bool)
    any_samples = len(time) > 0
    metrics = {
        "status": result.status.value, "message": result.message,
        "failure": None if result.failure is None else result.failure.as_dict(),
        "samples": int(len(time)),
        "settle_time_position_s": settling_time(time, tracking, 1e-3) if result.completed
        else None,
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
        "sensor_noise": None if scenario.sensor_noise is None else dataclasses.asdict(
            scenario.sensor_noise),
    }
    for key, value in metrics.items():
        if isinstance(value, float) and not np.isfinite(value):
            raise ValueError(f"metric {key} is not finite ({value})")
    return metrics
