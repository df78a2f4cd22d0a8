"""The inertial least squares (closedchain.control.inertial) in the compiled step and the
sweep (issue 11, "Everywhere"): theta and its covariance ride in the step's state and
are updated by the estimator's own ``rls_step`` on CasADi symbols, with the regression
of ``InertialRegression``'s graph. Checked against :func:`closedchain.simulate` (the numpy
loop with ``AugmentedController``'s ControllerMemory: an independent evaluation of the
same laws, LAPACK's solve against the graph's Householder QR) and against the plant's
true mass and inertia (which the estimate must approach, a fact of the physics, not of
either implementation)."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain import simulate
from closedchain.analysis.config import load_scenario
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.integral import IntegralAction
from closedchain.simulation.compiled_loop import CompiledClosedLoop
from closedchain.simulation.compiled_step import StepLayout

BOTH = MassAdaptation(parameters=("mass", "inertia"))
FIELDS = ("pose", "pose_rate", "theta", "theta_dot", "torque", "torque_rate", "wrenches")
#: compiled loop vs simulate, largest deviation / largest value: the same graphs evaluated
#: in another order (CSE; the step's Householder QR against numpy's LU in the RLS gain and
#: the law), ~1e-13 per step in a contracting loop (measured <= 2.1e-13 on the runs
#: below); a retyped or misordered update (another average, a missed skip) moves theta by
#: 1e-6 relative or more, so 1e-10 separates the two by four orders
RTOL = 1e-10


def _relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _box(**changes):
    """The dual-arm box with the plant's mass x1.5 and inertia x0.5 under the file's model."""
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml")
    obj = scenario.mechanism.object
    plant = dataclasses.replace(scenario.mechanism, object=dataclasses.replace(
        obj, mass=1.5 * obj.mass, inertia=0.5 * obj.inertia))
    return dataclasses.replace(scenario, mechanism=plant, nominal_mass=obj.mass,
                               nominal_inertia=obj.inertia, adaptation=BOTH, **changes)


def _agree(scenario, duration: float, backend: str = "auto"):
    """(reference, compiled loop, its rollout's states): both runs, their fields within
    RTOL, and theta and P of the step's state against ControllerMemory sample by sample."""
    plant, controller = scenario.build()
    reference = simulate(plant, controller, initial_position=scenario.initial_position,
                         duration=duration, control_period=scenario.control_period)
    loop = CompiledClosedLoop(plant, controller, scenario.control_period, backend=backend)
    fast = loop.simulate(initial_position=scenario.initial_position, duration=duration)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    errors = {name: _relative(getattr(fast, name), getattr(reference, name)) for name in FIELDS}
    assert max(errors.values()) <= RTOL, errors
    n = len(reference.time)
    run = loop.rollout(loop.initial_state(scenario.initial_position), loop.table(n)[0],
                       loop.parameters(n))
    memory = reference.controller_memory[:-1]     # the memory after each sample but the last
    theta = np.array([m.parameters for m in memory])
    covariance = np.array([np.ravel(m.covariance, order="F") for m in memory])
    layout = loop.layout
    for j in range(theta.shape[1]):
        assert _relative(run.states[1:, layout.theta][:, j], theta[:, j]) <= RTOL
    scale = np.max(np.abs(covariance), axis=0)    # P's entries span 1e-10..1e7: per entry
    deviation = np.max(np.abs(run.states[1:, layout.covariance] - covariance), axis=0)
    assert np.all(deviation <= RTOL * np.maximum(scale, 1e-300)), deviation / scale
    return reference, loop, run


def test_inertial_least_squares_runs_compiled():
    """0.3 s of the box's start transient (which accelerates and turns it): the loop, theta
    and P agree with simulate, and the estimate reaches the plant's mass and inertia
    within the issue's 2 % (the start is 33 % and 100 % off)."""
    scenario = _box()
    reference, loop, run = _agree(scenario, 0.3)
    layout = loop.layout
    assert layout.inertial == 2 and layout.adaptation == 0
    assert layout.state == StepLayout.of(loop.plant).state + 2 * 3 + 1 + 3 + 4 * 6
    obj = scenario.mechanism.object
    mass, inertia = run.states[-1, layout.theta]
    assert mass == pytest.approx(obj.mass, rel=0.02)
    assert inertia == pytest.approx(obj.inertia, rel=0.02)


def test_inertial_least_squares_skips_a_period_entering_the_limit():
    """With integral action and a 16 N m limit a torque enters its limit during the run:
    that period's update is skipped (numpy's memory holds theta over it) in both loops
    (the VM evaluates the step's own graph: no second C compilation for this case)."""
    reference, _, _ = _agree(_box(torque_limit=16.0, integral=IntegralAction()), 0.3,
                             backend="vm")
    memory = reference.controller_memory
    at_limit = np.array([m.at_limit for m in memory])
    entered = np.flatnonzero(np.any(at_limit[1:] & ~at_limit[:-1], axis=1)) + 1
    assert len(entered)                                        # the rule acts in this run
    theta = np.array([m.parameters for m in memory])
    assert all(np.array_equal(theta[k], theta[k - 1]) for k in entered)


def _sweep_rows(sweep: dict, runs: int, seed: int) -> list:
    """Rows of a 0.6 s sweep of the box (the file's model, [adaptation] on mass and
    inertia) with the [sweep] table given, each against simulate() of the same run; the
    drawn parameters."""
    from closedchain.analysis.config import read_toml
    from closedchain.analysis.sweep_engine import run_one
    from closedchain.analysis.sweep_spec import parse_sweep, sample_run
    from closedchain.simulation.result import tracking_error
    document = read_toml(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml",
                         "sweep file")
    document["simulation"]["duration"] = 0.6
    document["adaptation"] = {"parameters": ["mass", "inertia"]}
    document["sweep"] = sweep
    scenario, spec = parse_sweep(document)
    drawn = []
    for index in range(runs):
        row, params = run_one(scenario, spec, seed, index), sample_run(spec, scenario, seed, index)
        drawn.append(params)
        run = dataclasses.replace(scenario.with_plant_mass(params.object_mass, "run"),
                                  initial_position=tuple(params.initial_position),
                                  force_setpoint=tuple(params.force_setpoint))
        plant, controller = run.build()
        result = simulate(plant, controller, initial_position=run.initial_position,
                          duration=run.duration, control_period=run.control_period)
        assert row["status"] == result.status.value, (row, result.message)
        after = result.time >= 0.5 - 1e-12
        tracking = tracking_error(result.pose[after, 0:2], result.pose_desired[after, 0:2])
        # the summary's fold and simulate evaluate the same loop in another order (~1e-13
        # per step); 1e-8 of a 0.1 mm error is far below any modelling effect
        assert row["tracking_max_after_0.5s_m"] == pytest.approx(np.max(tracking), rel=1e-8)
        assert row["peak_torque_Nm"] == pytest.approx(np.max(np.abs(result.torque)), rel=1e-10)
    return drawn


def test_sweep_runs_the_inertial_least_squares():
    """[adaptation] parameters = ["mass", "inertia"] in a sweep file (refused before): the
    least squares in the summary rollout, two runs of plant mass U(1.5, 3) kg."""
    drawn = _sweep_rows({"object_mass": {"uniform": [1.5, 3.0]}}, runs=2, seed=1)
    assert len({params.object_mass for params in drawn}) == 2
