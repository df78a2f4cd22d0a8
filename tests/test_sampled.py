"""The sampled, delayed outer loop (closedchain.control.sampled) and the gains designed for
it (issue 11, "a force loop that survives sampling and delay").

The channel models are checked against independent formulations: the force loop against
its textbook limits, the motion loop's one-period transition against a direct numerical
integration of the held, delayed triple integrator, and its poles against exp(p h) as
h -> 0. The design is checked against a brute-force search, and in closed loop on the
paper's circle at cells of the period x delay map where the paper's gains are unstable.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from closedchain.analysis.comparison.report import predicted_map
from closedchain.analysis.comparison.study import MAX_PLANT_STEP, paths
from closedchain.analysis.config import parse_scenario, scenario_document
from closedchain.analysis.metrics import run_metrics
from closedchain.control import OuterLoop
from closedchain.control.outer_loop import PAPER_POSITION_POLES, triple_integrator_gains
from closedchain.control.sampled import (
    GAIN_MARGIN,
    delay_split,
    force_loop_radius,
    loop_radii,
    motion_loop_matrix,
    motion_loop_radius,
    sampled_force_gain,
    sampled_outer_loop,
)
from closedchain.errors import ConfigError, ParameterError
from closedchain.simulation import simulate
from closedchain.simulation.plants import make_plant

PERIODS = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3)
DELAYS = (0.0, 1e-3, 2e-3, 5e-3)
K_PAPER = triple_integrator_gains(PAPER_POSITION_POLES)


def test_delay_split():
    assert delay_split(1e-3, 0.0) == (0, 0.0)
    assert delay_split(1e-3, 2e-3) == (2, 0.0)  # 2e-3 / 1e-3 rounds below 2: still 2
    m, f = delay_split(2e-3, 5e-3)
    assert m == 2 and f == pytest.approx(0.5, abs=1e-12)
    with pytest.raises(ParameterError, match="input_delay = -0.001"):
        delay_split(1e-3, -1e-3)
    with pytest.raises(ParameterError, match="control_period = 0"):
        delay_split(0, 0.0)


@pytest.mark.parametrize("kh", [0.1, 0.7, 1.0, 1.5, 1.99, 2.01, 3.0])
def test_force_loop_without_delay_is_one_minus_kh(kh):
    """e_(k+1) = (1 - k_F h) e_k: the radius is |1 - k_F h| (the extra root of the stored
    input is 0)."""
    assert force_loop_radius(kh / 1e-3, 1e-3, 0.0) == pytest.approx(abs(1.0 - kh), abs=1e-12)


def _transition_by_integration(gains, period, delay):
    """The motion loop's transition, independently: integrate x''' = v(t) over one period
    with solve_ivp for each basis state (x_0, v_(-1), ..., v_(-m-1)), v_0 = -K x_0, the
    input v_(-m-1) over [0, f h) and v_(-m) over [f h, h) (module docstring's timing)."""
    m, f = delay_split(period, delay)
    size = 3 + m + 1
    k = np.asarray(gains, float)
    columns = []
    for j in range(size):
        z = np.zeros(size)
        z[j] = 1.0
        x0, past = z[:3], z[3:]  # past[i] = v_(-(i+1))
        history = np.concatenate([[-k @ x0], past])  # history[i] = v_(-i)
        x = x0
        for start, stop, v in ((0.0, f * period, history[m + 1]), (f * period, period, history[m])):
            if stop > start:
                x = solve_ivp(
                    lambda t, y, v=v: [y[1], y[2], v],
                    (start, stop),
                    x,
                    rtol=1e-12,
                    atol=1e-14,
                    method="DOP853",
                ).y[:, -1]
        columns.append(np.concatenate([x, history[: m + 1]]))
    return np.array(columns).T


@pytest.mark.parametrize("period, delay", [(1e-3, 0.0), (2e-3, 5e-3), (5e-3, 2e-3), (10e-3, 1e-3)])
def test_motion_loop_matrix_is_the_integrated_transition(period, delay):
    np.testing.assert_allclose(
        motion_loop_matrix(K_PAPER, period, delay),
        _transition_by_integration(K_PAPER, period, delay),
        rtol=1e-9,
        atol=1e-9,
    )


@pytest.mark.parametrize("period", [1e-4, 1e-5])
def test_motion_loop_poles_tend_to_exp_ph(period):
    """Without delay the hold perturbs each continuous pole p by O(p^2 h) (it delays the
    feedback by h/2 on average), so the sampled poles are exp(p h) + O((|p| h)^2)."""
    values = np.linalg.eigvals(motion_loop_matrix(K_PAPER, period, 0.0))
    values = values[np.abs(values) > 0.5]  # the stored input's root is 0
    expected = np.exp(np.array(PAPER_POSITION_POLES) * period)
    bound = (max(abs(p) for p in PAPER_POSITION_POLES) * period) ** 2
    for z in expected:
        assert np.min(np.abs(values - z)) < bound


def test_the_design_keeps_the_papers_gains_at_1ms_without_delay():
    loop = sampled_outer_loop(OuterLoop(), 1e-3, 0.0)
    assert loop.force_gain == 300.0
    np.testing.assert_allclose(loop.position_poles, PAPER_POSITION_POLES, rtol=1e-12)


@pytest.mark.parametrize("period", [5e-3, 10e-3, 20e-3])
def test_without_delay_the_force_design_is_deadbeat(period):
    """The worst radius over loop-gain errors g in [0.5, 1.5] is max(|1 - 0.5 k h|,
    |1 - 1.5 k h|), smallest (0.5) at k h = 1: below the paper's 300 1/s from h = 3.3 ms."""
    assert sampled_force_gain(300.0, period, 0.0) == pytest.approx(1.0 / period, rel=1e-6)


def _worst(radius):
    return max(radius(g) for g in np.linspace(GAIN_MARGIN[0], GAIN_MARGIN[1], 5))


@pytest.mark.parametrize("period, delay", [(1e-3, 5e-3), (10e-3, 2e-3), (20e-3, 1e-3)])
def test_the_force_design_is_the_best_gain_up_to_the_papers(period, delay):
    """No gain of a fine grid on (0, 300] gives a smaller worst-case spectral radius."""
    best = sampled_force_gain(300.0, period, delay)
    value = _worst(lambda g: force_loop_radius(g * best, period, delay))
    grid = np.linspace(0.5, 300.0, 600)
    assert value <= min(_worst(lambda g: force_loop_radius(g * k, period, delay)) for k in grid) + 1e-9


def test_the_design_is_predicted_stable_in_every_cell_of_the_map():
    grid = predicted_map("sampled", PERIODS, DELAYS)
    assert grid.all()
    paper = predicted_map("paper", PERIODS, DELAYS)
    assert paper.sum() == 13  # the comparison's measured map of the paper's law: 13


def _circle_run(outer_loop, period, delay):
    scenario = dataclasses.replace(paths()["circle"], outer_loop=outer_loop)
    plant = make_plant(
        "reduced",
        scenario.mechanism,
        torque_limit=scenario.torque_limit,
        substeps=max(1, math.ceil(period / MAX_PLANT_STEP - 1e-9)),
    )
    result = simulate(
        plant,
        scenario.controller(),
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=period,
        input_delay=delay,
        limits=scenario.limits,
    )
    return result, run_metrics(result, scenario.trajectory, scenario.duration)


@pytest.mark.parametrize("period, delay", [(10e-3, 0.0), (2e-3, 5e-3), (20e-3, 2e-3)])
def test_the_design_holds_the_circle_where_the_papers_gains_diverge(period, delay):
    """Cells where the paper's force loop is unstable (radius 2, 1.03, 4.3): with the
    designed gains the run completes and is stable by the comparison's criterion (tracking
    error after 0.5 s < 5 cm, force error after 0.5 s < 1 N: the nominal run's is ~0)."""
    assert max(loop_radii(OuterLoop(), period, delay)) > 1.0
    result, metrics = _circle_run(sampled_outer_loop(OuterLoop(), period, delay), period, delay)
    assert result.completed, result.message
    assert metrics["tracking_max_after_0.5s_m"] < 0.05
    assert metrics["force_error_max_after_0.5s_N"] < 1.0


def test_the_motion_loop_has_its_own_limit():
    """At 20 ms the force design alone (k_F = 50 1/s, deadbeat) is not enough: with the
    paper's poles the motion loop's radius is 4.1. An unstable linear loop grows until the
    torque limit bounds it, so the run does not diverge: it settles into a saturated
    oscillation (the torques at the 150 N m limit, force errors at the scale of those
    torques over ~1 m arms, far above the 1 N tolerance). The design's scaled poles (radius
    0.93) let it converge instead. Judged over the last second, past any start transient."""
    period = 20e-3
    force_only = dataclasses.replace(OuterLoop(), force_gain=sampled_force_gain(300.0, period, 0))
    assert motion_loop_radius(K_PAPER, period, 0.0) > 4.0
    designed = sampled_outer_loop(OuterLoop(), period, 0.0)
    assert max(loop_radii(designed, period, 0.0)) < 0.95
    for loop, oscillates in ((force_only, True), (designed, False)):
        result, _ = _circle_run(loop, period, 0.0)
        assert result.completed, result.message
        late = result.time >= 1.0
        force = np.max(np.abs(result.internal - result.internal_desired)[late])
        saturated = np.mean(np.any(np.abs(result.torque[late]) >= 150.0 - 1e-9, axis=1))
        if oscillates:
            assert force > 10.0 and saturated > 0.1
        else:
            assert force < 1.0 and saturated == 0.0


def test_scenario_files_take_the_design_and_the_delay():
    document = scenario_document(paths()["circle"])
    document["controller"]["gain_design"] = "sampled"
    document["simulation"].update(control_period=0.01, input_delay=0.002)
    scenario = parse_scenario(document)
    assert (scenario.gain_design, scenario.input_delay) == ("sampled", 0.002)
    assert parse_scenario(scenario_document(scenario)) == scenario
    designed = scenario.controller().outer_loop
    assert designed == sampled_outer_loop(scenario.outer_loop, 0.01, 0.002)
    document["controller"]["gain_design"] = "discrete"
    with pytest.raises(ConfigError, match="gain_design") as error:
        parse_scenario(document)
    assert len(str(error.value).splitlines()) == 1
    document["controller"]["gain_design"] = "sampled"
    document["simulation"]["input_delay"] = 5.0
    with pytest.raises(ConfigError, match=r"\[simulation\] input_delay = 5.0: expected less"):
        parse_scenario(document)
