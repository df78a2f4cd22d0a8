"""A complete simulation scenario: plant, controller, task and run settings.

A :class:`Scenario` is what a TOML file describes (see :mod:`.config`). It
keeps the plant's model (``mechanism``) apart from the controller's model,
which is the same mechanism with ``nominal_mass`` as the object mass.
:func:`check_scenario` rejects a task the chain cannot do (unreachable or
singular points of the path, the start), before anything runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..control import ConstantForce, OuterLoop, TrajectoryForceController
from ..control.controller import DEFAULT_COND_LIMIT, condition_number
from ..errors import SingularConfigurationError, UnreachableError
from ..model import FiveBar
from ..simulation import Plant, SimulationResult, simulate
from ..simulation.plants import make_plant
from ..trajectories import Circle, Line, Trajectory
from .metrics import run_metrics

__all__ = ["Scenario", "ScenarioRun", "check_path", "check_scenario", "check_start",
           "describe_trajectory", "run_scenario", "scenario_json"]


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs (frozen). Units: SI.

    mechanism: the PLANT's FiveBar. nominal_mass: the controller's object mass (kg).
    outer_loop: poles and force gain. force_setpoint: F_I,d (2,) N.
    trajectory: desired object motion. initial_position: object start (2,) m, at rest.
    duration, control_period: s. torque_limit: N m. initial_torques: "equilibrium" or "zero".
    rk4_substeps: RK4 steps per control period. method: "rk4" or "solve_ivp".
    """

    name: str
    trajectory: Trajectory
    initial_position: tuple[float, float]
    duration: float
    mechanism: FiveBar = field(default_factory=FiveBar)
    nominal_mass: float = 10.0
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: tuple[float, float] = (1.0, 1.5)
    control_period: float = 1e-3
    torque_limit: float = 150.0
    initial_torques: str = "equilibrium"
    rk4_substeps: int = 4
    method: str = "rk4"

    def controller_model(self) -> FiveBar:
        """The controller's nominal model: the mechanism with ``nominal_mass``."""
        return dataclasses.replace(self.mechanism, object_mass=self.nominal_mass)

    def with_plant_mass(self, mass: float, name: str) -> "Scenario":
        """The same scenario with the plant's object mass changed (the controller keeps its own)."""
        return dataclasses.replace(
            self, name=name, mechanism=dataclasses.replace(self.mechanism, object_mass=mass))

    def build(self, *, plant: str = "reduced",
              link_mass: float = 1e-3) -> tuple[Plant, TrajectoryForceController]:
        """(plant, controller) for this scenario; ``plant`` is "reduced", "mujoco" or
        "pinocchio", ``link_mass`` (kg per link) applies to the engines."""
        controller = TrajectoryForceController(
            self.controller_model(), self.trajectory, outer_loop=self.outer_loop,
            force_setpoint=ConstantForce(self.force_setpoint))
        return make_plant(plant, self.mechanism, torque_limit=self.torque_limit,
                          link_mass=link_mass, substeps=self.rk4_substeps,
                          method=self.method), controller


def _path_times(scenario: Scenario) -> np.ndarray:
    steps = int(round(scenario.duration / scenario.control_period))
    return np.linspace(0.0, steps * scenario.control_period, steps + 1)


def check_scenario(scenario: Scenario, *, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise before running if the start or any desired point is unreachable or singular.

    Every control sample of the desired path is checked against both arms'
    reach and against cond(Phi) at rest (which depends only on the
    configuration) <= ``cond_limit``. Messages name the time and the point.
    """
    check_start(scenario, scenario.initial_position, cond_limit=cond_limit)
    check_path(scenario, cond_limit=cond_limit)


def check_start(scenario: Scenario, position, *, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise if the object position ``position`` (2,) m is unreachable or singular at rest."""
    model = scenario.controller_model()
    for arm in (model.left_arm, model.right_arm):
        arm.check_reachable(position, what="initial_position")
    _check_conditioning(model, np.asarray(position, float), "initial_position", cond_limit)


def check_path(scenario: Scenario, *, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise if a desired point at a control sample is unreachable or singular at rest."""
    model = scenario.controller_model()
    for t in _path_times(scenario):
        point = scenario.trajectory.sample(t).position
        try:
            model.inverse_kinematics(point)
        except UnreachableError as error:
            raise UnreachableError(f"desired path at t = {t:.6g} s: {error}") from None
        _check_conditioning(model, point, f"desired path at t = {t:.6g} s", cond_limit)


def _check_conditioning(model: FiveBar, point: np.ndarray, what: str, cond_limit: float) -> None:
    theta = model.inverse_kinematics(point)
    phi = np.vstack([model.A(theta[0:2]), model.D(theta[0:2])])
    cond = condition_number(phi)
    if not cond < cond_limit:
        raise SingularConfigurationError(
            f"{what} ({point[0]:.6g}, {point[1]:.6g}) m is a singular configuration: theta = "
            f"({', '.join(f'{a:.6g}' for a in theta)}) rad, cond(Phi) = {cond:.3g} > "
            f"{cond_limit:.3g} (an arm is stretched or folded)")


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
                      initial_torques=scenario.initial_torques, progress=progress)
    metrics = run_metrics(result, scenario.trajectory, scenario.duration)
    return ScenarioRun(scenario, result, {**metrics, "plant": plant, "link_mass_kg": (
        link_mass if plant != "reduced" else 0.0)}, plant=plant)


def describe_trajectory(trajectory: Trajectory) -> dict:
    """JSON-ready description of a Line or Circle (for metrics.json and reports)."""
    if isinstance(trajectory, Line):
        return {"kind": "line", "start": list(trajectory.start), "end": list(trajectory.end),
                "duration": trajectory.duration, "profile": trajectory.profile}
    if isinstance(trajectory, Circle):
        return {"kind": "circle", "center": list(trajectory.center), "radius": trajectory.radius,
                "period": trajectory.period, "start_angle": trajectory.start_angle,
                "direction": trajectory.direction}
    return {"kind": type(trajectory).__name__}


def scenario_json(scenario: Scenario) -> dict:
    """JSON-ready description of a scenario (SI units), stored beside its metrics."""
    mechanism = scenario.mechanism
    return {
        "name": scenario.name,
        "mechanism": {
            "base_separation": mechanism.base_separation,
            "left_links": list(mechanism.left_links), "right_links": list(mechanism.right_links),
            "object_mass": mechanism.object_mass, "gravity": mechanism.gravity,
            "elbow_signs": list(mechanism.elbow_signs),
        },
        "controller": {
            "nominal_mass": scenario.nominal_mass,
            "position_poles": [[p.real, p.imag] for p in scenario.outer_loop.position_poles],
            "force_gain": scenario.outer_loop.force_gain,
            "force_setpoint": list(scenario.force_setpoint),
        },
        "trajectory": describe_trajectory(scenario.trajectory),
        "simulation": {
            "initial_position": list(scenario.initial_position), "duration": scenario.duration,
            "control_period": scenario.control_period, "torque_limit": scenario.torque_limit,
            "initial_torques": scenario.initial_torques, "rk4_substeps": scenario.rk4_substeps,
            "integrator": scenario.method,
        },
    }
