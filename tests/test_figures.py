"""Figures that tell the truth (issue 12): full ranges, the errors the claims rest on,
labelled poses, no last-sample artefact, failed runs marked, the file's name as title.

Assertions are on the matplotlib objects the figure functions return, against the
run's own data (what the figure must show) or analytic values of the scenario."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest
from matplotlib.figure import Figure

import closedchain.interfaces.plots as plots
from closedchain import Line
from closedchain.analysis.config import load_scenario
from closedchain.analysis.metrics import POSITION_TOLERANCE
from closedchain.analysis.scenario import run_scenario
from closedchain.interfaces.animate import animate_run, run_status
from closedchain.interfaces.cli import main
from closedchain.interfaces.output import write_run
from closedchain.simulation.limits import RunLimits

PAPER_LINE = resources.files("closedchain") / "scenarios" / "paper_line.toml"
#: A 0.3 m line in 0.3 s (constant profile: 1 m/s), run for exactly its duration, so that
#: the last sample is the instant the desired velocity jumps back to rest.
T, SPEED = 0.3, 1.0


@pytest.fixture(scope="module")
def runs():
    """(the short line from the paper's start, the same run failing by divergence_force:
    a 20 N limit, crossed during the ~100 N saturation transient of the paper's start)."""
    scenario = dataclasses.replace(
        load_scenario(PAPER_LINE), duration=T, trajectory=Line((0.1, 0.1), (0.1 + SPEED * T, 0.1), T)
    )
    failing = dataclasses.replace(scenario, limits=RunLimits(force_after_s=0.0, divergence_factor_force=20.0))
    return run_scenario(scenario), run_scenario(failing)


def _labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]


def test_force_figure_shows_the_transient_and_a_labelled_zoom(runs, tmp_path):
    """The paper's start saturates the torques: the internal forces swing by tens of
    newtons in the first 0.05 s (the report: about 100 N). The full-range panel's limits
    contain every sample; the zoom panel is the paper's window, set-points (1, 1.5) N
    -/+ (spread 0.5 + 1) N = -0.5 to 3 N, and says it is a zoom."""
    run = runs[0]
    forces = run.result.interaction_force
    assert np.abs(forces).max() > 10.0  # the transient is there to be shown
    fig = plots.force_figure(run, tmp_path, "forces.png", "Fig. 9: test")
    full, zoom = fig.axes[:2]
    low, high = full.get_ylim()
    assert low <= forces.min() and high >= forces.max()
    assert zoom.get_ylim() == pytest.approx((-0.5, 3.0), abs=1e-12)
    assert "zoom" in zoom.get_title() and "zoom" in zoom.get_ylabel()
    assert "full range" in full.get_title()
    assert (tmp_path / "forces.png").stat().st_size > 10_000


def test_error_figure_has_the_1_mm_line_on_log_axes(runs, tmp_path):
    run = runs[0]
    fig = plots.error_figure(run, tmp_path, "errors.png", "Paper's line: errors")
    track, force = fig.axes[:2]
    assert track.get_yscale() == "log" and force.get_yscale() == "log"
    millimetre = [line for line in track.get_lines() if line.get_label() == "1 mm"]
    assert len(millimetre) == 1
    np.testing.assert_allclose(millimetre[0].get_ydata(), POSITION_TOLERANCE)
    assert POSITION_TOLERANCE == 1e-3
    error = [line for line in track.get_lines() if line.get_label().startswith("|p - p_d|")][0]
    np.testing.assert_allclose(error.get_ydata(), np.maximum(run.result.position_error, 1e-12))
    assert fig._suptitle.get_text() == "Paper's line: errors"
    assert (tmp_path / "errors.png").stat().st_size > 10_000


def test_path_figure_labels_its_poses_and_tells_desired_from_actual(runs):
    run = runs[0]
    ax = Figure().add_subplot()
    plots.plot_path(ax, run)
    texts = [text.get_text() for text in ax.texts]
    assert "linkage at t = 0" in texts and f"linkage at t = {T:g} s" in texts
    lines = {line.get_label(): line for line in ax.get_lines()}
    desired, actual = lines["desired p_d(t)"], lines["actual p(t)"]
    assert (desired.get_color(), desired.get_linewidth()) != (actual.get_color(), actual.get_linewidth())
    marks = lines["p_d(t) every 0.05 s"]  # round times: 0, 0.05, ..., 0.3 s
    np.testing.assert_allclose(marks.get_xdata(), 0.1 + SPEED * np.arange(7) * 0.05, atol=1e-9)


def test_desired_velocity_does_not_drop_at_the_last_sample(runs):
    """The run ends at the instant the line stops: the last sample's desired velocity is
    rest (the value after the jump, for [t_N, t_N + h), outside the run). The held steps
    carry the line's speed 0.3 m / 0.3 s = 1 m/s to the end."""
    run = runs[0]
    assert run.result.velocity_desired[-1, 0] == 0.0
    ax = Figure().add_subplot()
    plots.plot_velocity(ax, run, 0)
    desired = [line for line in ax.get_lines() if line.get_label() == "desired"][0]
    assert desired.get_drawstyle() == "steps-post"
    assert desired.get_xdata()[-1] == pytest.approx(T)
    assert desired.get_ydata()[-1] == pytest.approx(SPEED, rel=1e-12)


def test_a_failed_run_is_marked_on_the_overview_and_in_the_gif(runs, tmp_path):
    failed = runs[1]
    assert failed.result.status == "failed" and failed.result.failure.criterion.value == "divergence_force"
    fig = plots.run_overview(failed, tmp_path / "overview.png", "failing.toml")
    title = fig._suptitle
    assert title.get_text().startswith("failing.toml - FAILED") and title.get_color() != "black"
    when = failed.result.failure.time_s
    for ax in fig.axes[1:]:  # every time axis: a line at the failure
        marks = [line for line in ax.get_lines() if line.get_label().startswith("FAILED at")]
        assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(when)
    assert any(label.startswith("FAILED") for label in _labels(fig.axes[0]))
    folder = tmp_path / "run"
    write_run(folder, failed)
    assert run_status(folder) == f"FAILED at t = {when:.4g} s (divergence_force)"
    assert animate_run(folder, tmp_path / "run.gif", fps=10, speed=0.01) >= 1
    assert (tmp_path / "run.gif").stat().st_size > 1_000


def test_the_overview_title_is_the_scenario_file_name(runs, tmp_path, monkeypatch):
    """A copy of the paper's line keeps its `name = "line"` key; `simulate` titles the
    overview with the file's name (the run itself replaced by the fixture's: only the
    title is under test here, the drawing above)."""
    import closedchain.analysis.scenario as scenario_module

    titles = []
    monkeypatch.setattr(scenario_module, "run_scenario", lambda *args, **kwargs: runs[0])
    monkeypatch.setattr(plots, "run_overview", lambda run, path, title: titles.append(title))
    config = tmp_path / "my_copy.toml"
    config.write_text(PAPER_LINE.read_text())
    assert 'name = "line"' in config.read_text()
    assert main(["simulate", str(config), "--out", str(tmp_path / "out"), "--quiet"]) in (0, 3)
    assert titles == ["my_copy.toml"]


def test_force_arrows_are_shortened_to_stay_in_the_frame():
    """Issue 12: arrows left the axes of the GIF. The factor that shortens an arrow keeps
    its tip on the box (checked for arrows leaving each side, and one already inside)."""
    from closedchain.interfaces.animate import _inside_factor

    low, high = np.array([-1.0, 0.0]), np.array([2.0, 2.0])
    rng = np.random.default_rng(5)
    for _ in range(200):
        point = rng.uniform(low, high)
        vector = rng.normal(size=2) * 3.0
        f = _inside_factor(point, vector, low, high)
        tip = point + f * vector
        assert 0.0 <= f <= 1.0
        assert np.all(tip >= low - 1e-12) and np.all(tip <= high + 1e-12)
        if np.all(point + vector >= low) and np.all(point + vector <= high):
            assert f == 1.0
        else:  # on the edge: the longest arrow in that direction that fits
            assert np.isclose(tip, low).any() or np.isclose(tip, high).any()
