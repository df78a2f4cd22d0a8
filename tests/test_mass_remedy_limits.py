"""Where the mass remedies meet the issue's 1 mm and where the torque limit forbids it
(issue 11, part 1; README "No offset under a wrong load mass"), and the "hold" anti-windup
(closedchain.control.integral).

Independent reasons for the bounds: the issue's target (at most 1 mm after 1 s wherever the
torque limit permits); whether the limit permits is read from the paper's law told the
true mass without a limit (the reproduction checks that law against the designed linear
response): the torque the path itself asks once the start is over, against 150 N m.
"hold" keeps eta = e'' + k2 e' + k1 e + k0 xi (the paper's gains) over saturated samples,
an identity checked on the update rule itself; from the bumpless start (eta = 0) it
therefore stays near the paper's law through a saturated start at the exact mass.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from closedchain.analysis.comparison.study import paths
from closedchain.analysis.mass_remedies import remedy_scenario
from closedchain.analysis.scenario import run_scenario
from closedchain.control.integral import IntegralAction, bumpless_integral, integral_in_use, integral_update
from closedchain.control.outer_loop import PAPER_POSITION_POLES, triple_integrator_gains
from closedchain.simulation.compiled_loop import simulate_compiled

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

LIMIT = 150.0  # N m, the paper's
TARGET = 1e-3  # m: the bound on the tracking error after 1 s


def _run(path: str, mass: float, law: str, **changes):
    scenario = paths()[path]
    scenario = scenario.with_plant_mass(mass, f"{path}_{mass:g}kg") if mass != 10.0 else scenario
    return run_scenario(dataclasses.replace(remedy_scenario(scenario, law), **changes)).result


def _after(result, values, start: float) -> float:
    return float(values[result.time >= start - 1e-12].max())


def test_hold_keeps_the_disturbance_estimate_while_saturated():
    """Over saturated samples eta = k0 (xi - xi_b) stays at its value when the torques
    reached the limit, whatever the errors do; unsaturated, xi integrates h e."""
    k0, k1, k2 = triple_integrator_gains(PAPER_POSITION_POLES)
    rng = np.random.default_rng(3)
    integral, held, h = np.array([2e-4, -1e-4]), None, 1e-3
    saturation = [False, True, True, True, False, False]
    for was, now in zip([False, *saturation[:-1]], saturation):
        errors = rng.normal(scale=(1e-2, 1e-1, 1.0), size=(2, 3)).T  # e, e', e'' (m, m/s, m/s^2)
        bumpless = bumpless_integral(k0, k1, k2, *errors)
        used = integral_in_use(integral, bumpless, started=True, saturated=was, anti_windup="hold")
        eta = k0 * (used - bumpless)
        if was:
            assert np.allclose(eta, held, rtol=1e-12, atol=0.0)
        else:
            assert np.array_equal(used, integral)
        held = eta
        integral = integral_update(used, errors[0], h, saturated=now, anti_windup="hold", bumpless=bumpless)
        if not now:
            assert np.allclose(integral, used + h * errors[0], rtol=1e-15, atol=0.0)


def test_hold_stays_near_the_papers_law_through_a_saturated_start():
    """The circle at the exact mass saturates at its start. "hold" keeps eta at the small
    value it had when the torques reached the limit (eta = 0 at the bumpless start, then
    the sampled loop's O(h) residual), so it stays near the paper's law; "conditional"
    freezes xi and lets eta follow the error the saturation opens."""
    runs = {
        law: _run("circle", 10.0, "integral", duration=0.2, integral=IntegralAction(anti_windup=law))
        for law in ("hold", "conditional")
    }
    paper = _run("circle", 10.0, "paper", duration=0.2)
    saturated = np.array([m.saturated for m in runs["hold"].controller_memory])
    first = int(np.argmax(saturated))
    assert first < 5 and int(np.argmin(saturated[first:])) > 20  # a saturated start
    hold, conditional = (np.abs(runs[k].pose - paper.pose).max() for k in runs)
    assert hold < 0.1 * conditional  # measured 0.08x
    # the force window: within 20 % of the paper's law (the issue allows 2x)
    assert _after(runs["hold"], runs["hold"].force_error, 0.1) < 1.2 * _after(paper, paper.force_error, 0.1)


def test_hold_runs_compiled():
    """The compiled step's "hold" rule (xi_b from the memory law) against simulate's, on a
    13 kg plant whose start saturates; RTOL as tests/test_compiled_memory.py (the same
    graph evaluated in another order)."""
    scenario = dataclasses.replace(
        paths()["line"], duration=0.25, integral=IntegralAction(anti_windup="hold")
    )
    scenario = scenario.with_plant_mass(13.0, "hold")
    plant, controller = scenario.build()
    kwargs = dict(initial_position=scenario.initial_position, duration=scenario.duration)
    fast, reference = (run(plant, controller, **kwargs) for run in (simulate_compiled, _simulate))
    assert np.max(np.abs(reference.torque)) == LIMIT  # saturated: the rule acts
    for name in ("pose", "theta", "torque"):
        a, b = getattr(fast, name), getattr(reference, name)
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b)), name


def _simulate(plant, controller, **kwargs):
    from closedchain import simulate

    return simulate(plant, controller, **kwargs)


@pytest.fixture(scope="module")
def eight_20kg():
    """The figure-eight with a 20 kg plant against the nominal 10 kg: the paper's law told
    the true mass with and without the limit, and the adaptive law; 1.5 s of the 3 s loop
    (the path's torque peaks at about 1.0 s, the first mid-path saturation is 0.9-1.3 s)."""
    return {law: _run("figure_eight", 20.0, law, duration=1.5) for law in ("unlimited", "exact", "adaptive")}


def test_the_figure_eight_at_20kg_needs_more_than_the_limit(eight_20kg):
    """Once the start is over the path itself asks more than 150 N m (so no law can hold
    1 mm there): the exact-mass law saturates mid-path, and the adaptive law (its estimate
    converged) is that law, so its residual is the limit's, not the estimator's."""
    unlimited, exact, adaptive = (eight_20kg[k] for k in ("unlimited", "exact", "adaptive"))
    assert _after(unlimited, np.abs(unlimited.torque).max(axis=1), 0.1) > LIMIT
    assert _after(unlimited, unlimited.position_error, 1.0) < 1e-5  # it tracks, unlimited
    at_limit = np.any(np.abs(exact.torque) >= LIMIT * (1 - 1e-9), axis=1)
    assert np.count_nonzero(at_limit & (exact.time > 0.5)) > 100  # > 0.1 s mid-path
    assert _after(exact, exact.position_error, 1.0) > TARGET
    assert adaptive.controller_memory[-1].mass == pytest.approx(20.0, rel=1e-4)
    late = exact.time >= 0.5 - 1e-12  # the estimate converges in the saturated start
    assert np.abs(adaptive.position_error - exact.position_error)[late].max() < 1e-4  # 0.1 mm


@pytest.mark.parametrize(
    "path, mass, law",
    [
        ("line", 30.0, "integral_hold"),  # 133 N m needed after the start: permitted
        ("figure_eight", 1.0, "integral_hold"),
        ("figure_eight", 15.0, "adaptive"),  # 118 N m needed after the start
    ],
)
def test_offset_within_the_target_where_the_limit_permits(path, mass, law):
    result = _run(path, mass, law)
    assert str(result.status) != "failed"
    assert _after(result, result.position_error, 1.0) < TARGET


def test_hold_is_a_scenario_file_option():
    from closedchain.analysis.config import parse_scenario, scenario_document

    document = scenario_document(paths()["line"])
    document["controller"].update(integral=True, integral_pole=-90.0, anti_windup="hold")
    assert parse_scenario(document).integral == IntegralAction(-90.0, "hold")
