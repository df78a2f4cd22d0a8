"""The comparison study: the numbers behind the verdicts of comparison.md.

A subset of the full study's cases (the full grid takes ~7 minutes): every
number asserted here is one a verdict rests on. Independent reasons: the
sampled, delayed force loop's characteristic polynomial (A-5), and the
structure of each law (no force control in the minimum-norm law, squeeze
driven by tracking errors in leader-follower).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from closedchain.analysis.comparison.study import (
    CONTROLLERS,
    Case,
    build_controller,
    compiles,
    paths,
    run_case,
    run_comparison,
)
from closedchain.analysis.comparison.report import (
    LARGE_FORCE,
    comparison_claims,
    force_gains,
    force_loop_stable,
    force_loops_stable,
    sampled_design_summary,
    render_comparison,
)

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

PATHS = ("line", "circle", "figure_eight")
TIMING = [(10e-3, 0.0), (10e-3, 2e-3), (2e-3, 5e-3), (5e-3, 2e-3)]


@pytest.fixture(scope="module")
def comparison():
    cases = [Case(name, path) for name in ("paper", "minimum_norm", "leader_follower") for path in PATHS]
    cases += [Case("lqr", "figure_eight"), Case("algebraic_force", "circle")]
    cases += [Case("paper", "circle", "timing", control_period=p, input_delay=d) for p, d in TIMING]
    cases += [
        Case("algebraic_force", "circle", "timing", control_period=p, input_delay=d)
        for p, d in TIMING[:1] + TIMING[2:3]
    ]
    cases += [Case("sampled", "circle")] + [
        Case("sampled", "circle", "timing", control_period=p, input_delay=d) for p, d in TIMING
    ]
    return run_comparison(cases=cases)


def test_force_loop_prediction_is_the_textbook_result():
    k = 300.0
    # No delay: e(k+1) = (1 - k h) e(k) is stable iff k h < 2.
    assert force_loop_stable(k, 6.6e-3, 0.0) and not force_loop_stable(k, 6.8e-3, 0.0)
    # Small period: the continuous delay margin k (d + h/2) < pi/2, i.e. d < 5.2 ms.
    h = 1e-4
    assert force_loop_stable(k, h, math.pi / (2 * k) - h / 2 - 2e-4)
    assert not force_loop_stable(k, h, math.pi / (2 * k) - h / 2 + 2e-4)


def test_every_controller_is_built_on_the_papers_channels():
    """The study's controllers share the scenario's model, reference and channels: for the
    paper's five-bar theta1, theta2 (the left arm) and F_I = (FIx, FIy)."""
    scenario = paths()["circle"]
    for name in CONTROLLERS:
        controller = build_controller(name, scenario)
        assert [c.name for c in controller.system.channels] == ["left.1", "left.2", "FIx", "FIy"]
        assert controller.system.mechanism == scenario.controller_model()
        np.testing.assert_allclose(
            controller.reference.sample(0.3).third,
            scenario.controller().reference.sample(0.3).third,
            rtol=1e-12,
        )
    assert force_gains("circle") == (300.0, 300.0)
    assert build_controller("optimal_load", scenario).torque_limit == scenario.torque_limit


def test_minimum_norm_and_leader_follower_leave_the_squeeze_uncontrolled(comparison):
    for path in PATHS:
        paper = comparison.find("paper", path).metrics["force_rms_after_0.1s_N"]
        assert paper < 0.01  # the paper's holds F_I,d
        for name in ("minimum_norm", "leader_follower"):
            rms = comparison.find(name, path).metrics["force_rms_after_0.1s_N"]
            assert rms > LARGE_FORCE, (name, path, rms)
    # Tracking is comparable: the difference is in the force, not in the motion.
    for name in ("minimum_norm", "leader_follower"):
        ratio = (
            comparison.find(name, "circle").metrics["tracking_max_after_0.5s_m"]
            / comparison.find("paper", "circle").metrics["tracking_max_after_0.5s_m"]
        )
        assert 0.5 < ratio < 2.0


def test_lqr_degrades_away_from_its_operating_point(comparison):
    lqr = comparison.find("lqr", "figure_eight").metrics["tracking_max_after_0.5s_m"]
    paper = comparison.find("paper", "figure_eight").metrics["tracking_max_after_0.5s_m"]
    assert lqr / paper > 3.0  # measured 5.3


def test_stability_follows_the_force_loop_not_the_claim(comparison):
    for period, delay in TIMING:
        case = comparison.find("paper", "circle", control_period=period, input_delay=delay)
        assert comparison.stable(case) == force_loops_stable(force_gains(), period, delay), (period, delay)
    # Where the paper's force loop is unstable, algebraic distribution is not.
    for period, delay in TIMING[:1] + TIMING[2:3]:
        assert not comparison.stable(
            comparison.find("paper", "circle", control_period=period, input_delay=delay)
        )
        assert comparison.stable(
            comparison.find("algebraic_force", "circle", control_period=period, input_delay=delay)
        )


def test_the_sampled_design_is_stable_where_the_papers_gains_are_not(comparison):
    """At 1 ms without delay the design keeps the paper's gains: the same run, the same
    force error. At the four timing cells (the paper's law is stable in one) the designed
    loop is stable in all four, as its channel models predict; the report says so."""
    paper, sampled = (comparison.find(name, "circle").metrics for name in ("paper", "sampled"))
    assert sampled["force_error_max_after_0.1s_N"] == paper["force_error_max_after_0.1s_N"]
    for period, delay in TIMING:
        assert comparison.stable(
            comparison.find("sampled", "circle", control_period=period, input_delay=delay)
        ), (period, delay)
    design = sampled_design_summary(comparison)
    assert design["sampled_completed"] == len(TIMING) + 1
    text = render_comparison(comparison, comparison_claims(comparison), figures=[], elapsed_s=1.0)
    assert "The sampled-data design (`sampled`" in text


def test_report_renders_with_verdicts(comparison):
    claims = {c.id: c for c in comparison_claims(comparison)}
    assert claims["A-1"].verdict == "holds" and claims["A-2"].verdict == "holds"
    assert "A-4" not in claims  # its LQR runs on the line and circle are not in the subset
    text = render_comparison(comparison, list(claims.values()), figures=[], elapsed_s=1.0)
    assert "| A-1 |" in text and "Stability map" in text and "set-point (1, 1.5)" in text
    assert np.isfinite(comparison.find("paper", "circle").metrics["step_time_median_s"])
    rows = comparison.rows()
    assert len(rows) == len(comparison.results) and all("stable" in row for row in rows)


def test_figures_are_written(comparison, tmp_path):
    """All five figures, from the circle's runs only (drawing is slow: ~2 s a figure)."""
    pytest.importorskip("matplotlib")
    from closedchain.analysis.comparison.study import Comparison
    from closedchain.interfaces.comparison_plots import comparison_figures

    circle = Comparison([r for r in comparison.results if r.case.path == "circle"])
    figures = comparison_figures(circle, tmp_path)
    assert [name for name, _ in figures] == [
        "errors_line.png",
        "errors_circle.png",
        "errors_figure_eight.png",
        "stability_map.png",
        "mass_robustness.png",
    ]
    assert all((tmp_path / name).stat().st_size > 1000 for name, _ in figures)


def test_compiled_rows_agree_with_the_python_loop():
    """The paper's law on the line, nominal and with a 20 kg object (the compiled step takes
    the plant mass as an input: one library for both): the row of the compiled closed loop
    against the same row from ``simulate``. The compiled loop's arrays agree with the
    reference to ~1e-13 relative (test_compiled.py); a metric is a max, an RMS or a sum of
    them, so it agrees to that order too, relative to the array's scale: rtol 1e-9 leaves
    four orders for 1000 samples of rounding, and atol 1e-12 (m, N, N m) covers the force
    errors, differences of ~1 N forces that are ~1e-4 N themselves. Counts (samples, time
    at the limit) and the status agree exactly. Only the step time differs: it times the
    same Python law in both (at 25 of the run's states in the compiled row). A cell of the
    timing grid with a 2 ms input delay (two whole periods: the compiled step's queue of
    pending commands against simulate's own) agrees as closely: its arrays ~1e-14 relative
    (test_compare_remedies.py)."""
    for case in (
        Case("paper", "line"),
        Case("paper", "line", "mass", plant_mass=20.0),
        Case("paper", "circle", "timing", control_period=1e-3, input_delay=2e-3),
    ):
        assert compiles(case)
        fast, slow = run_case(case), run_case(case, compiled=False)
        assert (fast.metrics["loop"], slow.metrics["loop"]) == ("compiled", "python")
        assert fast.metrics["status"] == slow.metrics["status"]
        for key, value in slow.metrics.items():
            if key in ("loop", "step_time_median_s", "message"):
                continue
            if isinstance(value, float):
                assert math.isclose(fast.metrics[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            elif key == "peak_torque_Nm":
                np.testing.assert_allclose(fast.metrics[key], value, rtol=1e-9)
            elif key != "saturation":
                assert fast.metrics[key] == value, key
        assert fast.metrics["step_time_median_s"] > 0
    # Where the compiled loop does not apply, the Python loop runs: a QP baseline, MuJoCo, a
    # period longer than the path's (also for a remedy).
    for case in (
        Case("optimal_load", "line"),
        Case("paper", "line", plant="mujoco"),
        Case("paper", "circle", "timing", control_period=5e-3),
        Case("integral", "circle", "timing", control_period=5e-3),
    ):
        assert not compiles(case)


# ------------------------------------------------ the tables without a full run
def _made_up(cells, controller="paper", nominal_period=1e-3):
    """A Comparison of made-up metrics on the circle (no simulation: the tables' lookups need
    none): ``cells`` (period, delay) s, each stable by the criterion if its nominal is there;
    the nominal (nominal_period, no delay) is among them only where ``cells`` lists it."""
    from closedchain.analysis.comparison.study import CaseResult, Comparison

    metrics = {"status": "success", "tracking_max_after_0.5s_m": 1e-3, "force_error_max_after_0.5s_N": 0.1}
    results = [
        CaseResult(Case(controller, "circle", "timing", control_period=p, input_delay=d), dict(metrics))
        for p, d in cells
    ]
    return Comparison(results)


def test_stability_names_a_missing_nominal_run_instead_of_showing_unstable():
    """Cells run, the nominal (1 ms, no delay) not: the criterion cannot be judged, so the map
    says which run is missing rather than "unstable" everywhere; cells not run stay a
    ran() matter (no error for them)."""
    from closedchain.errors import ClosedChainError, MissingRunError

    without_nominal = _made_up([(2e-3, 0.0), (1e-3, 2e-3)])
    with pytest.raises(
        MissingRunError, match=r"^no run of 'paper' on the circle at 10 kg, period 1 ms, delay 0"
    ) as error:
        without_nominal.stability("paper")
    assert "nominal" in str(error.value) and "\n" not in str(error.value)
    assert isinstance(error.value, ClosedChainError)  # the CLI's one line, exit status 2
    assert without_nominal.ran("paper").tolist() == [[False, True], [True, False]]  # needs no nominal
    with_nominal = _made_up([(1e-3, 0.0), (2e-3, 0.0), (1e-3, 2e-3)])  # (2 ms, 2 ms) not run
    periods, delays, grid = with_nominal.stability("paper")
    assert (periods, delays) == ([1e-3, 2e-3], [0.0, 2e-3])
    assert grid.tolist() == [[True, True], [True, False]]
    assert with_nominal.ran("paper").tolist() == [[True, True], [True, False]]


def test_largest_stable_matches_1ms_to_rounding_and_names_a_missing_line():
    """The 1 ms row found to rounding (a period read back as 1e-3 (1 + 1e-12), which
    :meth:`find` matches too); a map of custom cells with no zero-delay column or no 1 ms
    row a one-line MissingRunError naming what is missing, not list.index's ValueError;
    nothing run on the circle: (None, None), as before."""
    from closedchain.errors import MissingRunError

    ms = 1e-3 * (1 + 1e-12)
    rounded = _made_up([(ms, 0.0), (2e-3, 0.0), (ms, 2e-3)])
    assert rounded.largest_stable("paper") == (2e-3, 2e-3)  # every cell stable by construction
    assert rounded.largest_stable("lqr") == (None, None)
    custom = _made_up([(2e-3, 1e-3), (5e-3, 1e-3)])  # no nominal: the run it needs, named
    with pytest.raises(
        MissingRunError, match=r"^no run of 'paper' on the circle at 10 kg, period 1 ms, delay 0"
    ):
        custom.largest_stable("paper")
    # the nominal there to rounding in mass (find() matches it; the map's lines hold 10 kg exactly)
    nominal = _made_up([(1e-3, 0.0)]).results[0]
    custom.results.append(
        dataclasses.replace(nominal, case=dataclasses.replace(nominal.case, plant_mass=10 + 1e-11))
    )
    with pytest.raises(
        MissingRunError,
        match=r"^controller 'paper': .* no zero-delay column and no 1 ms row \(periods 2, 5 ms",
    ) as error:
        custom.largest_stable("paper")
    assert "\n" not in str(error.value)
