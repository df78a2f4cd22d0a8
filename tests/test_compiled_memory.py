"""The compiled closed loop with the scenario file's newer options (issue 11): gains
designed for the sampled loop (runtime inputs of the step: one compilation serves both
designs) and an input delay (the queue of pending commands in the step's state), each
against :func:`closedchain.simulate` (the numpy loop, an independent implementation of
the same sampled-data loop: its own queue and plant calls)."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain import simulate
from closedchain.analysis.config import load_scenario
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.integral import IntegralAction
from closedchain.simulation.compiled_loop import CompiledClosedLoop, simulate_compiled
from closedchain.simulation.compiled_step import StepLayout, gain_vector, step_library

#: compiled loop vs simulate, largest deviation / largest value: the two evaluate the same
#: graph in a different order (CSE, Householder QR vs numpy's LU), ~1e-13 per step, and the
#: closed loop is contracting, so the difference stays near rounding (tests/test_compiled.py)
RTOL_LOOP = 1e-10
FIELDS = ("pose", "pose_rate", "theta", "theta_dot", "torque", "torque_rate", "wrenches")


def _scenario(name="paper_line", **changes):
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    return dataclasses.replace(scenario, **changes)


def _relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _agree(scenario, duration) -> dict:
    plant, controller = scenario.build()
    kwargs = dict(
        initial_position=scenario.initial_position,
        duration=duration,
        control_period=scenario.control_period,
        input_delay=scenario.input_delay,
        self_motion=scenario.initial_self_motion,
    )
    reference = simulate(plant, controller, **kwargs)
    fast = simulate_compiled(plant, controller, **kwargs)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    assert fast.time.shape == reference.time.shape
    return {name: _relative(getattr(fast, name), getattr(reference, name)) for name in FIELDS}


def test_sampled_gain_design_runs_compiled_and_shares_the_compilation():
    """gain_design = "sampled" at 5 ms: other gains (the design lowers k_F), the
    same compiled library as the continuous design (the gains are runtime inputs)."""
    sampled = _scenario(control_period=0.005, gain_design="sampled")
    continuous = dataclasses.replace(sampled, gain_design="continuous")
    plant, controller = sampled.build()
    other = continuous.controller()
    assert not np.allclose(gain_vector(controller.gains), gain_vector(other.gains))
    assert step_library(plant, controller) is step_library(plant, other)
    errors = _agree(sampled, 0.5)
    assert max(errors.values()) <= RTOL_LOOP, errors


@pytest.mark.parametrize("delay_periods", [1.5, 2.0])
def test_input_delay_runs_compiled(delay_periods):
    """A delay of a period and a half (each period split in two) and of two whole periods
    (a pure shift of the commands), with the gains designed for it."""
    period = 0.002
    scenario = _scenario(control_period=period, input_delay=delay_periods * period, gain_design="sampled")
    errors = _agree(scenario, 0.3)
    assert max(errors.values()) <= RTOL_LOOP, errors
    plant, controller = scenario.build()
    loop = CompiledClosedLoop(plant, controller, period, input_delay=scenario.input_delay)
    assert loop.layout.slots == int(delay_periods) + 1
    assert loop.layout == StepLayout.of(plant, slots=int(delay_periods) + 1)


def _sweep_agrees(
    controller_keys: dict, periods, runs: int = 3, seed: int = 2, adaptation: dict | None = None, **sweep_keys
) -> set:
    """Rows of a 0.6 s sweep of the line (plant mass U(5, 15) kg, no noise) with the
    [controller] and [sweep] keys given, each against simulate() of the same run (plant
    mass, start, period, delay, the scenario's controller designed for them); the drawn
    (period, delay) pairs."""
    from closedchain.analysis.config import read_toml
    from closedchain.analysis.sweep_engine import run_one
    from closedchain.analysis.sweep_spec import parse_sweep, sample_run
    from closedchain.simulation.result import tracking_error

    document = read_toml(resources.files("closedchain") / "scenarios" / "sweep_line.toml", "sweep file")
    document["simulation"]["duration"] = 0.6
    document["controller"].update(controller_keys)
    if adaptation is not None:
        document["adaptation"] = adaptation
    document["sweep"].update(control_period={"choice": list(periods)}, sensor_noise={}, **sweep_keys)
    scenario, spec = parse_sweep(document)
    drawn = set()
    for index in range(runs):
        row, params = run_one(scenario, spec, seed, index), sample_run(spec, scenario, seed, index)
        drawn.add((params.control_period, params.input_delay))
        run = dataclasses.replace(
            scenario.with_plant_mass(params.object_mass, "run"),
            control_period=params.control_period,
            input_delay=params.input_delay,
            initial_position=tuple(params.initial_position),
            force_setpoint=tuple(params.force_setpoint),
        )
        plant, controller = run.build()
        result = simulate(
            plant,
            controller,
            initial_position=run.initial_position,
            duration=run.duration,
            control_period=run.control_period,
            input_delay=run.input_delay,
        )
        assert row["status"] == result.status.value, (row, result.message)
        after = result.time >= 0.5 - 1e-12
        tracking = tracking_error(result.pose[after, 0:2], result.pose_desired[after, 0:2])
        # the summary's fold and simulate evaluate the same loop in another order (~1e-13
        # per step); 1e-8 of a millimetre-sized error is far below any modelling effect
        assert row["tracking_max_after_0.5s_m"] == pytest.approx(np.max(tracking), rel=1e-8)
        assert row["peak_torque_Nm"] == pytest.approx(np.max(np.abs(result.torque)), rel=1e-10)
    return drawn


def test_sweep_draws_periods_with_sampled_gains():
    """gain_design = "sampled" and periods of 2 and 5 ms: each run's gains are designed for
    its drawn period (runtime inputs of the one compiled step)."""
    drawn = _sweep_agrees({"gain_design": "sampled"}, (0.002, 0.005))
    assert {period for period, _ in drawn} == {0.002, 0.005}, drawn


def test_sweep_runs_integral_action():
    """integral = true: the integrators in the sweep's compiled step, periods 1 and 2 ms
    with the sampled design (its integral gains follow the designed poles)."""
    drawn = _sweep_agrees({"integral": True, "gain_design": "sampled"}, (0.001, 0.002), runs=2, seed=3)
    assert {period for period, _ in drawn} == {0.001, 0.002}, drawn


def test_sweep_draws_the_input_delay():
    """[sweep] input_delay = {choice = [1.5 ms, 4 ms]} at 1 and 2 ms with the sampled
    design: split and whole-period delays, one compiled library per whole-period count."""
    drawn = _sweep_agrees(
        {"gain_design": "sampled"}, (0.001, 0.002), runs=3, seed=4, input_delay={"choice": [0.0015, 0.004]}
    )
    assert len({delay for _, delay in drawn}) == 2, drawn


def test_integral_action_runs_compiled_with_its_anti_windup():
    """Integral action on a 13 kg plant under the 10 kg model: the torques saturate at the
    start (so the anti-windup rule acts), the integrators ride in the step's state, and
    "conditional" and "bumpless" each agree with simulate (and differ from each other)."""
    runs = {}
    for rule in ("conditional", "bumpless"):
        scenario = _scenario(integral=IntegralAction(anti_windup=rule)).with_plant_mass(13.0, rule)
        errors = _agree(scenario, 0.4)
        assert max(errors.values()) <= RTOL_LOOP, (rule, errors)
        plant, controller = scenario.build()
        loop = CompiledClosedLoop(plant, controller)
        assert loop.layout.integral == 2 and loop.layout.state == StepLayout.of(plant).state + 4
        runs[rule] = simulate_compiled(
            plant, controller, duration=0.4, initial_position=scenario.initial_position
        )
    torque = runs["conditional"].torque
    assert np.max(np.abs(torque)) == 150.0  # the limit: saturated
    assert _relative(runs["bumpless"].torque, torque) > 1e-6  # the rule matters


def test_mass_estimator_runs_compiled():
    """[adaptation] (the NLMS mass estimator) with integral action on a 13 kg plant under
    the 10 kg model: the estimate rides in the step's state and follows simulate's
    ControllerMemory sample by sample (the law linearizes with it, so the runs agree)."""
    scenario = _scenario(adaptation=MassAdaptation(), integral=IntegralAction()).with_plant_mass(
        13.0, "adaptive"
    )
    errors = _agree(scenario, 0.4)
    assert max(errors.values()) <= RTOL_LOOP, errors
    plant, controller = scenario.build()
    reference = simulate(plant, controller, initial_position=scenario.initial_position, duration=0.4)
    loop = CompiledClosedLoop(plant, controller)
    x0 = loop.initial_state(scenario.initial_position)
    run = loop.rollout(x0, loop.table(len(reference.time))[0], loop.parameters(len(reference.time)))
    compiled = run.states[1:, loop.layout.estimator.start]  # the estimate after each sample
    numpy = np.array([m.inverse_mass for m in reference.controller_memory])[:-1]
    assert 1.0 / numpy[-1] > 11.0  # it moved toward 13 kg
    assert _relative(compiled, numpy) <= RTOL_LOOP


def test_sweep_runs_the_mass_estimator():
    """[adaptation] in a sweep file: the estimator in the summary rollout, two runs."""
    _sweep_agrees({"gain_design": "sampled"}, (0.001,), runs=2, seed=5, adaptation={})
