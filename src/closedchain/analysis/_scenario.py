"""Private helpers of :mod:`closedchain.analysis.scenario` (the public module is the API):
the controller's nominal model, the scenario's controller (built once per scenario), the
run's measurement noise and the run's metrics."""

from __future__ import annotations

import dataclasses
import functools
from typing import TYPE_CHECKING, Any, Callable

from .._checks import sample_count
from ..control import ConstantForce, TrajectoryForceController
from ..control.augmented import AugmentedController
from ..control.outputs import _default_internal
from ..errors import ParameterError
from ..model import Mechanism
from ..model.mechanism import RigidObject
from ..simulation import SimulationResult
from .friction import friction_metrics
from .metrics import run_metrics

if TYPE_CHECKING:
    from .scenario import Scenario


def _controller_model(scenario: Scenario) -> Mechanism:
    """:meth:`Scenario.controller_model <closedchain.analysis.scenario.Scenario.controller_model>`."""
    mech = scenario.mechanism
    obj = mech.object
    changes: dict[str, Any] = {}
    if scenario.nominal_mass is not None:
        changes["mass"] = scenario.nominal_mass
    if scenario.nominal_inertia is not None:
        if not isinstance(obj, RigidObject):
            raise ParameterError(
                f"nominal_inertia = {scenario.nominal_inertia!r}: the object is a point mass (no inertia)"
            )
        changes["inertia"] = scenario.nominal_inertia
    if scenario.nominal_com is not None:
        if not isinstance(obj, RigidObject):
            raise ParameterError(
                f"nominal_com = {list(scenario.nominal_com)!r}: the object is a "
                "point mass (its centre of mass is its position)"
            )
        changes["com"] = scenario.nominal_com
    model = dataclasses.replace(mech, object=dataclasses.replace(obj, **changes))
    if scenario.controller_links == "massless":
        model = dataclasses.replace(
            model,
            arms=tuple(
                dataclasses.replace(
                    arm,
                    links=tuple(dataclasses.replace(link, mass=0.0, inertia=0.0) for link in arm.links),
                )
                for arm in model.arms
            ),
        )
    return model


@functools.lru_cache(maxsize=64)
def _controller(scenario: Scenario) -> TrajectoryForceController:
    return _build_controller(scenario)


def _build_controller(scenario: Scenario) -> TrajectoryForceController:
    setpoint = (
        scenario.self_motion_setpoint
        if scenario.self_motion_setpoint is not None
        else (scenario.initial_self_motion or None)
    )
    force: Callable = ConstantForce(scenario.force_setpoint)
    if scenario.friction is not None and scenario.friction.setpoint == "online":
        model = scenario.controller_model()
        force = scenario.friction.setpoint_for(
            model, scenario.trajectory, scenario.internal_forces or _default_internal(model)
        )
    options: dict[str, Any] = dict(
        outer_loop=scenario.designed_outer_loop(),
        force_setpoint=force,
        self_motion_setpoint=setpoint,
        motion=scenario.motion,
        internal_forces=scenario.internal_forces,
    )
    if scenario.integral is None and scenario.adaptation is None:
        return TrajectoryForceController(scenario.controller_model(), scenario.trajectory, **options)
    return AugmentedController(
        scenario.controller_model(),
        scenario.trajectory,
        **options,
        integral=scenario.integral,
        adaptation=scenario.adaptation,
    )


def _noise(scenario: Scenario):
    """The run's measurement noise (samples, 2 n_q), or None without sensor noise."""
    if scenario.sensor_noise is None:
        return None
    samples = sample_count(scenario.duration, scenario.control_period) + 1
    return scenario.sensor_noise.samples(samples, scenario.mechanism.joint_count)


def _run_metrics(
    scenario: Scenario,
    result: SimulationResult,
    controller: TrajectoryForceController,
    plant: str,
    link_mass: float,
) -> dict:
    """The metrics of a :class:`~closedchain.analysis.scenario.ScenarioRun` (JSON-ready)."""
    metrics = run_metrics(result, scenario.trajectory, scenario.duration)
    if scenario.friction is not None:
        metrics["friction"] = friction_metrics(
            result, scenario.mechanism, scenario.friction, controller.force_setpoint
        )
    degrees = dict(
        zip((c.name for c in controller.system.channels), controller.linearization.relative_degrees)
    )
    if scenario.actuator_failure is not None:
        from .actuator_loss import failure_metrics

        metrics["actuator_failure"] = failure_metrics(
            result,
            scenario,
            tracking_after_s=scenario.limits.tracking_after_s,
            force_after_s=scenario.limits.force_after_s,
        )
    return {
        **metrics,
        "plant": plant,
        "link_mass_kg": (link_mass if plant != "reduced" else 0.0),
        "relative_degrees": degrees,
    }
