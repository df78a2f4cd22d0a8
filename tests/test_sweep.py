"""Monte Carlo sweep: [sweep] parsing, per-index sampling, compiled vs reference, Dask vs
in-process, the command and its tables.

The compiled libraries are built as in test_compiled.py (``-O0`` and a fresh cache unless
the environment chooses): one summary rollout per scenario serves every period, mass and
duration, and the full rollout is the compiled loop's own library.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tomllib
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.metrics import run_metrics
from closedchain.analysis.sweep import (
    METRICS,
    Distribution,
    columns,
    explained_variance,
    load_sweep,
    noise_threshold,
    parameter_columns,
    parse_sweep,
    run_chunk,
    run_sweep,
    sample_run,
    sensitivity,
    summarize,
    warm_sweep,
)
from closedchain.analysis.sweep_engine import SUMMARY, _engine, run_one, summary_step_function
from closedchain.analysis.sweep_summary import initial_accumulator
from closedchain.control.compiled import build_library
from closedchain.errors import ConfigError
from closedchain.interfaces.sweep_cli import add_sweep_parser, run_sweep_command
from closedchain.simulation import simulate
from closedchain.simulation.compiled_step import step_function

SCENARIOS = resources.files("closedchain") / "scenarios"
SWEEP_LINE = SCENARIOS / "sweep_line.toml"
#: Summary rollout (sums in C, in sample order) vs numpy metrics of the full rollout
#: (pairwise sums; its step compiled apart, so its roundings differ slightly): measured
#: ~1e-12 relative (the force error is a difference of ~100 N wrenches); 1e-9 is the
#: issue's bar, far below what a wrong window or a missed sample gives (1e-3 or more).
RTOL_METRICS = 1e-9


from _compile_env import compile_settings  # noqa: E402,F401  (autouse: -O0, shared cache)


def _document(duration: float = 0.2, source=SWEEP_LINE, **sweep) -> dict:
    """A sweep file with a shorter run and the [sweep] entries given (TOML values)."""
    document = tomllib.loads(source.read_text())
    document["simulation"]["duration"] = duration
    if sweep:
        document["sweep"] = sweep
    return document


def _box_document(duration: float = 0.2, **sweep) -> dict:
    """dual_arm_box.toml (a rigid box held by two 3-R arms) with a [sweep] table."""
    return _document(duration, SCENARIOS / "dual_arm_box.toml", **sweep)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def test_shipped_sweep_file_parses():
    scenario, spec = load_sweep(SWEEP_LINE)
    assert scenario.duration == 1.0 and scenario.nominal_mass == 10.0
    assert spec.object_mass.kind == "uniform" and spec.control_period.kind == "choice"
    assert spec.periods() == (0.001, 0.002)
    assert spec.angle_std.kind == "constant" and spec.angle_std.args[0] > 0
    assert spec.rate_std.kind == "uniform" and spec.rate_std.args[0] > 0


def test_columns_follow_the_scenario():
    """The five-bar's two position and two force coordinates; the box's pose angle and its
    three internal coordinates (virtual-linkage tension and two moments)."""
    line, _ = load_sweep(SWEEP_LINE)
    box, _ = parse_sweep(_box_document(object_mass=2.0))
    assert parameter_columns(line) == (
        "object_mass_kg",
        "initial_x_m",
        "initial_y_m",
        "force_setpoint_FIx_N",
        "force_setpoint_FIy_N",
        "control_period_s",
        "input_delay_s",
        "angle_noise_std_rad",
        "rate_noise_std_rad_s",
    )
    names = parameter_columns(box)
    assert names[1:5] == ("object_inertia_kg_m2", "initial_x_m", "initial_y_m", "initial_angle_rad")
    assert len([n for n in names if n.startswith("force_setpoint_")]) == 3
    for scenario in (line, box):
        table = columns(scenario)
        assert list(table)[:2] == ["run", "status"] and list(table)[-1] == "message"
        assert set(parameter_columns(scenario)) | set(METRICS) <= set(table)


@pytest.mark.parametrize(
    "sweep, fragment",
    [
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
    ],
)
def test_bad_sweep_tables_raise_one_line_config_errors(sweep, fragment):
    with pytest.raises(ConfigError) as error:
        parse_sweep(_document(**sweep), source="s.toml")
    assert fragment in str(error.value) and "\n" not in str(error.value)


def test_missing_sweep_table_is_an_error():
    document = _document()
    del document["sweep"]
    with pytest.raises(ConfigError, match=r"\[sweep\] missing"):
        parse_sweep(document)


def test_a_one_entry_vector_is_drawn_as_an_array():
    """A chain with one internal coordinate (or a one-entry pose) draws a (1,) set-point,
    not a float: the row and the reference table iterate over it (a float crashed them)."""
    scenario, spec = parse_sweep(_document(duration=0.2), source="one")
    one = Distribution("uniform", (0.5, 1.0), size=1)
    params = sample_run(dataclasses.replace(spec, force_setpoint=one, initial_position=one), scenario, 0, 3)
    assert params.force_setpoint.shape == (1,) and params.initial_position.shape == (1,)
    assert 0.5 <= params.force_setpoint[0] <= 1.0


def test_sampling_depends_only_on_seed_and_index():
    scenario, spec = parse_sweep(_document())
    a, b = sample_run(spec, scenario, 7, 3), sample_run(spec, scenario, 7, 3)
    assert a.object_mass == b.object_mass and np.array_equal(a.noise, b.noise)
    assert sample_run(spec, scenario, 8, 3).object_mass != a.object_mass
    whole = run_chunk(scenario, spec, 7, range(6))
    split = run_chunk(scenario, spec, 7, [3, 4, 5]) + run_chunk(scenario, spec, 7, [0, 1, 2])
    split.sort(key=lambda row: row["run"])
    assert all(_same(x, y) for x, y in zip(whole, split))
    assert {row["control_period_s"] for row in whole} == {0.001, 0.002}  # one library, both


@pytest.mark.parametrize("mass", [10.0, 13.0])
def test_compiled_sweep_run_matches_the_reference_simulation(mass):
    """No noise, fixed parameters: the row equals simulate() + run_metrics() of that plant
    (two implementations of the loop and of the metrics: 1e-7 on the metrics, whose
    force error is a difference of ~100 N wrenches resolved to ~1e-12 N)."""
    scenario, spec = parse_sweep(
        _document(
            duration=0.6,
            object_mass=mass,
            initial_position=[0.06, 0.04],
            force_setpoint=[1.2, 1.4],
            control_period=0.002,
        ),
        source="fixed",
    )
    row = run_sweep(scenario, spec, 1, scheduler="none")[0]
    reference = dataclasses.replace(
        scenario.with_plant_mass(mass, "ref"),
        initial_position=(0.06, 0.04),
        force_setpoint=(1.2, 1.4),
        control_period=0.002,
    )
    plant, controller = reference.build()
    result = simulate(plant, controller, initial_position=(0.06, 0.04), duration=0.6, control_period=0.002)
    metrics = run_metrics(result, reference.trajectory, 0.6)
    assert (row["status"], row["message"]) == (metrics["status"], metrics["message"])
    assert row["status"] == ("success" if mass == 10.0 else "out_of_tolerance")  # 5 mm
    assert row["samples"] == 301
    for key in ("tracking_rms_after_0.5s_m", "tracking_max_after_0.5s_m", "force_error_max_after_0.1s_N"):
        assert row[key] == pytest.approx(metrics[key], rel=1e-7, abs=1e-12), key
    assert row["peak_torque_Nm"] == pytest.approx(max(metrics["peak_torque_Nm"]), rel=1e-9)


def test_sensor_noise_changes_the_run():
    quiet, quiet_spec = parse_sweep(_document(object_mass=12.0), source="q")
    _, noisy_spec = parse_sweep(_document(object_mass=12.0, sensor_noise={"angle_std": 1e-3}))
    a = run_sweep(quiet, quiet_spec, 1, scheduler="none")[0]
    b = run_sweep(quiet, noisy_spec, 1, scheduler="none")[0]
    assert a["force_error_max_after_0.1s_N"] != b["force_error_max_after_0.1s_N"]


@pytest.mark.parametrize("which", ["angle", "rate"])
def test_the_step_law_sees_the_noisy_measurement(which):
    """The compiled step's u against the numpy controller evaluated at the measured state
    [q + noise (n_q), q_dot + noise (n_q), tau]: every joint, angles or rates (same law,
    two implementations: 1e-9 relative, the issue's bar); and the noise changes u."""
    scenario, _ = parse_sweep(_document())
    engine = _engine(scenario)
    layout = engine.layout
    step = step_function(engine.plant, engine.controller)
    references = engine.references(0.001, 201, scenario.force_setpoint)
    k = 40
    x = engine.initial_state(10.0, np.array([0.05, 0.05]), np.array(scenario.force_setpoint))
    x[2:4] = [0.4, -0.3]  # chart rates: moving
    noise = np.zeros(2 * layout.joints)
    rng = np.random.default_rng(1)
    part = slice(0, layout.joints) if which == "angle" else slice(layout.joints, None)
    noise[part] = rng.normal(scale=2e-3 if which == "angle" else 0.05, size=layout.joints)
    p = layout.parameters_of(10.0, 0.001, noise, gains=engine.controller.gains)[0]
    _, u, _, observed = (np.asarray(v).ravel() for v in step(x, references[k], p))
    measured = np.concatenate([observed[layout.q], observed[layout.q_dot], x[layout.tau]])
    measured[: 2 * layout.joints] += noise
    expected = engine.controller.evaluate(k * 0.001, measured).u
    np.testing.assert_allclose(u, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    quiet = np.asarray(
        step(x, references[k], layout.parameters_of(10.0, 0.001, gains=engine.controller.gains)[0])[1]
    ).ravel()
    assert np.abs(u - quiet).max() > 1e-3 * np.abs(quiet).max()


def test_noise_stds_are_drawn_per_run_and_recorded():
    """Each run draws its stds once; the noise it adds to every joint angle (first n_q
    columns) and rate (last n_q) has that std (1001 x 4 draws per std: the std of the
    sample std ~1.1 %, so 10 % is over 8 sigma)."""
    scenario, spec = parse_sweep(
        _document(
            duration=1.0,
            control_period=0.001,
            sensor_noise={"angle_std": {"choice": [0.0, 1e-4]}, "rate_std": {"uniform": [1e-3, 2e-3]}},
        )
    )
    drawn = [sample_run(spec, scenario, 4, i) for i in range(12)]
    assert {p.angle_std for p in drawn} == {0.0, 1e-4}
    for params in drawn:
        assert params.noise.shape == (1001, 8)
        assert 1e-3 <= params.rate_std <= 2e-3
        assert np.std(params.noise[:, 4:8]) == pytest.approx(params.rate_std, rel=0.1)
        assert np.std(params.noise[:, 0:4]) == pytest.approx(params.angle_std, rel=0.1, abs=0)
    row = run_one(scenario, spec, 4, 3)
    assert row["angle_noise_std_rad"] == drawn[3].angle_std
    assert row["rate_noise_std_rad_s"] == drawn[3].rate_std


def _metrics_agree(a: dict, b: dict) -> None:
    assert (a["status"], a["samples"], a["message"]) == (b["status"], b["samples"], b["message"])
    for key in METRICS:
        if math.isnan(b[key]):
            assert math.isnan(a[key]), key
        else:
            assert a[key] == pytest.approx(b[key], rel=RTOL_METRICS, abs=0), key


def test_summary_rollout_gives_the_full_rollout_rows():
    """The shipped distributions (mass, start, set-point, 1 or 2 ms, noise), 12 runs."""
    scenario, spec = parse_sweep(
        _document(duration=0.6, sensor_noise={"angle_std": 1e-4, "rate_std": {"uniform": [5e-4, 2e-3]}})
    )
    for index in range(12):
        _metrics_agree(
            run_one(scenario, spec, 1, index), run_one(scenario, spec, 1, index, full_outputs=True)
        )


def test_a_general_chain_sweeps():
    """The rigid box held by two 3-R arms: its pose (with the angle) and its three internal
    coordinates sampled, noise on all six joints; the summary rows equal the full ones."""
    scenario, spec = parse_sweep(
        _box_document(
            object_mass={"uniform": [1.5, 2.5]},
            initial_position={"normal": [[-0.01, 0.59, 0.02], [0.005, 0.005, 0.01]]},
            force_setpoint={"uniform": [[-25.0, -0.5, -0.5], [-15.0, 0.5, 0.5]]},
            control_period={"choice": [0.001, 0.002]},
            sensor_noise={"angle_std": 1e-5, "rate_std": 1e-4},
        )
    )
    rows = run_sweep(scenario, spec, 4, seed=3, scheduler="none")
    assert [row["status"] for row in rows] == ["success"] * 4, [r["message"] for r in rows]
    assert all(list(row) == list(columns(scenario)) for row in rows)
    assert len({row["initial_angle_rad"] for row in rows}) == 4
    for index in (0, 1):
        _metrics_agree(rows[index], run_one(scenario, spec, 3, index, full_outputs=True))


def test_a_run_failing_midway_is_flagged_and_checked_in_full():
    """A line leaving the workspace: at t = 0.791 s the desired point leaves the left arm's
    reach (2 m; the reference generator refuses it) and the plant, driven there, leaves
    the closure in the same period; the plant's check comes first (as in simulate), so
    the run fails there with its message. No sample before is flagged (the summary's
    accumulator says so), and the summary, the full path and simulate agree."""
    document = _document(duration=1.0, object_mass=10.0, control_period=0.001)
    document["trajectory"]["end"] = [2.5, 0.1]
    scenario, spec = parse_sweep(document)
    row = run_one(scenario, spec, 0, 0)
    _metrics_agree(row, run_one(scenario, spec, 0, 0, full_outputs=True))
    assert row["status"] == "failed" and row["samples"] == 791, row
    assert row["message"].startswith("t = 0.791 s: the plant left the closure"), row["message"]
    params = sample_run(spec, scenario, 0, 0)
    engine = _engine(scenario)
    _, desired, windows, refused = engine.table(params.control_period, params.samples)
    assert len(desired) == 791 and str(refused).startswith("desired pose at t = 0.791 s")
    x0 = engine.initial_state(params.object_mass, params.initial_position, params.force_setpoint)
    p = engine.layout.parameters_of(
        params.object_mass, params.control_period, params.noise[:791], 791, gains=engine.controller.gains
    )
    final = engine.summary()(
        initial_accumulator(x0),
        engine.references(params.control_period, params.samples, params.force_setpoint),
        desired,
        p,
        windows,
    )
    assert final[engine.layout.state + FIRST] == math.inf
    plant, controller = scenario.build()  # and simulate() agrees
    reference = simulate(plant, controller, initial_position=scenario.initial_position, duration=1.0)
    assert (reference.message, len(reference.time)) == (row["message"], 791)


def test_a_run_flagged_midway_is_checked_in_full():
    """The plant driven through a folded elbow (a fast line across the workspace): the
    summary flags the run, the full rollout and the reference checks find the sample."""
    document = _document(duration=0.5, object_mass=10.0, control_period=0.001)
    document["trajectory"].update(start=[-0.5, 0.5], end=[-1.1, 0.2], duration=0.5)
    document["simulation"]["initial_position"] = [-0.5, 0.5]
    scenario, spec = parse_sweep(document)
    row = run_one(scenario, spec, 0, 0)
    _metrics_agree(row, run_one(scenario, spec, 0, 0, full_outputs=True))
    assert row["status"] == "failed" and 0.1 < row["failure_time_s"] < 0.5, row
    params = sample_run(spec, scenario, 0, 0)
    engine = _engine(scenario)
    _, desired, windows, _ = engine.table(params.control_period, params.samples)
    x0 = engine.initial_state(params.object_mass, params.initial_position, params.force_setpoint)
    p = engine.layout.parameters_of(
        params.object_mass, params.control_period, params.noise, params.samples, gains=engine.controller.gains
    )
    final = engine.summary()(
        initial_accumulator(x0),
        engine.references(params.control_period, params.samples, params.force_setpoint),
        desired,
        p,
        windows,
    )
    assert final[engine.layout.state + FIRST] <= row["samples"]


def _summary_inputs(engine):
    """(x, reference, desired pose, p) at sample 40 of the line, the chain moving."""
    layout = engine.layout
    x = engine.initial_state(11.0, np.array([0.06, 0.05]), np.array([1.0, 1.5]))
    x[2:4] = [0.3, -0.2]  # moving, so errors are non-zero
    reference = engine.references(0.001, 201, [1.0, 1.5])[40]
    desired = engine.table(0.001, 201)[1][40]
    p = layout.parameters_of(
        11.0, 0.001, np.r_[1e-4, -1e-4, 0, 0, 1e-3, 0, 0, 0], gains=engine.controller.gains
    )[0]
    return x, reference, desired, p


FIRST = SUMMARY.index("first_flagged_sample")


def _window(k: float, inside: bool = True, divergence=(0.1, 1000.0)) -> np.ndarray:
    """The summary's per-sample window: sample k, every window open (or closed)."""
    return np.array([k, inside, inside, inside, inside, *divergence], float)


def test_summary_step_accumulates_the_metrics_and_flags():
    """One summary step against one full step at a moving state: the accumulators follow
    the definitions (numpy on the full step's outputs: sums, maxima, the worst error and
    its sample); a NaN state, a stretched left elbow (the chart arm's branch witness), a
    tracking or a force error over its divergence threshold each flag sample k."""
    scenario, _ = parse_sweep(_document())
    engine = _engine(scenario)
    layout, plant, controller = engine.layout, engine.plant, engine.controller
    full = step_function(plant, controller)
    summary = summary_step_function(plant, controller)
    x, reference, desired, p = _summary_inputs(engine)
    x_next, u, cond, observed = (np.asarray(v).ravel() for v in full(x, reference, p))
    tracking = np.linalg.norm(observed[layout.pose_slice][0:2] - desired[0:2])
    force_error = np.linalg.norm(observed[layout.internal_slice] - reference[8:10])
    before = np.array([2e-6, 1e-3, 0.5, 100.0, math.inf, 1e-9, 3.0, -1.0, 0.0, -1.0, 0.0])
    after = np.asarray(summary(np.concatenate([x, before]), reference, desired, p, _window(7.0))).ravel()
    state = layout.state
    np.testing.assert_allclose(after[:state], x_next, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        after[state : state + 4],
        [2e-6 + tracking**2, max(1e-3, tracking), max(0.5, force_error), 100.0],
        rtol=1e-12,
    )
    assert after[state + FIRST] == math.inf
    np.testing.assert_allclose(
        after[state + 5 :], [tracking, 7.0, 0.0, 7.0, force_error, 7.0], rtol=1e-12
    )  # the point object's angle error is 0
    outside = np.asarray(
        summary(np.concatenate([x, before]), reference, desired, p, _window(7.0, inside=False))
    ).ravel()
    np.testing.assert_array_equal(outside[state : state + 3], before[0:3])
    np.testing.assert_array_equal(outside[state + 5 :], before[5:])
    bad, stretched = x.copy(), x.copy()
    bad[2] = np.nan
    stretched[1] = 0.0  # the left elbow stretched
    for flagged_x, window in (
        (bad, _window(7.0)),
        (stretched, _window(7.0)),
        (x, _window(7.0, divergence=(0.5 * tracking, 1000.0))),
        (x, _window(7.0, divergence=(0.1, 0.5 * force_error))),
    ):
        flagged = np.asarray(
            summary(np.concatenate([flagged_x, before]), reference, desired, p, window)
        ).ravel()
        assert flagged[state + FIRST] == 7.0


def test_nan_flags_survive_fast_math(tmp_path):
    """The summary's NaN test is a comparison in C: built with -ffast-math, which lets the
    compiler assume no NaN, it must still flag a NaN state (the build appends
    -fno-finite-math-only after the user's flags)."""
    scenario, _ = parse_sweep(_document())
    engine = _engine(scenario)
    step = summary_step_function(engine.plant, engine.controller)
    library = build_library([step], backend="c", flags=("-O2", "-ffast-math"), directory=tmp_path)
    x, reference, desired, p = _summary_inputs(engine)
    x[3] = np.nan
    after = np.asarray(
        library.fast["summary_step"](initial_accumulator(x), reference, desired, p, _window(5.0))
    ).ravel()
    assert after[engine.layout.state + FIRST] == 5.0
    # ... and loading it left this process's floating point alone (no flush-to-zero from
    # gcc's crtfastmath.o: the build links apart from the -ffast-math compile)
    assert float("1e-320") * 1.0 > 0.0


def test_noise_that_breaks_the_loop_fails_runs_not_the_sweep():
    """1 rad of noise on every measured angle: the internal-force error passes its
    divergence limit (1 kN) as soon as its window opens, or the controller drives an elbow
    folded; each run must end as a failed row naming why (an error in a run must never
    escape run_one and end the sweep), the summary's flag and the full path agreeing."""
    scenario, spec = parse_sweep(_document(duration=1.0, sensor_noise={"angle_std": 1.0}))
    rows = run_sweep(scenario, spec, 4, seed=11, scheduler="none")
    assert [row["status"] for row in rows] == ["failed"] * 4
    assert all("diverged" in row["message"] or "Phi is singular" in row["message"] for row in rows), [
        r["message"] for r in rows
    ]
    _metrics_agree(rows[0], run_one(scenario, spec, 11, 0, full_outputs=True))


def test_failing_runs_are_rows_and_listed():
    scenario, spec = parse_sweep(_document(initial_position={"choice": [[0.05, 0.05], [5.0, 5.0]]}))
    rows = run_sweep(scenario, spec, 8, seed=2, scheduler="none")
    summary = summarize(rows)
    failed = [row["run"] for row in rows if row["status"] == "failed"]
    assert failed and summary["failing_runs"] == failed
    assert all(rows[i]["message"].startswith("start:") for i in failed)
    assert summary["failure_rate"] == len(failed) / 8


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
    assert explained_variance(u, u + rng.normal(0.0, 0.2, 5000))[0] == pytest.approx(0.676, abs=0.03)
    independent, floor = explained_variance(x, rng.normal(size=5000))
    assert independent < 3 * floor
    period = rng.choice([0.001, 0.002], 5000)
    assert explained_variance(period, np.where(period > 0.0015, 3.0, 1.0))[0] == pytest.approx(1.0, rel=1e-12)


def test_the_noise_threshold_holds_the_null_distribution_of_s1():
    """Issue 12: the sensitivity figure showed cells at the noise floor as effects (rows of
    0.06 beside a floor of 0.05: 1.29 in one metric's row). Under independence S1 is
    Beta((b-1)/2, (n-b)/2); 2000 independent (x, y) draws of n = 400 runs (20 bins) give
    its mean (the floor) and spread, and the 3-sigma threshold is passed by ~0.5 % of
    them (a Beta is skewed: more than a normal's 0.13 %; at most 1.5 % allowed)."""
    rng = np.random.default_rng(11)
    n, draws = 400, 2000
    values = np.array([explained_variance(rng.uniform(size=n), rng.normal(size=n))[0] for _ in range(draws)])
    floor = explained_variance(rng.uniform(size=n), rng.normal(size=n))[1]
    one_sigma = (noise_threshold(floor, n) - floor) / 3.0
    assert floor == pytest.approx(19 / 399)
    assert values.mean() == pytest.approx(floor, rel=0.03)  # sampling: ~0.5 %
    assert values.std() == pytest.approx(one_sigma, rel=0.1)  # sampling: ~1.6 %
    assert np.mean(values > noise_threshold(floor, n)) < 0.015


def test_sensitivity_leaves_out_constant_parameters_and_metrics():
    scenario, _ = load_sweep(SWEEP_LINE)
    rows = [
        {"status": "success", **{p: 1.0 for p in parameter_columns(scenario)}, **{m: 1.0 for m in METRICS}}
        for _ in range(200)
    ]
    rng = np.random.default_rng(0)
    for row in rows:
        row["object_mass_kg"] = rng.uniform(5.0, 15.0)
        row["tracking_rms_after_0.5s_m"] = abs(row["object_mass_kg"] - 10.0)
        row["peak_torque_Nm"] = 150.0
    table = sensitivity(rows + [{"status": "failed", "object_mass_kg": 99.0}])
    assert list(table) == ["object_mass_kg"]
    assert table["object_mass_kg"]["tracking_rms_after_0.5s_m"] > 0.9
    assert table["object_mass_kg"]["peak_torque_Nm"] is None


def test_local_dask_cluster_gives_the_in_process_rows():
    pytest.importorskip("distributed")
    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    here = run_sweep(scenario, spec, 12, seed=11, scheduler="none", chunk_size=5)
    dask = run_sweep(scenario, spec, 12, seed=11, scheduler="local", workers=2, chunk_size=3)
    assert [row["run"] for row in dask] == list(range(12))
    assert all(_same(a, b) for a, b in zip(here, dask))


def test_threads_give_the_in_process_rows():
    """Two threads of this process (the compiled rollout releases the GIL) give the rows of
    the in-process sweep, in order, also where every run is flagged and re-run in full
    (the line leaving the workspace of the next test but one), from an engine without its full
    rollout or controller, so both threads meet them unbuilt (one build: the engine's
    lock)."""
    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    here = run_sweep(scenario, spec, 12, seed=11, scheduler="none", chunk_size=5)
    threads = run_sweep(scenario, spec, 12, seed=11, scheduler="threads", workers=2, chunk_size=3)
    assert [row["run"] for row in threads] == list(range(12))
    assert all(_same(a, b) for a, b in zip(here, threads))
    from closedchain.analysis._sweep_threads import run_threads

    document = _document(duration=1.0, object_mass=10.0, control_period=0.001)
    document["trajectory"]["end"] = [2.5, 0.1]  # run_sweep would refuse the path up front
    failing, failing_spec = parse_sweep(document, source="failing")
    warm_sweep(failing, failing_spec)
    engine = _engine(failing)
    engine._controller = None
    engine._rollouts = {k: v for k, v in engine._rollouts.items() if not k.startswith("full")}
    parts = [range(i, i + 1) for i in range(4)]
    threads = sorted(
        run_threads(failing, failing_spec, 0, parts, 4, 2, None, lambda: None), key=lambda row: row["run"]
    )
    here = run_chunk(failing, failing_spec, 0, range(4))
    assert all(row["status"] == "failed" and row["samples"] == 791 for row in threads), threads
    assert all(_same(a, b) for a, b in zip(here, threads))


def test_an_error_in_a_thread_is_raised_in_the_caller(monkeypatch):
    """An error in one thread's chunk is raised in the caller, not swallowed or turned into
    rows."""
    from closedchain.analysis import _sweep_threads

    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    real = _sweep_threads.run_chunk

    def chunk(scenario, spec, seed, part, *, stop):
        if part.start == 3:
            raise ValueError("boom in chunk 3")
        return real(scenario, spec, seed, part, stop=stop)

    monkeypatch.setattr(_sweep_threads, "run_chunk", chunk)
    with pytest.raises(ValueError, match="boom in chunk 3"):
        run_sweep(scenario, spec, 12, seed=1, scheduler="threads", workers=2, chunk_size=3)


def test_threads_drawing_their_own_periods_give_the_in_process_rows(monkeypatch):
    """A period drawn from a uniform distribution: no reference table is made up front, so
    the threads make them at once through the shared evaluators of the reference generator
    (a review found mixed rows here, cached for later sweeps: the threads ran first, so
    nothing was cached before them). The rows are those of the in-process sweep after it."""
    from closedchain.analysis import _sweep_engine
    from closedchain.control import reference

    document = _document(duration=1.0)
    document["sweep"]["control_period"] = {"uniform": [0.0011, 0.0019]}
    document["mechanism"]["object_mass"] = 10.25  # a scenario (and caches) of its own
    scenario, spec = parse_sweep(document, source="uniform periods")
    assert spec.periods() == ()
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # thread switches inside the table's loops: the race likely
    try:
        threads = run_sweep(scenario, spec, 12, seed=5, scheduler="threads", workers=2, chunk_size=1)
    finally:
        sys.setswitchinterval(interval)
    # the in-process reference from scratch: no engine and no reference sample the
    # threads made (the mixed samples were cached, and a later sweep reused them)
    monkeypatch.setattr(reference, "_MEMOS", {})
    monkeypatch.setattr(_sweep_engine, "_ENGINES", {})
    here = run_sweep(scenario, spec, 12, seed=5, scheduler="none")
    assert len({row["control_period_s"] for row in here}) == 12
    assert all(_same(a, b) for a, b in zip(here, threads))


def test_a_ctrl_c_in_threads_keeps_every_finished_row(monkeypatch):
    """A Ctrl-C (here raised by the progress callback once a piece is in) stops the threads
    at their next run and keeps every row a thread finished, also those of pieces still
    running at the signal (a stub stands for the runs: 2 ms each)."""
    import threading
    import time

    from closedchain.analysis import _sweep_threads
    from closedchain.errors import Interrupted

    finished, lock = [], threading.Lock()

    def chunk(scenario, spec, seed, piece, *, stop):
        rows = []
        for i in piece:
            if stop.is_set():
                break
            time.sleep(0.002)
            rows.append({"run": i})
            with lock:
                finished.append(i)
        return rows

    def progress(done, total):
        if done:
            raise KeyboardInterrupt

    monkeypatch.setattr(_sweep_threads, "run_chunk", chunk)
    with pytest.raises(Interrupted) as interrupted:
        _sweep_threads.run_threads(None, None, 0, [range(0, 300)], 300, 2, progress, lambda: None)
    kept = [row["run"] for row in interrupted.value.finished]
    assert kept == sorted(finished) and len(kept) > _sweep_threads.PIECE  # a partial piece too
    assert len(kept) < 300


def test_existing_scheduler_address_gives_the_in_process_rows():
    distributed = pytest.importorskip("distributed")
    scenario, spec = parse_sweep(_document(duration=0.2), source="eq")
    here = run_sweep(scenario, spec, 6, seed=5, scheduler="none")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        remote = run_sweep(scenario, spec, 6, seed=5, scheduler=cluster.scheduler_address, chunk_size=2)
        assert len(cluster.scheduler.workers) == 2  # the sweep left the cluster running
    assert [row["run"] for row in remote] == list(range(6))
    assert all(_same(a, b) for a, b in zip(here, remote))


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep", *argv])


def _short_file(tmp_path, text=None):
    config = tmp_path / "short.toml"
    text = text or SWEEP_LINE.read_text()
    config.write_text(text.replace("duration = 1.0\ncontrol", "duration = 0.2\ncontrol"))
    return config


def test_command_writes_table_summary_figure_and_report(tmp_path):
    config = _short_file(tmp_path)
    out = tmp_path / "out"
    assert (
        run_sweep_command(
            _args(str(config), "--n", "6", "--out", str(out), "--seed", "3", "--scheduler", "none", "--quiet")
        )
        == 0
    )
    scenario, _ = load_sweep(config)
    with open(out / "sweep.csv") as handle:
        assert handle.readline().strip() == ",".join(columns(scenario))
        assert len(handle.readlines()) == 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["failure_rate"] == 0.0 and summary["seed"] == 3
    assert summary["columns"] == columns(scenario)
    assert (out / "figures" / "sweep.png").stat().st_size > 1000
    assert (out / "figures" / "sensitivity.png").stat().st_size > 1000
    assert set(summary["sensitivity_over_completed_runs"]) >= {"object_mass_kg"}
    assert "Failure rate" in (out / "sweep.md").read_text()
    again = ["--n", "2", "--out", str(out), "--scheduler", "none", "--quiet"]
    with pytest.raises(ConfigError, match="--force"):  # an existing folder is kept
        run_sweep_command(_args(str(config), *again))
    assert run_sweep_command(_args(str(config), *again, "--force")) == 0
    assert len(json.loads((out / "summary.json").read_text())["failing_runs"]) == 0
    with open(out / "sweep.csv") as handle:
        assert len(handle.readlines()) == 3  # replaced whole


def test_parquet_table_holds_the_rows_with_nulls_and_units(tmp_path):
    """--table parquet: the same rows as the in-process sweep, typed; a failed run's
    missing metrics are null (not NaN); each field carries its column description."""
    pq = pytest.importorskip("pyarrow.parquet")
    text = SWEEP_LINE.read_text().replace(
        "initial_position = {normal = [[0.05, 0.05], 0.01]}",
        "initial_position = {choice = [[0.05, 0.05], [5.0, 5.0]]}",
    )
    config = _short_file(tmp_path, text)
    out = tmp_path / "out"
    status = run_sweep_command(
        _args(
            str(config),
            "--n",
            "8",
            "--out",
            str(out),
            "--seed",
            "2",
            "--scheduler",
            "none",
            "--quiet",
            "--table",
            "parquet",
        )
    )
    scenario, spec = load_sweep(config)
    names = columns(scenario)
    table = pq.read_table(out / "sweep.parquet")
    assert not (out / "sweep.csv").exists() and table.column_names == list(names)
    assert str(table.schema.field("run").type) == "int64"
    assert table.schema.field("object_mass_kg").metadata[b"description"] == names["object_mass_kg"].encode()
    expected = run_sweep(scenario, spec, 8, seed=2, scheduler="none")
    got = table.to_pylist()
    failed = [row["run"] for row in expected if row["status"] == "failed"]
    assert failed and status == 1 and len(got) == 8
    for a, b in zip(got, expected):
        for key in names:
            if isinstance(b[key], float) and math.isnan(b[key]):
                assert a[key] is None, key
            else:
                assert a[key] == b[key], key


def test_parquet_without_pyarrow_is_refused_before_the_sweep(tmp_path, monkeypatch):
    import sys
    from closedchain.errors import MissingDependencyError

    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'closedchain\[parquet\]'"):
        run_sweep_command(
            _args(
                str(SWEEP_LINE),
                "--n",
                "3",
                "--out",
                str(tmp_path / "o"),
                "--table",
                "parquet",
                "--scheduler",
                "none",
                "--quiet",
            )
        )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--n", "0"], "--n 0"),
        (["--n", "3", "--workers", "0"], "--workers 0"),
    ],
)
def test_command_bad_arguments_raise_config_error(tmp_path, argv, fragment):
    with pytest.raises(ConfigError, match=fragment):
        run_sweep_command(_args(str(SWEEP_LINE), "--out", str(tmp_path / "o"), *argv))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "dist",
    [
        Distribution("uniform", (5.0, 15.0)),
        Distribution("normal", (0.3, 0.02)),
        Distribution("uniform", ((0.5, 1.0), (1.5, 2.0)), 2),
        Distribution("normal", ((0.05, 0.05), 0.01), 2),
        Distribution("normal", ((0.05, -0.1), (0.01, 0.2)), 2),
    ],
)
def test_distribution_draws_are_numpys_own(dist):
    """Distribution.sample takes numpy's scalar path and numpy's own formulas for the pairs:
    the values (exactly: a sweep's stream must not change) and the generator's state after
    them are those of rng.uniform / rng.normal(args..., size) on the same seed."""
    for seed in range(200):
        ours, theirs = np.random.default_rng([7, seed]), np.random.default_rng([7, seed])
        value = dist.sample(ours)
        method = theirs.uniform if dist.kind == "uniform" else theirs.normal
        expected = method(np.asarray(dist.args[0], float), np.asarray(dist.args[1], float), size=dist.size)
        assert np.array_equal(np.reshape(value, -1), expected)
        assert ours.random() == theirs.random()  # the same draws consumed
