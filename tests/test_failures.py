"""One definition of a failed run, applied alike by every plant (issue 13, "A failed motion
is a failure"): the run that MuJoCo used to call a success, the 30 kg circle lost for the
right reason, out of tolerance (exit 3) against failed (exit 1), settable limits, and each
criterion of closedchain.simulation.limits on its own."""

from __future__ import annotations

import csv
import json
from importlib import resources

import numpy as np
import pytest

from closedchain import FiveBar
from closedchain.errors import ParameterError, SingularConfigurationError, UnreachableError
from closedchain.interfaces.cli import main
from closedchain.model.closure import Chart
from closedchain.simulation import Criterion, RunLimits

CIRCLE = (resources.files("closedchain") / "scenarios" / "paper_circle.toml").read_text()


def _file(tmp_path, text, name="run.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _metrics(folder):
    return json.loads((folder / "metrics.json").read_text())


@pytest.mark.parametrize("plant", ["reduced", "mujoco", "pinocchio"])
def test_the_run_mujoco_called_a_success_fails_on_every_plant(tmp_path, plant):
    """The issue's case: the circle with radius 0.36 m, a 30 kg plant and start (0.9, 1.55).
    It used to end "success" with exit 0 on MuJoCo (final error 0.997 m, 20 kN of force
    error) while the other plants failed. Now every plant fails it by the same criterion at
    the same time: the internal-force error passes its divergence limit (1 kN) at 0.305 s
    (measured 0.305 / 0.306 / 0.306 s; the engines' 1 g links shift it by a sample)."""
    pytest.importorskip(plant) if plant != "reduced" else None
    text = (
        CIRCLE.replace("radius = 0.25", "radius = 0.36")
        .replace("object_mass = 10.0", "object_mass = 30.0")
        .replace("initial_position = [0.8, 1.55]", "initial_position = [0.9, 1.55]")
        .replace("duration = 2.0\ncontrol", "duration = 0.5\ncontrol")
    )
    out = tmp_path / "out"
    assert main(["simulate", str(_file(tmp_path, text)), "--out", str(out), "--quiet", "--plant", plant]) == 1
    metrics = _metrics(out)
    assert metrics["status"] == "failed"
    assert metrics["failure"]["criterion"] == "divergence_force"
    assert metrics["failure"]["time_s"] == pytest.approx(0.305, abs=2.5e-3)
    assert metrics["failure"]["value"] > metrics["failure"]["limit"] == 1000.0


def test_the_30kg_circle_is_lost_for_the_right_reason(tmp_path):
    """The reproduction's mass study: at 30 kg (+200 %) the torque limit is hit again and again
    and the circle is lost; that is a failure by divergence of the tracking error (> 0.1 m
    after 0.5 s), not a singular configuration."""
    out = tmp_path / "out"
    text = CIRCLE.replace("object_mass = 10.0", "object_mass = 30.0")
    assert main(["simulate", str(_file(tmp_path, text)), "--out", str(out), "--quiet"]) == 1
    failure = _metrics(out)["failure"]
    assert failure["criterion"] == "divergence_tracking" and failure["time_s"] > 0.5
    assert failure["value"] > 0.1 and failure["limit"] == pytest.approx(0.1)


def test_out_of_tolerance_is_exit_3_and_the_limits_are_settable(tmp_path, capsys):
    """At 20 kg (+100 %) the circle completes with a 22 mm offset: out of its 5 mm tolerance,
    exit 3, everything written; a scenario that allows 50 mm and 50 N (the mass error also
    leaves 22 N of internal-force error at 0.1 s) calls the same run a success."""
    text = CIRCLE.replace("object_mass = 10.0", "object_mass = 20.0")
    out = tmp_path / "out"
    assert main(["simulate", str(_file(tmp_path, text)), "--out", str(out), "--quiet"]) == 3
    assert "error: out of tolerance: tracking error 0.0219 m" in capsys.readouterr().err
    metrics = _metrics(out)
    assert metrics["status"] == "out_of_tolerance"
    assert metrics["failure"]["criterion"] == "tolerance_tracking"
    assert metrics["settle_time_position_s"] is None and metrics["samples"] == 2001
    loose = text + "\n[limits]\ntracking_tolerance_m = 0.05\nforce_tolerance_N = 50.0\n"
    out = tmp_path / "loose"
    assert main(["simulate", str(_file(tmp_path, loose, "loose.toml")), "--out", str(out), "--quiet"]) == 0
    assert _metrics(out)["status"] == "success" and _metrics(out)["failure"] is None


def test_a_flipped_elbow_is_an_assembly_mode_change():
    """The five-bar's right arm assembled with the other elbow sign (the same object
    position reached the other way) is a change of assembly mode for the mechanism that
    says +1: its branch angle's sine has the opposite sign."""
    mechanism = FiveBar().mechanism()
    other = FiveBar(elbow_signs=(-1, -1)).mechanism()
    q, _ = Chart(other).configuration(np.array([1.5, -0.9]))
    limits = RunLimits()
    failure = limits.sample_failure(mechanism, 0.2, np.array(q), 0.0, 0.0, 0.0)
    assert failure.criterion is Criterion.ASSEMBLY_MODE and failure.time_s == 0.2
    assert failure.detail == "arm right: elbow +1"
    assert "assembly mode changed: arm right: elbow +1 flipped" in limits.message(failure)
    q, _ = Chart(mechanism).configuration(np.array([1.5, -0.9]))
    assert limits.sample_failure(mechanism, 0.2, np.array(q), 0.0, 0.0, 0.0) is None


def test_each_limit_and_its_window():
    mechanism = FiveBar().mechanism()
    q, _ = Chart(mechanism).configuration(np.array([1.5, -0.9]))
    q = np.array(q)
    limits = RunLimits(
        tracking_tolerance_m=1e-3,
        force_tolerance_N=2.0,
        closure_limit_m=1e-5,
        divergence_factor_tracking=10.0,
        divergence_factor_force=50.0,
    )
    check = limits.sample_failure
    assert check(mechanism, 0.1, q, 2e-5, 0.0, 0.0).criterion is Criterion.CLOSURE_ERROR
    assert check(mechanism, 0.1, q, 0.0, 0.05, 0.0) is None  # before 0.5 s
    found = check(mechanism, 0.6, q, 0.0, 0.0101, 0.0)
    assert found.criterion is Criterion.DIVERGENCE_TRACKING and found.limit == pytest.approx(0.01)
    assert check(mechanism, 0.05, q, 0.0, 0.0, 1e4) is None  # before 0.1 s
    assert check(mechanism, 0.2, q, 0.0, 0.0, 100.5).criterion is Criterion.DIVERGENCE_FORCE
    time = np.linspace(0.0, 1.0, 11)
    tracking = np.where(time >= 0.5, 2e-3, 0.5)  # the transient: free
    miss = limits.tolerance_miss(time, tracking, np.zeros(11), np.zeros(11))
    assert miss.criterion is Criterion.TOLERANCE_TRACKING and miss.value == 2e-3
    assert limits.tolerance_miss(time, np.full(11, 5e-4), np.zeros(11), np.zeros(11)) is None
    assert Criterion.of_error(SingularConfigurationError("x")) is Criterion.SINGULAR
    assert Criterion.of_error(UnreachableError("x")) is Criterion.CLOSURE_LOST
    assert Criterion.of_error(FloatingPointError("x")) is Criterion.NON_FINITE
    with pytest.raises(ParameterError, match="force_tolerance_N = -1"):
        RunLimits(force_tolerance_N=-1)


def test_a_bad_limits_table_gets_one_line(tmp_path, capsys):
    text = CIRCLE + "\n[limits]\nclosure_limit_m = 0.0\n"
    assert main(["simulate", str(_file(tmp_path, text)), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "[limits] closure_limit_m = 0.0: expected a positive number (m)" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "o").exists()


def test_the_unstable_sweep_counts_its_unstable_runs_as_failed(tmp_path):
    """The issue's sweep: control_period = {choice = [0.001, 0.01]} used to report "0
    failed" while its 10 ms runs had ~1500 N of force error. Why they are unstable, from
    the law alone: the force channel is t' = t_d' + k_F (t_d - t) (gain k_F = 300 1/s,
    the force integrators cancel the rest), sampled with hold: e_(k+1) = (1 - k_F h) e_k,
    a factor 0.7 at h = 1 ms and -2 at h = 10 ms (unstable: |e| doubles every sample,
    past the 1 kN divergence limit within ~10 samples). So every 10 ms run fails by
    divergence_force, every 1 ms run completes, and the summary counts the two kinds
    apart, per criterion."""
    text = (resources.files("closedchain") / "scenarios" / "sweep_line.toml").read_text()
    text = text.replace(
        "control_period = {choice = [0.001, 0.002]}", "control_period = {choice = [0.001, 0.01]}"
    )
    out = tmp_path / "out"
    assert (
        main(
            [
                "sweep",
                str(_file(tmp_path, text)),
                "--n",
                "12",
                "--out",
                str(out),
                "--scheduler",
                "none",
                "--quiet",
            ]
        )
        == 1
    )
    summary = json.loads((out / "summary.json").read_text())
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    slow = [row for row in rows if float(row["control_period_s"]) == 0.01]
    fast = [row for row in rows if float(row["control_period_s"]) == 0.001]
    assert slow and fast and len(slow) + len(fast) == 12
    assert all(row["status"] == "failed" and row["criterion"] == "divergence_force" for row in slow)
    assert all(row["status"] in ("success", "out_of_tolerance") for row in fast)
    missed = [row for row in fast if row["status"] == "out_of_tolerance"]
    assert summary["failures"] == len(slow) and summary["failure_rate"] == len(slow) / 12
    assert summary["failing_runs"] == [int(row["run"]) for row in slow]
    assert summary["failures_by_criterion"] == {"divergence_force": len(slow)}
    assert summary["out_of_tolerance"] == len(missed)
    assert summary["out_of_tolerance_runs"] == [int(row["run"]) for row in missed]
    assert all(row["criterion"].startswith("tolerance_") for row in missed)
