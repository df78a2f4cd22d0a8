"""A complete simulation scenario: plant, controller, task and run settings.

A :class:`Scenario` is what a TOML file describes (see :mod:`.config`). It keeps the
plant's model (``mechanism``) apart from the controller's model
(:meth:`Scenario.controller_model`: the same mechanism with the nominal object mass and
inertia, and massless links if the controller ignores them). :func:`check_scenario`
rejects a task the chain cannot do (unreachable or singular points of the path, the
start), before anything runs.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ..control import ConstantForce, OuterLoop, TrajectoryForceController
from ..control.adaptive import MassAdaptation
from ..control.augmented import AugmentedController
from ..control.integral import IntegralAction
from ..control.controller import DEFAULT_COND_LIMIT, condition_number, rank_loss
from ..control.sampled import sampled_outer_loop
from ..errors import ParameterError, SingularConfigurationError, UnreachableError
from ..model import FiveBar, Mechanism
from ..model.mechanism import RigidObject
from ..model.closure import Chart
from ..model.statics import assemble
from ..simulation import Plant, RunLimits, SimulationResult, simulate
from ..simulation.plants import make_plant
from ..trajectories import Trajectory
from .metrics import run_metrics

__all__ = ["CONTROLLER_LINKS", "GAIN_DESIGNS", "Scenario", "ScenarioRun", "check_joint_limits",
           "check_path", "check_scenario", "check_start", "check_start_torques", "run_scenario"]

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

    mechanism: the PLANT's Mechanism. nominal_mass, nominal_inertia: the controller's
    object mass (kg) and inertia (kg m^2; rigid objects), None for the plant's.
    controller_links: see :data:`CONTROLLER_LINKS`. outer_loop: poles and force gains.
    force_setpoint: t_d (n_int,) N [N m]. internal_forces: "paper" | "virtual_linkage" |
    None (the default for the chain). motion: "object" | an arm | None (the chain's
    default). initial_self_motion: start angles of the self-motion joints (rad);
    self_motion_setpoint: their set-points (None: hold the start). trajectory: desired
    object motion. initial_position: the object's start pose (2 or 3), at rest.
    duration, control_period: s. torque_limit: N m (one, or one per joint).
    initial_torques: "equilibrium" or "zero". rk4_substeps: RK4 steps per control
    period. method: "rk4" or "solve_ivp". limits: when a run has failed or missed its
    tolerances (:class:`~closedchain.simulation.limits.RunLimits`). input_delay: s between
    a sample and its command reaching the plant. gain_design: see :data:`GAIN_DESIGNS`.
    integral: an :class:`~closedchain.control.integral.IntegralAction` or None;
    adaptation: a :class:`~closedchain.control.adaptive.MassAdaptation` or None (either
    makes the controller an :class:`~closedchain.control.augmented.AugmentedController`).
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

    def __post_init__(self):
        if self.controller_links not in CONTROLLER_LINKS:
            raise ParameterError(f"controller links = {self.controller_links!r}: expected one "
                                 f"of {', '.join(map(repr, CONTROLLER_LINKS))}")
        if self.gain_design not in GAIN_DESIGNS:
            raise ParameterError(f"gain_design = {self.gain_design!r}: expected one of "
                                 f"{', '.join(map(repr, GAIN_DESIGNS))}")
        if self.integral is not None and not isinstance(self.integral, IntegralAction):
            raise ParameterError(f"integral = {self.integral!r}: expected an IntegralAction or "
                                 "None")
        if self.adaptation is not None and not isinstance(self.adaptation, MassAdaptation):
            raise ParameterError(f"adaptation = {self.adaptation!r}: expected a MassAdaptation "
                                 "or None")

    def designed_outer_loop(self) -> OuterLoop:
        """The outer loop the controller runs: ``outer_loop``, or with ``gain_design =
        "sampled"`` its gains re-designed for ``control_period`` and ``input_delay``."""
        if self.gain_design == "continuous":
            return self.outer_loop
        return sampled_outer_loop(self.outer_loop, self.control_period, self.input_delay)

    def controller_model(self) -> Mechanism:
        """The controller's nominal model: the plant's mechanism with the nominal object mass
        (and inertia), and massless links where ``controller_links`` says so."""
        mech = self.mechanism
        obj = mech.object
        changes = {}
        if self.nominal_mass is not None:
            changes["mass"] = self.nominal_mass
        if self.nominal_inertia is not None:
            if not isinstance(obj, RigidObject):
                raise ParameterError(f"nominal_inertia = {self.nominal_inertia!r}: the object is "
                                     "a point mass (no inertia)")
            changes["inertia"] = self.nominal_inertia
        model = dataclasses.replace(mech, object=dataclasses.replace(obj, **changes))
        if self.controller_links == "massless":
            model = dataclasses.replace(model, arms=tuple(
                dataclasses.replace(arm, links=tuple(
                    dataclasses.replace(link, mass=0.0, inertia=0.0) for link in arm.links))
                for arm in model.arms))
        return model

    def with_plant_mass(self, mass: float, name: str) -> "Scenario":
        """The same scenario with the plant's object mass changed (the controller keeps its
        own: the nominal mass, or the plant's original one)."""
        obj = self.mechanism.object
        nominal = self.nominal_mass if self.nominal_mass is not None else obj.mass
        plant = dataclasses.replace(self.mechanism, object=dataclasses.replace(obj, mass=mass))
        return dataclasses.replace(self, name=name, mechanism=plant, nominal_mass=nominal)

    def controller(self) -> TrajectoryForceController:
        """The scenario's controller (its own nominal model); built once per scenario (the
        controller is immutable, so runs of one scenario share it)."""
        return _controller(self)

    def _build_controller(self) -> TrajectoryForceController:
        setpoint = (self.self_motion_setpoint if self.self_motion_setpoint is not None
                    else (self.initial_self_motion or None))
        options = dict(outer_loop=self.designed_outer_loop(),
                       force_setpoint=ConstantForce(self.force_setpoint),
                       self_motion_setpoint=setpoint, motion=self.motion,
                       internal_forces=self.internal_forces)
        if self.integral is None and self.adaptation is None:
            return TrajectoryForceController(self.controller_model(), self.trajectory, **options)
        return AugmentedController(self.controller_model(), self.trajectory, **options,
                                   integral=self.integral, adaptation=self.adaptation)

    def build(self, *, plant: str = "reduced",
              link_mass: float = 1e-3) -> tuple[Plant, TrajectoryForceController]:
        """(plant, controller); ``plant`` is "reduced", "mujoco" or "pinocchio";
        ``link_mass`` (kg) is what the engines give links that are massless in the
        description."""
        return make_plant(plant, self.mechanism, torque_limit=self.torque_limit,
                          link_mass=link_mass, substeps=self.rk4_substeps,
                          method=self.method), self.controller()


@functools.lru_cache(maxsize=64)
def _controller(scenario: Scenario) -> TrajectoryForceController:
    return scenario._build_controller()


def _path_times(scenario: Scenario) -> np.ndarray:
    steps = int(round(scenario.duration / scenario.control_period))
    return np.linspace(0.0, steps * scenario.control_period, steps + 1)


def check_scenario(scenario: Scenario, *, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise before running if the start or any desired point is unreachable or singular.

    Every control sample of the desired path is checked: every arm reaches its grasp, the
    controller's reference exists (an arm whose joints are the motion outputs is not
    singular there), and cond(Phi) at rest (a property of the configuration) stays below
    ``cond_limit``. Messages name the time and the point.
    """
    controller = scenario.controller()
    check_start(scenario, scenario.initial_position, controller=controller,
                cond_limit=cond_limit)
    check_path(scenario, controller=controller, cond_limit=cond_limit)


def check_start(scenario: Scenario, position, *, controller=None,
                cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise if the start pose ``position`` is unreachable or singular at rest."""
    controller = controller or scenario.controller()
    q, pose = assemble(scenario.controller_model(), position, scenario.initial_self_motion,
                       what="initial_position")
    name = ("nominal_mass" if scenario.nominal_mass is not None and
            scenario.nominal_mass != scenario.mechanism.object.mass else "object_mass")
    _check_conditioning(controller, q, pose, "initial_position", cond_limit, name)
    check_joint_limits(scenario.mechanism, q)


def check_start_torques(scenario: Scenario) -> None:
    """Raise if the start torques (``initial_torques``, on the plant's model) exceed the
    torque limit: the check :func:`~closedchain.simulation.simulate` makes when a run
    starts, made before one is built (the CLI's one line before any progress bar)."""
    from types import SimpleNamespace

    from ..simulation.simulate import start_state
    plant = SimpleNamespace(model=scenario.mechanism, torque_limit=scenario.torque_limit)
    start_state(plant, scenario.controller(), scenario.initial_position,
                self_motion=scenario.initial_self_motion,
                initial_torques=scenario.initial_torques)


def check_path(scenario: Scenario, *, controller=None,
               cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise if a desired pose at a control sample is unreachable or singular at rest.

    Every sample is screened at once (:func:`_rest_function` mapped over the path: the
    closure and Phi at rest, then a stacked SVD); the first sample it flags is checked
    again one at a time, whose error (naming the arm, the point and the time) is raised.
    """
    controller = controller or scenario.controller()
    model = controller.system.mechanism
    size = model.object.pose_size
    setpoint = controller.reference.self_motion_setpoint
    times = _path_times(scenario)
    poses = np.array([scenario.trajectory.sample(t).pose_jet(size)[0] for t in times])
    angles = (np.array([np.asarray(setpoint(t))[0] for t in times]) if setpoint is not None
              else np.zeros((len(times), 0)))
    q, phi = _rest_function(controller).map(len(times))(poses.T, angles.T)
    q = np.asarray(q).T
    phi = np.asarray(phi).reshape(model.joint_count, len(times), model.joint_count,
                                  order="F").transpose(1, 0, 2)
    finite = np.isfinite(q).all(axis=1) & np.isfinite(phi).all(axis=(1, 2))
    cond = np.full(len(times), np.inf)
    cond[finite] = np.linalg.cond(phi[finite])
    flagged = np.flatnonzero(~(cond < 0.5 * cond_limit))
    for k in flagged:
        _check_sample(scenario, controller, times[k], poses[k], angles[k], cond_limit)
    check_joint_limits(model, q, times)
    if controller.system.motion != "object":         # the motion arm's own reference
        for t in times[np.flatnonzero(_reference_suspects(controller, times, cond_limit))]:
            _check_sample(scenario, controller, t, None, None, cond_limit)


def check_joint_limits(mechanism, q, times=None) -> None:
    """Raise ParameterError at the first configuration (rows of q (n, n_q), rad) where a joint
    leaves its ``joint_limits`` (angles compared modulo 2 pi, wrapped to (-pi, pi])."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    for arm in mechanism.arms:
        if arm.joint_limits is None:
            continue
        sl = mechanism.joint_slice(arm.name)
        angles = np.angle(np.exp(1j * q[:, sl]))
        low, high = np.array(arm.joint_limits).T
        outside = (angles < low) | (angles > high)
        if outside.any():
            k, j = np.argwhere(outside)[0]
            when = "at the start" if times is None else f"at t = {times[k]:.6g} s"
            raise ParameterError(
                f"desired path {when}: joint {arm.name}.{j + 1} = {angles[k, j]:.6g} rad "
                f"leaves its joint_limits [{low[j]:.6g}, {high[j]:.6g}] rad")


def _check_sample(scenario, controller, t, pose, angles, cond_limit) -> None:
    """The one-sample check of the desired path at t (raises with the reference's message)."""
    model = controller.system.mechanism
    try:
        if pose is not None:
            q, pose = assemble(model, pose, angles, what="desired pose")
        controller.reference.sample(t)
    except UnreachableError as error:
        raise UnreachableError(f"desired path at t = {t:.6g} s: {error}") from None
    except SingularConfigurationError as error:
        raise SingularConfigurationError(f"desired path at t = {t:.6g} s: {error}") from None
    if pose is not None:
        _check_conditioning(controller, q, pose, f"desired path at t = {t:.6g} s", cond_limit)


@functools.lru_cache(maxsize=64)
def _rest_function(controller) -> ca.Function:
    """``rest(pose, self_motion) -> (q, Phi at rest)`` of the controller's model: the closure
    by the object chart (every arm's closed-form inverse kinematics) and the decoupling
    matrix at zero rates and torques (at rest it depends on the configuration only)."""
    model = controller.system.mechanism
    pose = ca.SX.sym("pose", model.object.pose_size)
    angles = ca.SX.sym("self_motion", len(model.self_motion))
    chart = Chart(dataclasses.replace(model, coordinates=None))
    q, _ = chart.configuration(ca.vertcat(pose, angles))
    q = ca.vertcat(*q)
    n = model.joint_count
    symbolic = controller.linearization.symbolic
    phi = ca.Function("phi", [symbolic.x], [symbolic.Phi])(ca.vertcat(q, ca.SX.zeros(2 * n)))
    return ca.Function("rest", [pose, angles], [q, ca.densify(phi)])


def _reference_suspects(controller, times, cond_limit) -> np.ndarray:
    """Samples whose arm-joint reference is not finite or near singular (a cheap screen)."""
    from ..control.reference import arm_reference_function
    model = controller.system.mechanism
    size = model.object.pose_size
    jets = np.array([controller.trajectory.sample(t).pose_jet(size).ravel() for t in times])
    rows, jacobian = arm_reference_function(model, controller.system.motion).map(len(times))(
        jets.T)
    rows, jacobian = np.asarray(rows), np.asarray(jacobian)
    c = jacobian.shape[0]
    stacked = jacobian.reshape(c, len(times), -1, order="F").transpose(1, 0, 2)
    finite = np.isfinite(rows).reshape(rows.shape[0], len(times), -1, order="F").all(
        axis=(0, 2)) & np.isfinite(stacked).all(axis=(1, 2))
    cond = np.full(len(times), np.inf)
    cond[finite] = np.linalg.cond(stacked[finite])
    return ~(cond < 0.5 * cond_limit)


def _check_conditioning(controller, q, pose, what: str, cond_limit: float,
                        mass_name: str = "object_mass") -> None:
    n = len(q)
    state = np.concatenate([q, np.zeros(n), np.zeros(n)])
    phi = controller.linearization.Phi(state)
    cond = condition_number(phi)
    if not cond < cond_limit:
        names = [c.name for c in controller.system.channels]
        where = (f"{what} ({', '.join(f'{v:.6g}' for v in pose)}) "
                 f"{'m' if len(pose) == 2 else 'm, rad'}")
        angles = f"theta = ({', '.join(f'{a:.6g}' for a in q)}) rad"
        note = controller.mass_note(state, name=mass_name)
        if note:
            raise SingularConfigurationError(
                f"{where}: cond(Phi) = {cond:.3g} > {cond_limit:.3g} at {angles}: {note}")
        raise SingularConfigurationError(
            f"{where} is a singular configuration: {angles}, cond(Phi) = {cond:.3g} > "
            f"{cond_limit:.3g} (an arm is stretched or folded; outputs losing rank: "
            f"{', '.join(rank_loss(phi, names))})")


@dataclass(frozen=True)
class ScenarioRun:
    """A scenario with its simulation result and metrics (JSON-ready dict)."""

    scenario: Scenario
    result: SimulationResult
    metrics: dict
    plant: str = "reduced"


def run_scenario(scenario: Scenario, *, plant: str = "reduced", link_mass: float = 1e-3,
                 progress: Callable[[int, int], None] | None = None) -> ScenarioRun:
    """Check, build and simulate ``scenario`` on ``plant``; returns its :class:`ScenarioRun`."""
    check_scenario(scenario)
    engine, controller = scenario.build(plant=plant, link_mass=link_mass)
    result = simulate(engine, controller, initial_position=scenario.initial_position,
                      duration=scenario.duration, control_period=scenario.control_period,
                      initial_torques=scenario.initial_torques,
                      self_motion=scenario.initial_self_motion, limits=scenario.limits,
                      input_delay=scenario.input_delay, progress=progress)
    metrics = run_metrics(result, scenario.trajectory, scenario.duration)
    degrees = dict(zip((c.name for c in controller.system.channels),
                       controller.linearization.relative_degrees))
    return ScenarioRun(scenario, result, {**metrics, "plant": plant, "link_mass_kg": (
        link_mass if plant != "reduced" else 0.0), "relative_degrees": degrees}, plant=plant)
