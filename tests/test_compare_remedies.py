"""``compare``'s rows for the mass-error remedies (integral action, mass adaptation), the
minimax QP on the timing grid, and the figures of its own runs (friction margins, the
actuator loss), on a tiny case set: the 20 kg circle under the paper's law and both
remedies, and the four figure runs, in one batch (module fixture, ~15 s).

Independent reasons for the bounds: the paper's law leaves a steady offset proportional
to the mass error (issue 11: about 2 mm per kg on the circle, so > 10 mm at 20 kg against
a nominal 10 kg); the remedies' target is the issue's (at most 1 mm after 1 s, estimate
within 2 % of the true mass); the online squeeze is built to keep every contact inside its
cone, and the shipped friction scenario is built so that the constant set-point leaves it.
"""

from __future__ import annotations

import math

import pytest

from closedchain.analysis.comparison import comparison_claims, render_comparison
from closedchain.analysis.comparison.study import (CONTROLLERS, NO_MASS_SWEEP, REMEDIES, Case,
                                                   plan_cases, run_comparison)

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

MASS = 20.0          # kg, plant; the controllers assume 10 kg


@pytest.fixture(scope="module")
def tiny():
    cases = [Case(name, "circle", "mass", plant_mass=MASS) for name in ("paper", *REMEDIES)]
    return run_comparison(cases=cases, workers=1, extras=True)


def test_the_remedies_are_rows_of_the_comparison():
    assert {"integral", "adaptive", "sampled", "sampled_force"} <= set(CONTROLLERS)
    cases = plan_cases(masses=(1.0, 20.0), periods=(1e-3, 5e-3), delays=(0.0, 2e-3),
                       engines=("mujoco",))
    for name in REMEDIES:
        mine = [c for c in cases if c.controller == name]
        assert {c.plant for c in mine} == {"reduced"}      # the engines check plants, not laws
        assert {(c.path, c.plant_mass) for c in mine if c.condition == "mass"} == {
            (p, m) for p in ("line", "circle", "figure_eight") for m in (1.0, 20.0)}
        # of the timing grid: the 1 ms row and the no-delay column only
        assert {(c.control_period, c.input_delay) for c in mine if c.condition == "timing"} == {
            (1e-3, 2e-3), (5e-3, 0.0)}
    minimax = [c for c in cases if c.controller == "optimal_load_minimax"]
    assert "optimal_load_minimax" in NO_MASS_SWEEP
    assert not any(c.condition == "mass" for c in minimax)
    assert len([c for c in minimax if c.condition == "timing"]) == 3   # on the stability map


def test_the_remedies_remove_the_offset(tiny):
    paper, integral, adaptive = (tiny.find(name, "circle", plant_mass=MASS).metrics
                                 for name in ("paper", "integral", "adaptive"))
    assert paper["tracking_max_after_1s_m"] > 10e-3              # ~2 mm per kg of error
    for metrics in (integral, adaptive):
        assert metrics["loop"] == "python" and metrics["status"] == "success"
        assert metrics["tracking_max_after_1s_m"] < 1e-3          # the target
        assert all(math.isfinite(v) for v in metrics.values() if isinstance(v, float))
    assert abs(adaptive["final_mass_estimate_kg"] - MASS) < 0.02 * MASS
    assert integral["final_mass_estimate_kg"] is None and paper["final_mass_estimate_kg"] is None


def test_figures_and_sections_of_the_own_runs(tiny, tmp_path):
    pytest.importorskip("matplotlib")
    from closedchain.interfaces.comparison_plots import comparison_figures
    online, constant = tiny.extras["friction_online"], tiny.extras["friction_constant"]
    assert online.report.margin.min() > 0.0          # inside every cone at every sample
    assert constant.report.margin.min() < 0.0        # the constant set-point slips
    switched, unswitched = (tiny.extras[f"actuator_loss_{k}"].metrics["actuator_failure"]
                            for k in ("switched", "unswitched"))
    assert switched["after"]["tracking_max_m"] < 1e-3 < unswitched["after"]["tracking_max_m"]
    figures = comparison_figures(tiny, tmp_path)
    names = [name for name, _ in figures]
    assert names[-2:] == ["friction_margin.png", "actuator_loss.png"]
    assert all((tmp_path / name).stat().st_size > 1000 for name in names)
    text = render_comparison(tiny, comparison_claims(tiny), figures=figures, elapsed_s=1.0)
    assert "](friction_margin.png)" in text and "](actuator_loss.png)" in text
    assert "## Friction margins" in text and "## One actuator lost" in text
    assert "### The steady offset and its remedies" in text
    assert "| circle |" in text.split("### The steady offset")[1]
