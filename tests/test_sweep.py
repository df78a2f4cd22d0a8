"""Monte Carlo sweep: [sweep] parsing, per-index sampling, compiled vs reference, Dask vs in-process."""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.metrics import run_metrics
from closedchain.analysis.sweep import (COLUMNS, METRICS, explained_variance, load_sweep,
                                        parse_sweep, run_chunk, run_sweep, sample_run,
                                        sensitivity, summarize)
from closedchain.analysis.sweep_engine import (SUMMARY, _engine, run_one, sweep_step_function,
                                               sweep_summary_step_function)
from closedchain.errors import ConfigError
from closedchain.interfaces.sweep_cli import add_sweep_parser, run_sweep_command
from closedchain.simulation import simulate

SWEEP_LINE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"


def _document(duration: float = 0.2, **sweep) -> dict:
    """sweep_line.toml with a shorter run and the [sweep] entries given (TOML values)."""
    document = tomllib.loads(SWEEP_LINE.read_text())
    document["simulation"]["duration"] = duration
    if sweep:
        document["sweep"] = sweep
    return document


def _same(a: dict, b: dict) -> bool:
    return all(a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k]))
               for k in COLUMNS)


def test_shipped_sweep_file_parses():
    scenario, spec = load_sweep(SWEEP_LINE)
    assert scenario.duration == 1.0 and scenario.nominal_mass == 10.0
    assert spec.object_mass.kind == "uniform" and spec.control_period.kind == "choice"
    assert spec.periods() == (0.001, 0.002)
    assert spec.angle_std.kind == "constant" and spec.angle_std.args[0] > 0
    assert spec.rate_std.kind == "uniform" and spec.rate_std.args[0] > 0


@pytest.mark.parametrize("sweep, fragment", [
    ({"mass": 1.0}, "[sweep] mass: unknown key"),
    ({"object_mass": {"gauss": [1, 2]}}, "[sweep] object_mass"),
    ({"object_mass": {"uniform": [15.0, 5.0]}}, "low <= high"),
    ({"object_mass": {"normal": [10.0, 1.0]}}, "non-positive"),
    ({"object_mass": {"choice": [10.0, -1.0]}}, "positive"),
    ({"initial_position": {"normal": [[0.05], 0.01]}}, "[sweep] initial_position.normal"),
    ({"control_period": {"choice": [0.001, 0.5]}}, "at most the duration"),
    ({"sensor_noise": {"angle_std": -1.0}}, "sensor_noise.angle_std = -1.0"),
    ({"sensor_noise": {"position_std": 1.0}}, "sensor_noise.position_std"),
    ({"sensor_noise": {"rate_std": {"normal": [1e-3, 1e-4]}}}, "can draw a negative"),
    ({"sensor_noise": {"rate_std": {"uniform": [-1e-3, 1e-3]}}}, "non-negative values (rad/s)"),
    ({"sensor_noise": 1e-3}, "expected a table"),
    ({"force_setpoint": {"uniform": [[0.0, 0.0], [1e308, 1e308]]}}, "magnitude 1e-12 to 1e+12"),
    ({"sensor_noise": {"angle_std": 1e308}}, "sensor_noise.angle_std = 1e+308"),
    ({"control_period": {"uniform": [0.001, 5.0]}}, "at most the duration"),
])
def test_bad_sweep_tables_raise_one_line_config_errors(sweep, fragment):
    with pytest.raises(ConfigError) as error:
        parse_sweep(_document(**sweep), source="s.toml")
    assert fragment in str(error.value) and "\n" not in str(error.value)


def test_missing_sweep_table_is_an_error():
    document = _document()
    del document["sweep"]
    with pytest.raises(ConfigError, match=r"\[sweep\] missing"):
        parse_sweep(document)


def test_sampling_depends_only_on_seed_and_index():
    scenario, spec = parse_sweep(_document())
    a, b = sample_run(spec, scenario, 7, 3), sample_run(spec, scenario, 7, 3)
    assert a.object_mass == b.object_mass and np.array_equal(a.noise, b.noise)
    assert sample_run(spec, scenario, 8, 3).object_mass != a.object_mass
    whole = run_chunk(scenario, spec, 7, range(6))
    split = run_chunk(scenario, spec, 7, [3, 4, 5]) + run_chunk(scenario, spec, 7, [0, 1, 2])
    split.sort(key=lambda row: row["run"])
    assert all(_same(x, y) for x, y in zip(whole, split))


@pytest.mark.parametrize("mass", [10.0, 13.0])
def test_compiled_sweep_run_matches_the_reference_simulation(mass):
    """No noise, fixed parameters: the row equals simulate() + run_metrics() of that plant."""
    scenario, spec = parse_sweep(_document(
        duration=0.6, object_mass=mass, initial_position=[0.06, 0.04],
        force_setpoint=[1.2, 1.4], control_period=0.002), source="fixed")
    row = run_sweep(scenario, spec, 1, scheduler="none")[0]
    reference = scenario.with_plant_mass(mass, "ref")
    reference = type(reference)(**{**reference.__dict__, "initial_position": (0.06, 0.04),
                                   "force_setpoint": (1.2, 1.4), "control_period": 0.002})
    plant, controller = reference.build()
    result = simulate(plant, controller, initial_position=(0.06, 0.04), duration=0.6,
                      control_period=0.002)
    metrics = run_metrics(result, reference.trajectory, 0.6)
    assert row["status"] == metrics["status"] == "success" and row["samples"] == 301
    for key in ("tracking_rms_after_0.5s_m", "tracking_max_after_0.5s_m",
                "force_error_max_after_0.1s_N"):
        assert row[key] == pytest.approx(metrics[key], rel=1e-7, abs=1e-12), key
    assert row["peak_torque_Nm"] == pytest.approx(max(metrics["peak_torque_Nm"]), rel=1e-9)


def test_sensor_noise_changes_the_run():
    quiet, _ = parse_sweep(_document(object_mass=12.0), source="q")
    _, noisy_spec = parse_sweep(_document(object_mass=12.0, sensor_noise={"angle_std": 1e-3}))
    _, quiet_spec = parse_sweep(_document(object_mass=12.0))
    a = run_sweep(quiet, quiet_spec, 1, scheduler="none")[0]
    b = run_sweep(quiet, noisy_spec, 1, scheduler="none")[0]
    assert a["force_error_max_after_0.1s_N"] != b["force_error_max_after_0.1s_N"]


@pytest.mark.parametrize("noise", [[2e-3, -1e-3, 0.0, 0.0], [0.0, 0.0, 0.05, -0.03]],
                         ids=["angles", "rates"])
def test_the_step_law_sees_the_noisy_measurement(noise):
    """The compiled step's u against the numpy controller evaluated at the measured state
    x + [noise on theta_L (2), on theta_L_dot (2), 0 (4)] (same law, two implementations:
    1e-9 relative, the issue's bar); and the noise changes u (so it is not dropped)."""
    scenario, spec = parse_sweep(_document())
    engine = _engine(scenario)
    step = sweep_step_function(engine.plant, engine.controller, 0.001)
    references, _ = engine.table(0.001, 201)
    k = 40
    x = engine.initial_state(10.0, np.array([0.05, 0.05]), np.array(scenario.force_setpoint))
    x[2:4] = [0.4, -0.3]
    force = np.array([*scenario.force_setpoint, 0.0, 0.0])
    u = np.ravel(step(x, references[k], force, [10.0, *noise])[1])
    measured = x + np.concatenate([noise, np.zeros(4)])
    expected = engine.controller.evaluate(k * 0.001, measured).u
    np.testing.assert_allclose(u, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    quiet = np.ravel(step(x, references[k], force, [10.0, 0.0, 0.0, 0.0, 0.0])[1])
    assert np.abs(u - quiet).max() > 1e-3 * np.abs(quiet).max()


def test_noise_stds_are_drawn_per_run_and_recorded():
    """Each run draws its stds once; the noise it adds has that std (2002 draws per column
    pair: std of the sample std ~1.6 %, so 10 % is over 6 sigma)."""
    scenario, spec = parse_sweep(_document(duration=1.0, control_period=0.001, sensor_noise={
        "angle_std": {"choice": [0.0, 1e-4]}, "rate_std": {"uniform": [1e-3, 2e-3]}}))
    drawn = [sample_run(spec, scenario, 4, i) for i in range(12)]
    assert {p.angle_std for p in drawn} == {0.0, 1e-4}
    for params in drawn:
        assert 1e-3 <= params.rate_std <= 2e-3
        assert np.std(params.noise[:, 2:4]) == pytest.approx(params.rate_std, rel=0.1)
        assert np.std(params.noise[:, 0:2]) == pytest.approx(params.angle_std, rel=0.1, abs=0)
    row = run_one(scenario, spec, 4, 3)
    assert row["angle_noise_std_rad"] == drawn[3].angle_std
    assert row["rate_noise_std_rad_s"] == drawn[3].rate_std


def _metrics_agree(a: dict, b: dict) -> None:
    """Summary rollout (sums in C, in sample order) vs numpy metrics (pairwise sums): the
    same values up to summation order, ~1e-15 relative measured; 1e-9 is the issue's bar."""
    assert (a["status"], a["samples"], a["message"]) == (b["status"], b["samples"], b["message"])
    for key in METRICS:
        if math.isnan(b[key]):
            assert math.isnan(a[key]), key
        else:
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=0), key


def test_summary_rollout_gives_the_full_rollout_rows():
    """The shipped distributions (mass, start, set-point, 1 or 2 ms, noise), 16 runs."""
    scenario, spec = parse_sweep(_document(duration=0.6, sensor_noise={
        "angle_std": 1e-4, "rate_std": {"uniform": [5e-4, 2e-3]}}))
    for index in range(16):
        _metrics_agree(run_one(scenario, spec, 1, index),
                       run_one(scenario, spec, 1, index, full_outputs=True))


def test_a_run_failing_midway_is_flagged_and_checked_in_full():
    """A line leaving the workspace: the summary flags it, the full rollout and the reference
    checks find the failure (the plant leaves the closure at t = 0.791 s, before the
    desired point leaves the left arm's reach at 2 m)."""
    document = _document(duration=1.0, object_mass=10.0, control_period=0.001)
    document["trajectory"]["end"] = [2.5, 0.1]
    scenario, spec = parse_sweep(document)
    row = run_one(scenario, spec, 0, 0)
    _metrics_agree(row, run_one(scenario, spec, 0, 0, full_outputs=True))
    assert row["status"] == "failed" and "left the closure" in row["message"]
    assert 0.5 < row["failure_time_s"] < 1.0
    params = sample_run(spec, scenario, 0, 0)
    engine = _engine(scenario)
    references, windows = engine.table(params.control_period, params.samples)
    x0 = engine.initial_state(params.object_mass, params.initial_position, params.force_setpoint)
    forces = np.zeros((params.samples, 4))
    forces[:, 0:2] = params.force_setpoint
    p = np.column_stack([np.full(params.samples, params.object_mass), params.noise])
    acc0 = np.concatenate([x0, [0.0, 0.0, 0.0, 0.0, math.inf]])
    final = np.ravel(engine.summary(params.control_period, params.samples)(
        acc0, references, forces, p, windows))
    assert final[8 + SUMMARY.index("first_flagged_sample")] <= row["samples"]


def test_summary_step_accumulates_the_metrics_and_flags():
    """One summary step against one full step at a start state: the accumulators follow
    the definitions (numpy on the full step's outputs); a NaN state and a desired point
    beyond the left arm's reach each set the first flagged sample to k."""
    scenario, spec = parse_sweep(_document())
    engine = _engine(scenario)
    plant, controller = engine.plant, engine.controller
    full = sweep_step_function(plant, controller, 0.001)
    summary = sweep_summary_step_function(plant, controller, 0.001)
    x = engine.initial_state(11.0, np.array([0.06, 0.05]), np.array([1.0, 1.5]))
    x[2:4] = [0.3, -0.2]                                     # moving, so errors are non-zero
    reference = np.array([0.1, 0.1, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    force, p = np.array([1.0, 1.5, 0.0, 0.0]), np.array([11.0, 1e-4, -1e-4, 1e-3, 0.0])
    x_next, u, cond, observed = (np.asarray(v).ravel() for v in full(x, reference, force, p))
    tracking = np.linalg.norm(observed[4:6] - reference[0:2])
    force_error = np.linalg.norm(observed[8:10] - observed[10:12] - force[0:2])
    before = np.array([2e-6, 1e-3, 0.5, 100.0, math.inf])
    after = np.asarray(summary(np.concatenate([x, before]), reference, force, p,
                               [7.0, 1.0, 1.0])).ravel()
    np.testing.assert_allclose(after[0:8], x_next, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(after[8:12], [2e-6 + tracking**2, max(1e-3, tracking),
                                             max(0.5, force_error), 100.0], rtol=1e-12)
    assert after[12] == math.inf
    outside = np.asarray(summary(np.concatenate([x, before]), reference, force, p,
                                 [7.0, 0.0, 0.0])).ravel()
    np.testing.assert_array_equal(outside[8:11], before[0:3])    # outside both windows
    for bad_x, bad_reference in ((np.where(np.arange(8) == 2, np.nan, x), reference),
                                 (x, np.concatenate([[3.0, 0.0], reference[2:]]))):
        flagged = np.asarray(summary(np.concatenate([bad_x, before]), bad_reference, force, p,
                                     [7.0, 1.0, 1.0])).ravel()
        assert flagged[12] == 7.0


def test_explained_variance_sees_dependences_a_correlation_misses():
    """S1 = Var(E[y|x]) / Var(y) on known cases (x ~ U, n = 5000, 20 quantile bins):
    * y = |x - 10|, x ~ U(5, 15): no correlation, but y is a function of x; the only loss
      is the spread inside a bin, (0.5^2 / 12) / (25 / 12) = 1 %, so S1 ~ 0.99;
    * y = x + N(0, 0.2^2), x ~ U(0, 1): S1 = (1/12) / (1/12 + 0.04) = 0.676 (+ the
      floor 0.004, - the 0.2 % bin loss); the sampling spread is ~0.01, so +/- 0.03;
    * y independent of x: S1 ~ floor = 19/4999 (spread ~0.0012), below 3 floors;
    * two-valued x with y set by it: exactly 1."""
    rng = np.random.default_rng(3)
    x = rng.uniform(5.0, 15.0, 5000)
    v_shape, floor = explained_variance(x, np.abs(x - 10.0))
    assert abs(np.corrcoef(x, np.abs(x - 10.0))[0, 1]) < 0.05 and v_shape > 0.98
    assert floor == pytest.approx(19 / 4999)
    u = rng.uniform(0.0, 1.0, 5000)
    assert explained_variance(u, u + rng.normal(0.0, 0.2, 5000))[0] == pytest.approx(0.676,
                                                                                       abs=0.03)
    independent, floor = explained_variance(x, rng.normal(size=5000))
    assert independent < 3 * floor
    period = rng.choice([0.001, 0.002], 5000)
    assert explained_variance(period, np.where(period > 0.0015, 3.0, 1.0))[0] == pytest.approx(
        1.0, rel=1e-12)


def test_sensitivity_leaves_out_constant_parameters_and_metrics():
    rows = [{"status": "success", **{p: 1.0 for p in COLUMNS if p.endswith(("_m", "_N", "_s",
                                                                            "_kg", "_rad"))}}
            for _ in range(200)]
    rng = np.random.default_rng(0)
    for row in rows:
        row["object_mass_kg"] = rng.uniform(5.0, 15.0)
        row["tracking_rms_after_0.5s_m"] = abs(row["object_mass_kg"] - 10.0)
        row["peak_torque_Nm"] = 150.0
    table = sensitivity(rows + [{"status": "failed", "object_mass_kg": 99.0}])
    assert list(table) == ["object_mass_kg"]
    assert table["object_mass_kg"]["tracking_rms_after_0.5s_m"] > 0.9
    assert table["object_mass_kg"]["peak_torque_Nm"] is None


def test_noise_that_breaks_the_closure_fails_runs_not_the_sweep():
    """1 rad of angle noise: the measured left-arm angles soon admit no closure, Phi is
    not finite; each run must end as a failed row naming the singular Phi (numpy's SVD
    of a NaN matrix raised LinAlgError out of run_one before)."""
    scenario, spec = parse_sweep(_document(sensor_noise={"angle_std": 1.0}))
    rows = run_sweep(scenario, spec, 4, seed=11, scheduler="none")
    assert [row["status"] for row in rows] == ["failed"] * 4
    assert all("Phi is singular" in row["message"] for row in rows)


def test_nan_flags_survive_fast_math(tmp_path):
    """The summary's NaN test is a comparison in C: built with -ffast-math, which lets the
    compiler assume no NaN, it must still flag a NaN state (the build appends
    -fno-finite-math-only after the user's flags)."""
    from closedchain.control.compiled import build_library
    scenario, _ = parse_sweep(_document())
    engine = _engine(scenario)
    step = sweep_summary_step_function(engine.plant, engine.controller, 0.001)
    library = build_library([step], backend="c", flags=("-O2", "-ffast-math"),
                            directory=tmp_path)
    x = engine.initial_state(10.0, np.array([0.05, 0.05]), np.array([1.0, 1.5]))
    x[5] = np.nan
    reference = np.array([0.1, 0.1, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    after = np.ravel(library.fast["summary_step"](
        np.concatenate([x, [0.0, 0.0, 0.0, 0.0, math.inf]]), reference,
        np.array([1.0, 1.5, 0.0, 0.0]), np.array([10.0, 0.0, 0.0, 0.0, 0.0]),
        np.array([5.0, 1.0, 1.0])))
    assert after[12] == 5.0


def test_failing_runs_are_rows_and_listed():
    scenario, spec = parse_sweep(_document(initial_position={"choice": [[0.05, 0.05],
                                                                        [5.0, 5.0]]}))
    rows = run_sweep(scenario, spec, 8, seed=2, scheduler="none")
    summary = summarize(rows)
    failed = [row["run"] for row in rows if row["status"] == "failed"]
    assert failed and summary["failing_runs"] == failed
    assert all(rows[i]["message"].startswith("start:") for i in failed)
    assert summary["failure_rate"] == len(failed) / 8


def test_local_dask_cluster_gives_the_in_process_rows():
    pytest.importorskip("distributed")
    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    here = run_sweep(scenario, spec, 20, seed=11, scheduler="none", chunk_size=5)
    dask = run_sweep(scenario, spec, 20, seed=11, scheduler="local", workers=2, chunk_size=3)
    assert [row["run"] for row in dask] == list(range(20))
    assert all(_same(a, b) for a, b in zip(here, dask))


def test_existing_scheduler_address_gives_the_in_process_rows():
    distributed = pytest.importorskip("distributed")
    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    here = run_sweep(scenario, spec, 8, seed=5, scheduler="none")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(scenario, spec, 8, seed=5, scheduler=cluster.scheduler_address,
                           chunk_size=2)
        assert len(cluster.scheduler.workers) == 2     # the sweep left the cluster running
    assert [row["run"] for row in remote] == list(range(8))
    assert all(_same(a, b) for a, b in zip(here, remote))


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep", *argv])


def test_command_writes_table_summary_figure_and_report(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SWEEP_LINE.read_text().replace("duration = 1.0\ncontrol", "duration = 0.2\ncontrol"))
    out = tmp_path / "out"
    assert run_sweep_command(_args(str(config), "--n", "6", "--out", str(out), "--seed", "3",
                                   "--scheduler", "none", "--quiet")) == 0
    with open(out / "sweep.csv") as handle:
        assert handle.readline().strip() == ",".join(COLUMNS)
        assert len(handle.readlines()) == 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["failure_rate"] == 0.0 and summary["seed"] == 3
    assert (out / "figures" / "sweep.png").stat().st_size > 1000
    assert (out / "figures" / "sensitivity.png").stat().st_size > 1000
    assert set(summary["sensitivity_over_successful_runs"]) >= {"object_mass_kg"}
    assert "Failure rate" in (out / "sweep.md").read_text()


def test_parquet_table_holds_the_rows_with_nulls_and_units(tmp_path):
    """--table parquet: the same rows as the in-process sweep, typed; a failed run's
    missing metrics are null (not NaN); each field carries its COLUMNS description."""
    pq = pytest.importorskip("pyarrow.parquet")
    config = tmp_path / "short.toml"
    text = SWEEP_LINE.read_text().replace("duration = 1.0\ncontrol", "duration = 0.2\ncontrol")
    config.write_text(text.replace("initial_position = {normal = [[0.05, 0.05], 0.01]}",
                                   "initial_position = {choice = [[0.05, 0.05], [5.0, 5.0]]}"))
    out = tmp_path / "out"
    status = run_sweep_command(_args(str(config), "--n", "8", "--out", str(out), "--seed", "2",
                                     "--scheduler", "none", "--quiet", "--table", "parquet"))
    table = pq.read_table(out / "sweep.parquet")
    assert not (out / "sweep.csv").exists() and table.column_names == list(COLUMNS)
    assert str(table.schema.field("run").type) == "int64"
    assert table.schema.field("object_mass_kg").metadata[b"description"] == \
        COLUMNS["object_mass_kg"].encode()
    scenario, spec = load_sweep(config)
    expected = run_sweep(scenario, spec, 8, seed=2, scheduler="none")
    got = table.to_pylist()
    failed = [row["run"] for row in expected if row["status"] == "failed"]
    assert failed and status == 1 and len(got) == 8
    for a, b in zip(got, expected):
        for key in COLUMNS:
            if isinstance(b[key], float) and math.isnan(b[key]):
                assert a[key] is None, key
            else:
                assert a[key] == b[key], key


def test_parquet_without_pyarrow_is_refused_before_the_sweep(tmp_path, monkeypatch):
    import sys
    from closedchain.errors import MissingDependencyError
    monkeypatch.setitem(sys.modules, "pyarrow", None)          # import pyarrow -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'closedchain\[parquet\]'"):
        run_sweep_command(_args(str(SWEEP_LINE), "--n", "3", "--out", str(tmp_path / "o"),
                                "--table", "parquet", "--scheduler", "none", "--quiet"))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, fragment", [
    (["--n", "0"], "--n 0"),
    (["--n", "3", "--workers", "0"], "--workers 0"),
])
def test_command_bad_arguments_raise_config_error(tmp_path, argv, fragment):
    with pytest.raises(ConfigError, match=fragment):
        run_sweep_command(_args(str(SWEEP_LINE), "--out", str(tmp_path / "o"), *argv))
    assert not (tmp_path / "o").exists()
