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

import numpy as np
import pytest

from closedchain.analysis.comparison import comparison_claims, render_comparison
from closedchain.analysis.comparison.study import (
    CONTROLLERS,
    NO_MASS_SWEEP,
    REMEDIES,
    Case,
    compiles,
    plan_cases,
    run_case,
    run_comparison,
)

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

MASS = 20.0  # kg, plant; the controllers assume 10 kg


@pytest.fixture(scope="module")
def tiny():
    cases = [Case(name, "circle", "mass", plant_mass=MASS) for name in ("paper", *REMEDIES)]
    return run_comparison(cases=cases, workers=1, extras=True)


def test_the_remedies_are_rows_of_the_comparison():
    assert {"integral", "adaptive", "sampled", "sampled_force"} <= set(CONTROLLERS)
    cases = plan_cases(masses=(1.0, 20.0), periods=(1e-3, 5e-3), delays=(0.0, 2e-3), engines=("mujoco",))
    for name in REMEDIES:
        mine = [c for c in cases if c.controller == name]
        assert {c.plant for c in mine} == {"reduced"}  # the engines check plants, not laws
        assert {(c.path, c.plant_mass) for c in mine if c.condition == "mass"} == {
            (p, m) for p in ("line", "circle", "figure_eight") for m in (1.0, 20.0)
        }
        # of the timing grid: the 1 ms row and the no-delay column only
        assert {(c.control_period, c.input_delay) for c in mine if c.condition == "timing"} == {
            (1e-3, 2e-3),
            (5e-3, 0.0),
        }
    minimax = [c for c in cases if c.controller == "optimal_load_minimax"]
    assert "optimal_load_minimax" in NO_MASS_SWEEP
    assert not any(c.condition == "mass" for c in minimax)
    assert len([c for c in minimax if c.condition == "timing"]) == 3  # on the stability map


def test_the_remedies_remove_the_offset(tiny):
    paper, integral, adaptive = (
        tiny.find(name, "circle", plant_mass=MASS).metrics for name in ("paper", "integral", "adaptive")
    )
    assert paper["tracking_max_after_1s_m"] > 10e-3  # ~2 mm per kg of error
    for metrics in (integral, adaptive):
        assert metrics["loop"] == "compiled" and metrics["status"] == "success"
        assert metrics["tracking_max_after_1s_m"] < 1e-3  # the target
        assert all(math.isfinite(v) for v in metrics.values() if isinstance(v, float))
    assert abs(adaptive["final_mass_estimate_kg"] - MASS) < 0.02 * MASS
    assert integral["final_mass_estimate_kg"] is None and paper["final_mass_estimate_kg"] is None


def test_figures_and_sections_of_the_own_runs(tiny, tmp_path):
    pytest.importorskip("matplotlib")
    from closedchain.interfaces.comparison_plots import comparison_figures

    online, constant = tiny.extras["friction_online"], tiny.extras["friction_constant"]
    assert online.report.margin.min() > 0.0  # inside every cone at every sample
    assert constant.report.margin.min() < 0.0  # the constant set-point slips
    switched, unswitched = (
        tiny.extras[f"actuator_loss_{k}"].metrics["actuator_failure"] for k in ("switched", "unswitched")
    )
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


#: compiled row vs Python row of the same case, largest deviation / largest value of each
#: array: the compiled step evaluates the graph of the same law, plant and memory update
#: (integrators, NLMS estimate) in another order (CSE, Householder QR against numpy's LU),
#: ~1e-14 per step, and the closed loop contracts, so the runs stay near rounding; measured
#: <= 2.3e-13 (the integral run's torques, 86 samples at the limit), with a 2 ms delay as
#: without. 1e-10 leaves three orders; a wrong rule (a torque entering the limit handled on
#: the wrong sample, the estimate of the wrong sample) moves them by 1e-3 or more.
RTOL_ROW = 1e-10


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("name, delay", [("integral", 0.0), ("adaptive", 0.0), ("adaptive", 2e-3)])
def test_the_remedies_compiled_rows_agree_with_the_python_loop(name, delay):
    """Each remedy on the 20 kg circle (the integrators wind up, the estimate moves from 10
    to 20 kg, the torques saturate early), and the estimator with a 2 ms input delay: the
    compiled row (the law's memory in the step's state, read back as ControllerMemory)
    against ``run_case(case, compiled=False)`` sample by sample: tracking error, force
    error, torques, the mass estimate and the integrators, and the row's metrics. The case
    is labelled nominal so that the row keeps its arrays."""
    case = Case(name, "circle", plant_mass=MASS, input_delay=delay)
    assert compiles(case)
    fast, slow = run_case(case), run_case(case, compiled=False)
    assert (fast.metrics["loop"], slow.metrics["loop"]) == ("compiled", "python")
    a, b = fast.result, slow.result
    assert (a.status, a.message, a.time.shape) == (b.status, b.message, b.time.shape)
    for field in ("position_error", "force_error", "torque", "torque_rate", "condition_number"):
        assert _relative(getattr(a, field), getattr(b, field)) <= RTOL_ROW, field
    assert len(a.controller_memory) == len(b.controller_memory) == len(b.time)
    reads = [lambda m: m.mass, lambda m: m.at_limit] + ([lambda m: m.integral] if name == "integral" else [])
    for read in reads:
        assert (
            _relative([read(m) for m in a.controller_memory], [read(m) for m in b.controller_memory])
            <= RTOL_ROW
        )
    assert any(np.any(m.at_limit) for m in b.controller_memory)  # the anti-windup rule acts
    if name == "adaptive":
        assert b.controller_memory[-1].mass > 19.0  # the estimate moved
        assert fast.metrics["final_mass_estimate_kg"] == pytest.approx(
            slow.metrics["final_mass_estimate_kg"], rel=RTOL_ROW
        )
    for key in (
        "tracking_max_after_1s_m",
        "force_rms_after_0.1s_N",
        "peak_torque_max_Nm",
        "torque_squared_integral_N2m2s",
    ):
        assert fast.metrics[key] == pytest.approx(slow.metrics[key], rel=RTOL_ROW), key
    assert fast.metrics["time_at_limit_s"] == slow.metrics["time_at_limit_s"]
