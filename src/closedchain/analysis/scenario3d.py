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

Plants: ``reduced`` and the engines ``mujoco`` / ``pinocchio``, by name (:mod:`.plants3d`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import numpy as np

from .._checks import sample_count
from ..control import OuterLoop
from ..control.controller3d import TrajectoryForceController3D
from ..errors import ParameterError
from ..model.mechanism3d import Mechanism3D
from ..simulation import RunLimits, SensorNoise
from ..simulation.plant3d import SimulationResult3D
from ._scenario3d import _check_fields, _closure_configuration, _controller, _metrics_3d, _run, _start
from .plants3d import ENGINE_PLANTS, PLANTS_3D, make_plant_3d, plant_class_3d

__all__ = [
    "ENGINE_PLANTS",
    "PLANTS_3D",
    "Scenario3D",
    "ScenarioRun3D",
    "Start3D",
    "closure_configuration",
    "make_plant_3d",
    "plant_class_3d",
    "run_metrics_3d",
    "run_scenario_3d",
]


def closure_configuration(mechanism: Mechanism3D, com, rotation, seeds, fixed=()) -> np.ndarray:
    """Joints of the closed chain with the object's centre of mass at ``com`` and its
    rotation ``rotation``, by :func:`~closedchain.model.assembly3d.assemble_3d`.

    Parameters
    ----------
    mechanism : Mechanism3D
    com : array_like, shape (3,)
        m.
    rotation : array_like, shape (3, 3)
        The object's rotation (world from object).
    seeds : sequence of array_like
        One (n_arm,) per arm, rad: the inverse kinematics' start.
    fixed : tuple of (str, float)
        (``arm.joint``, rad) pairs held at their values (the others solved).

    Returns
    -------
    ndarray, shape (n_q,)
        q, rad.

    Raises
    ------
    UnreachableError
        No closed configuration from the seeds (one line, naming the arm).
    """
    return _closure_configuration(mechanism, com, rotation, seeds, fixed)


class Start3D(NamedTuple):
    """The run's start at rest.

    Attributes
    ----------
    q, tau : ndarray, shape (n_q,)
        Joints (rad) and the static torques holding the object (N m).
    self_motion_setpoint : tuple of float
        rad, one per self-motion joint.
    """

    q: np.ndarray
    tau: np.ndarray
    self_motion_setpoint: tuple


@dataclass(frozen=True)
class Scenario3D:
    """Everything one 3-D closed-loop run needs (frozen; SI units; see :mod:`.config3d`).

    Attributes
    ----------
    name : str
    mechanism : Mechanism3D
        Plant and controller.
    trajectory : Hold3D or LineTurn3D or Circle3D
        ``sample(t)`` (:mod:`closedchain.trajectories3d`) of the centre of mass and rotation.
    duration, control_period : float
        s.
    ik_seed : tuple of (str, tuple of float)
        (arm, (n_arm,) rad) in arm order.
    outer_loop : OuterLoop
        Poles (1/s) and k_F (1/s).
    internal_setpoint : tuple of float
        t_d (n_int = n_c - 6 entries), N [N m].
    self_motion : tuple of str
        ``arm.joint`` names.
    self_motion_setpoint : tuple of float or None
        rad (None: the start's).
    orientation_reference : tuple or None
        The chart's R_ref (3, 3) (None: the path's start).
    torque_limit : float or tuple of float or None
        N m, one or one per joint (None: the URDF's effort limits).
    rk4_substeps : int
        Per control period.
    plant : str
        One of :data:`PLANTS_3D`.
    limits : RunLimits
        :class:`~closedchain.simulation.RunLimits`.
    initial_position, initial_orientation : tuple or None
        The start's centre of mass (3,) m and rotation (3, 3) (None: the path's).
    input_delay : float
        s between computing a command and applying it (< duration).
    sensor_noise : SensorNoise or None
        On the measured joint angles and rates (None: none); both as the planar
        scenario's (:func:`~closedchain.simulation.simulate`).

    Raises
    ------
    ParameterError
        A mechanism not a Mechanism3D, an unknown plant, a bad duration, period, delay,
        noise, self-motion joint or set-point, internal set-point or torque limit.
    """

    name: str
    mechanism: Mechanism3D
    trajectory: Any  # a closedchain.trajectories3d trajectory: sample(t) -> PoseSample3D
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
        _check_fields(self)

    def measurement_noise(self) -> np.ndarray | None:
        """The run's noise rows (:meth:`SensorNoise.samples`, one per control sample).

        Returns
        -------
        ndarray, shape (samples, 2 n_q), or None
            rad, rad/s; None without sensor noise.
        """
        if self.sensor_noise is None:
            return None
        samples = sample_count(self.duration, self.control_period) + 1
        return self.sensor_noise.samples(samples, self.mechanism.joint_count)

    def torque_limits(self) -> np.ndarray:
        """The torque limit per joint: ``torque_limit``, or the URDF's efforts.

        Returns
        -------
        ndarray, shape (n_q,)
            N m.

        Raises
        ------
        ParameterError
            ``torque_limit`` neither one value nor one per joint.
        """
        n = self.mechanism.joint_count
        if self.torque_limit is None:
            return np.concatenate([arm.limits.effort for arm in self.mechanism.arms])
        limit = np.atleast_1d(np.asarray(self.torque_limit, dtype=float))
        if limit.shape not in ((1,), (n,)):
            raise ParameterError(
                f"torque_limit = {list(limit)!r}: expected one value or {n} "
                f"(one per joint: {', '.join(self.mechanism.joint_names)})"
            )
        return np.broadcast_to(limit, (n,)).copy()

    def seeds(self) -> list[np.ndarray]:
        """The inverse kinematics' seeds.

        Returns
        -------
        list of ndarray
            One (n_arm,) per arm, rad.
        """
        return [np.array(seed, dtype=float) for _, seed in self.ik_seed]

    def start_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The start's pose.

        Returns
        -------
        com : ndarray, shape (3,)
            m.
        rotation : ndarray, shape (3, 3)
        """
        sample = self.trajectory.sample(0.0)
        return (
            np.array(
                self.initial_position if self.initial_position is not None else sample.position, dtype=float
            ),
            np.array(
                self.initial_orientation if self.initial_orientation is not None else sample.rotation,
                dtype=float,
            ),
        )

    def fixed_joints(self, setpoint=None) -> tuple:
        """The joints the inverse kinematics holds: the self-motion set-point.

        Parameters
        ----------
        setpoint : sequence of float, optional
            rad, one per self-motion joint (default the scenario's).

        Returns
        -------
        tuple of (str, float)
            (``arm.joint``, rad) pairs (empty without a set-point).
        """
        setpoint = self.self_motion_setpoint if setpoint is None else setpoint
        return () if setpoint is None else tuple(zip(self.self_motion, map(float, setpoint)))

    def start(self) -> Start3D:
        """The start at rest.

        Returns
        -------
        Start3D

        Raises
        ------
        UnreachableError
            Where it does not exist.
        """
        return _start(self)

    def chart_reference(self) -> np.ndarray:
        """R_ref of the controller's chart.

        Returns
        -------
        ndarray, shape (3, 3)
        """
        return np.array(
            self.orientation_reference
            if self.orientation_reference is not None
            else self.trajectory.sample(0.0).rotation,
            dtype=float,
        )

    def controller(self) -> TrajectoryForceController3D:
        """The scenario's controller (built once per scenario: its graphs take seconds).

        Returns
        -------
        TrajectoryForceController3D
        """
        return _controller(self)

    def build(self, plant: str | None = None):
        """The plant and the controller.

        Parameters
        ----------
        plant : str, optional
            One of :data:`PLANTS_3D` (default the scenario's).

        Returns
        -------
        plant : ReducedPlant3D or an engine's 3-D plant
        controller : TrajectoryForceController3D
        """
        return make_plant_3d(
            plant or self.plant,
            self.mechanism,
            torque_limit=tuple(self.torque_limits()),
            substeps=self.rk4_substeps,
        ), self.controller()


@dataclass(frozen=True)
class ScenarioRun3D:
    """A 3-D scenario with its result and metrics.

    Attributes
    ----------
    scenario : Scenario3D
    result : SimulationResult3D
    metrics : dict
        JSON-ready (:func:`run_metrics_3d`, with the plant and relative degrees).
    plant : str
        The plant it ran on.
    """

    scenario: Scenario3D
    result: SimulationResult3D
    metrics: dict
    plant: str = "reduced"


def run_scenario_3d(
    scenario: Scenario3D, *, plant: str | None = None, progress: Callable[[int, int], None] | None = None
) -> ScenarioRun3D:
    """Check, build and simulate ``scenario`` on ``plant``.

    Parameters
    ----------
    scenario : Scenario3D
    plant : str, optional
        One of :data:`PLANTS_3D` (default the scenario's).
    progress : callable, optional
        ``progress(done, total)``, samples.

    Returns
    -------
    ScenarioRun3D

    Raises
    ------
    ParameterError, UnreachableError, SingularConfigurationError
        The path checks reject the task (:func:`.path_checks3d.check_scenario_3d`).
    """
    return _run(scenario, plant, progress)


def run_metrics_3d(result: SimulationResult3D, scenario: Scenario3D) -> dict:
    """Metrics of a 3-D run (JSON-ready; SI units), the planar keys where they apply:
    status, message, failure, samples, settle_time_position_s (centre of mass within 1 mm
    of the desired one from then on), tracking_{rms,max}_after_0.5s_m,
    angle_error_max_after_0.5s_rad (of R_d^T R), force_error_max_after_{0.1,0.5}s_N,
    force_error_max_N (|t - t_d|), final_position_error_m, peak_torque_Nm and
    torque_limit_Nm (per joint), max_condition_number, max_closure_error_m; input_delay_s
    and sensor_noise (angle_std rad, rate_std rad/s, seed; None) of the scenario.

    Parameters
    ----------
    result : SimulationResult3D
    scenario : Scenario3D

    Returns
    -------
    dict
        The metrics by name.

    Raises
    ------
    ValueError
        A metric is not finite (never written as NaN).
    """
    return _metrics_3d(result, scenario)
