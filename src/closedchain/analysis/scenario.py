"""A complete simulation scenario: plant, controller, task and run settings.

A :class:`Scenario` is what a TOML file describes (see :mod:`.config`). It keeps the
plant's model (``mechanism``) apart from the controller's model
(:meth:`Scenario.controller_model`: the same mechanism with the nominal object mass and
inertia, and massless links if the controller ignores them). :func:`.path_checks.check_scenario`
rejects a task the chain cannot do (unreachable or singular points of the path, the
start), before anything runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable


from .._checks import as_vector, instance_of
from ..control import OuterLoop, TrajectoryForceController
from ..control.adaptive import MassAdaptation
from ..control.integral import IntegralAction
from ..control.actuator_loss import ActuatorFailure
from ..control.failure_detection import ResidualDetection
from ..control.sampled import sampled_outer_loop
from ..errors import ParameterError
from ..model import FiveBar, Mechanism
from ..simulation import Plant, RunLimits, SensorNoise, SimulationResult, simulate
from ..simulation.plants import make_plant
from ..trajectories import Trajectory
from ._scenario import _controller, _controller_model, _noise, _run_metrics
from .friction import FrictionSpec

__all__ = ["CONTROLLER_LINKS", "GAIN_DESIGNS", "Scenario", "ScenarioRun", "run_scenario"]

#: The pre-run checks live in :mod:`.path_checks` (which imports this module); they are
#: still importable from here, loaded on first use (PEP 562).
_CHECKS = ("check_joint_limits", "check_path", "check_scenario", "check_start", "check_start_torques")


def __getattr__(name: str):
    if name in _CHECKS:
        from . import path_checks

        return getattr(path_checks, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: How the controller's model treats the links: "plant" - as the plant's description has
#: them; "massless" - the paper's massless-link approximation.
CONTROLLER_LINKS = ("plant", "massless")
#: How the outer loop's gains are chosen: "continuous" - as given (the paper's design for
#: the continuous loop); "sampled" - re-designed for the control period and the input
#: delay (:func:`closedchain.control.sampled.sampled_outer_loop`).
GAIN_DESIGNS = ("continuous", "sampled")


def _paper_mechanism() -> Mechanism:
    return FiveBar().mechanism()


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs (frozen). Units: SI.

    Attributes
    ----------
    name : str
    trajectory : Trajectory
        The desired object motion.
    initial_position : tuple of float, shape (pose_size,)
        The object's start pose, m [, rad], at rest.
    duration : float
        s.
    mechanism : Mechanism
        The PLANT's (the paper's five-bar by default).
    nominal_mass, nominal_inertia : float, optional
        The controller's object mass, kg, and inertia, kg m^2 (rigid objects); None: the
        plant's.
    controller_links : str
        :data:`CONTROLLER_LINKS`.
    outer_loop : OuterLoop
        Poles and force gains.
    force_setpoint : tuple of float, shape (n_int,)
        t_d, N [N m].
    internal_forces, motion : str, optional
        "paper" | "virtual_linkage"; "object" | an arm's name (None: the chain's default).
    initial_self_motion : tuple of float, shape (n_self,)
        Start angles of the self-motion joints, rad.
    self_motion_setpoint : tuple of float, shape (n_self,), optional
        Their set-points, rad (None: hold the start).
    control_period, input_delay : float
        s; the delay is from a sample to its command reaching the plant.
    torque_limit : float or tuple of float
        N m: one for every joint, or one per joint (n_q).
    initial_torques : str
        "equilibrium" or "zero".
    rk4_substeps : int
        RK4 steps per control period.
    method : str
        "rk4" or "solve_ivp".
    limits : RunLimits
        When a run has failed or missed its tolerances.
    gain_design : str
        :data:`GAIN_DESIGNS`.
    integral : IntegralAction, optional
    adaptation : MassAdaptation, optional
        Either makes the controller an
        :class:`~closedchain.control.augmented.AugmentedController`.
    friction : FrictionSpec, optional
        The grasps' contacts and the squeeze (:mod:`.friction`; None: welded grasps).
    actuator_failure : ActuatorFailure, optional
        One joint's torque lost at a time, applied by the plant and known to the
        controller (:mod:`.actuator_loss`; None: none).
    sensor_noise : SensorNoise, optional
        On the measured joint angles and rates (None: exact measurements).
    failure_detection : ResidualDetection, optional
        The controller is not told the failure's time and finds it from a residual (None:
        it is told).
    nominal_com : tuple of float, shape (2,), optional
        The controller's centre of mass of a rigid object, m, object frame (None: the
        plant's).

    Raises
    ------
    ParameterError
        An unknown ``controller_links`` or ``gain_design``; a remedy, failure, noise or
        detection of the wrong type; a ``nominal_com`` that is not 2 numbers.
    """

    name: str
    trajectory: Trajectory
    initial_position: tuple
    duration: float
    mechanism: Mechanism = field(default_factory=_paper_mechanism)
    nominal_mass: float | None = None
    nominal_inertia: float | None = None
    controller_links: str = "plant"
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: tuple = (1.0, 1.5)
    internal_forces: str | None = None
    motion: str | None = None
    initial_self_motion: tuple = ()
    self_motion_setpoint: tuple | None = None
    control_period: float = 1e-3
    torque_limit: float | tuple = 150.0
    initial_torques: str = "equilibrium"
    rk4_substeps: int = 4
    method: str = "rk4"
    limits: RunLimits = field(default_factory=RunLimits)
    input_delay: float = 0.0
    gain_design: str = "continuous"
    integral: IntegralAction | None = None
    adaptation: MassAdaptation | None = None
    friction: FrictionSpec | None = None
    actuator_failure: ActuatorFailure | None = None
    sensor_noise: SensorNoise | None = None
    failure_detection: ResidualDetection | None = None
    nominal_com: tuple | None = None

    def __post_init__(self):
        if self.nominal_com is not None:
            object.__setattr__(
                self, "nominal_com", tuple(as_vector(self.nominal_com, 2, "nominal_com").tolist())
            )
        if self.controller_links not in CONTROLLER_LINKS:
            raise ParameterError(
                f"controller links = {self.controller_links!r}: expected one "
                f"of {', '.join(map(repr, CONTROLLER_LINKS))}"
            )
        if self.gain_design not in GAIN_DESIGNS:
            raise ParameterError(
                f"gain_design = {self.gain_design!r}: expected one of {', '.join(map(repr, GAIN_DESIGNS))}"
            )
        if self.integral is not None and not isinstance(self.integral, IntegralAction):
            raise ParameterError(f"integral = {self.integral!r}: expected an IntegralAction or None")
        if self.adaptation is not None and not isinstance(self.adaptation, MassAdaptation):
            raise ParameterError(f"adaptation = {self.adaptation!r}: expected a MassAdaptation or None")
        if self.actuator_failure is not None:
            instance_of(self.actuator_failure, ActuatorFailure, "actuator_failure")
        if self.sensor_noise is not None:
            instance_of(self.sensor_noise, SensorNoise, "sensor_noise")
        if self.failure_detection is not None:
            instance_of(self.failure_detection, ResidualDetection, "failure_detection")

    def designed_outer_loop(self) -> OuterLoop:
        """The outer loop the controller runs.

        Returns
        -------
        OuterLoop
            ``outer_loop``, or with ``gain_design = "sampled"`` its gains re-designed for
            ``control_period`` and ``input_delay``.
        """
        if self.gain_design == "continuous":
            return self.outer_loop
        return sampled_outer_loop(self.outer_loop, self.control_period, self.input_delay)

    def controller_model(self) -> Mechanism:
        """The controller's nominal model.

        Returns
        -------
        Mechanism
            The plant's with the nominal object mass (and inertia and com), and massless
            links where ``controller_links`` says so.

        Raises
        ------
        ParameterError
            A nominal inertia or com for a point object.
        """
        return _controller_model(self)

    def with_plant_mass(self, mass: float, name: str) -> "Scenario":
        """The same scenario with the plant's object mass changed.

        Parameters
        ----------
        mass : float
            The plant's object mass, kg.
        name : str
            The new scenario's name.

        Returns
        -------
        Scenario
            The controller keeps its own mass: the nominal one, or the plant's original.
        """
        obj = self.mechanism.object
        nominal = self.nominal_mass if self.nominal_mass is not None else obj.mass
        plant = dataclasses.replace(self.mechanism, object=dataclasses.replace(obj, mass=mass))
        return dataclasses.replace(self, name=name, mechanism=plant, nominal_mass=nominal)

    def controller(self) -> TrajectoryForceController:
        """The scenario's controller, on its own nominal model.

        Returns
        -------
        TrajectoryForceController
            An AugmentedController with a remedy; built once per scenario (it is
            immutable, so runs of one scenario share it).
        """
        return _controller(self)

    def build(
        self, *, plant: str = "reduced", link_mass: float = 1e-3
    ) -> tuple[Plant, TrajectoryForceController]:
        """The plant and the controller of a run.

        Parameters
        ----------
        plant : str
            "reduced", "mujoco" or "pinocchio".
        link_mass : float
            kg, what the engines give links that are massless in the description.

        Returns
        -------
        plant : Plant
            Failing where ``actuator_failure`` says so.
        controller : TrajectoryForceController
        """
        built = (
            make_plant(
                plant,
                self.mechanism,
                torque_limit=self.torque_limit,
                link_mass=link_mass,
                substeps=self.rk4_substeps,
                method=self.method,
            ),
            self.controller(),
        )
        if self.actuator_failure is not None:  # the plant fails, the controller knows
            from .actuator_loss import failing_build

            return failing_build(self, *built)
        return built


@dataclass(frozen=True)
class ScenarioRun:
    """A scenario with its simulation result and metrics.

    Attributes
    ----------
    scenario : Scenario
    result : SimulationResult
    metrics : dict
        JSON-ready (:func:`~.metrics.run_metrics`, with ``plant``, ``link_mass_kg`` and
        ``relative_degrees``).
    plant : str
        The plant it ran on.
    """

    scenario: Scenario
    result: SimulationResult
    metrics: dict
    plant: str = "reduced"


def run_scenario(
    scenario: Scenario,
    *,
    plant: str = "reduced",
    link_mass: float = 1e-3,
    progress: Callable[[int, int], None] | None = None,
) -> ScenarioRun:
    """Check, build and simulate a scenario.

    Parameters
    ----------
    scenario : Scenario
    plant : str
        "reduced", "mujoco" or "pinocchio".
    link_mass : float
        kg, given by the engines to links massless in the description.
    progress : callable, optional
        ``progress(done, total)`` in control samples.

    Returns
    -------
    ScenarioRun

    Raises
    ------
    UnreachableError, SingularConfigurationError, ParameterError
        The pre-run checks (:func:`~.path_checks.check_scenario`) reject the task.
    """
    from .path_checks import check_scenario  # it imports this module

    check_scenario(scenario)
    engine, controller = scenario.build(plant=plant, link_mass=link_mass)
    result = simulate(
        engine,
        controller,
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=scenario.control_period,
        initial_torques=scenario.initial_torques,
        self_motion=scenario.initial_self_motion,
        limits=scenario.limits,
        input_delay=scenario.input_delay,
        progress=progress,
        measurement_noise=_noise(scenario),
    )
    if scenario.actuator_failure is not None:  # its transient is judged apart
        from .actuator_loss import judge_failure

        result = judge_failure(result, scenario)
    return ScenarioRun(
        scenario, result, _run_metrics(scenario, result, controller, plant, link_mass), plant=plant
    )
