"""3-D scenario files and runs (issue 10): the tables, the pre-run checks, the command line.

* The shipped 3-D files load and round-trip exactly (``parse(document(s)) == s``, also
  through TOML text); "squeeze N" is -N on the tension and 0 on the five moments.
* Every bad key or value is one line naming its table and key, exit status 2, nothing
  written (``closedchain simulate`` through :func:`closedchain.interfaces.cli.main`).
* :class:`~closedchain.trajectories3d.Circle3D`'s analytic derivatives against central
  differences of its own samples (the rotation's through R(t+h) R(t-h)^T).
* The pre-run checks name the first failing sample, the joint and the limit: on crafted
  joint arrays, and on the UR5 path with a torque limit set between the static torques it
  needs (the first sample over it recomputed by the numpy static_torques_3d).
* End to end on two UR5s (a 0.2 s piece of the shipped circle, starting 1 cm off): exit
  0, the run folder's files, its documented columns, finite values; load_run_3d reads the
  folder back; a run out of tolerance exits 3 with its status; a diverged one exits 1.
"""

from __future__ import annotations

import json
import re
import tomllib
from importlib import resources

import numpy as np
import pytest
import tomli_w
from scipy.spatial.transform import Rotation

from closedchain.analysis import run3d_files
from closedchain.analysis.config import is_3d_document, parse_scenario
from closedchain.analysis.config3d import load_scenario_3d, parse_scenario_3d, scenario_document_3d
from closedchain.analysis.path_checks3d import check_joint_limits_3d, check_scenario_3d, check_torques_3d
from closedchain.analysis.run3d_files import load_run_3d, timeseries_columns_3d
from closedchain.errors import ConfigError, ParameterError
from closedchain.interfaces.cli import main
from closedchain.model.statics3d import static_torques_3d
from closedchain.trajectories3d import Circle3D

FOLDER = resources.files("closedchain") / "scenarios"
FILES_3D = ("panda_box_lift_turn.toml", "ur5_box_circle.toml")
UR5 = (FOLDER / "ur5_box_circle.toml").read_text()
#: The end-to-end run: 0.2 s of the UR5 circle at 2 ms (101 samples).
SHORT = UR5.replace("duration = 2.0\ncontrol_period = 0.001", "duration = 0.2\ncontrol_period = 0.002")


def _write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _simulate(tmp_path, text, capsys, *extra):
    out = tmp_path / "out"
    code = main(["simulate", str(_write(tmp_path, text)), "--out", str(out), "--quiet", *extra])
    captured = capsys.readouterr()
    return code, captured.err.strip(), captured.out.strip(), out


@pytest.mark.parametrize("name", FILES_3D)
def test_shipped_3d_file_round_trips(name):
    scenario = load_scenario_3d(FOLDER / name)
    document = scenario_document_3d(scenario)
    assert parse_scenario_3d(document) == scenario
    text = tomli_w.dumps(document)
    assert parse_scenario_3d(tomllib.loads(text)) == scenario
    assert tomli_w.dumps(scenario_document_3d(parse_scenario_3d(tomllib.loads(text)))) == text
    # "squeeze 20": 20 N of compression on the tension, zero on the five moments
    assert scenario.internal_setpoint == (-20.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert is_3d_document(tomllib.loads((FOLDER / name).read_text()))


def test_planar_and_3d_files_build_their_outer_loop_by_one_function():
    """config3d builds [controller]'s OuterLoop with the planar reader's function (one
    copy), which on every shipped file, planar and 3-D (its own schema's table), gives the
    OuterLoop of the file's values written out here (poles [re, im] -> complex)."""
    from closedchain.analysis import _config_build, config3d
    from closedchain.analysis._schema3d import Scenario3DFile
    from closedchain.analysis.schema import ScenarioFile
    from closedchain.control import OuterLoop

    assert config3d._outer_loop is _config_build._outer_loop
    kinds = set()
    for path in sorted(p for p in FOLDER.iterdir() if p.name.endswith(".toml")):
        document = tomllib.loads(path.read_text())
        three = is_3d_document(document)
        kinds.add(three)
        table = (Scenario3DFile if three else ScenarioFile).model_validate(document).controller
        given = document.get("controller", {})
        written = {}
        if "position_poles" in given:
            written["position_poles"] = tuple(complex(*pole) for pole in given["position_poles"])
        if "force_gain" in given:
            gain = given["force_gain"]
            written["force_gain"] = tuple(gain) if isinstance(gain, list) else gain
        expected = OuterLoop(**written)
        assert "self_motion_poles" not in given  # (none ships: the expectation above omits them)
        assert config3d._outer_loop(table) == expected, path.name
    assert kinds == {False, True}


def test_the_3d_rule_and_the_planar_reader():
    assert not is_3d_document(tomllib.loads((FOLDER / "dual_arm_box.toml").read_text()))
    with pytest.raises(
        ConfigError,
        match=r"^x.toml: a 3-D scenario \(an \[\[arm\]\] with robot "
        r"or urdf\)",
    ) as info:
        parse_scenario(tomllib.loads(UR5), source="x.toml")
    assert "\n" not in str(info.value)


#: (replace this, with that) in the UR5 file -> words the one line must hold.
BAD = [
    (("force_gain = 300.0", "force_gain = 300.0\ngain = 1.0"), ["[controller] gain", "unknown"]),
    (('"squeeze 20"', '"squeeze -3"'), ["[controller] internal_setpoint", "'squeeze -3'"]),
    (('"squeeze 20"', '"push 20"'), ["[controller] internal_setpoint", "squeeze N"]),
    (('"squeeze 20"', "[1.0, 2.0]"), ["[controller] internal_setpoint", "expected 6 values"]),
    (
        ("force_gain = 300.0", 'force_gain = 300.0\nself_motion = ["left.nope"]'),
        ["[controller] self_motion", "'left.nope'", "not a joint"],
    ),
    (
        ("force_gain = 300.0", "force_gain = 300.0\nself_motion_setpoint = [0.1]"),
        ["[controller] self_motion_setpoint = [0.1]", "expected 0 angles"],
    ),
    (
        ("normal = [0.0, 1.0, 0.0]", "normal = [0.0, 0.0, 0.0]"),
        ["[trajectory] normal = [0.0, 0.0, 0.0]", "non-zero"],
    ),
    (("force_gain = 300.0", "force_gain = -1.0"), ["[controller] force_gain = -1.0", "positive"]),
    (('kind = "circle"', 'kind = "spiral"'), ["[trajectory] kind = 'spiral'", "expected"]),
    (("radius = 0.05", "radius = -0.05"), ["[trajectory] radius = -0.05", "positive"]),
    (("radius = 0.05", "radius = 0.05\nspeed = 1.0"), ["[trajectory] speed", "kind = 'circle'"]),
    (("normal = [0.0, 1.0, 0.0]", "normal = [0.0, 1.0]"), ["[trajectory] normal", "3 values"]),
    (
        ("period = 2.0", "period = 2.0\nstart_orientation = [0.0, 0.0, 0.0, 2.0]"),
        ["[trajectory] start_orientation", "unit quaternion"],
    ),
    (
        ("control_period = 0.001", 'control_period = 0.001\nplant = "bullet"'),
        ["[simulation] plant = 'bullet'", "'reduced'"],
    ),
    (("control_period = 0.001", "control_period = 3.0"), ["control_period", "at most"]),
    (
        ("control_period = 0.001", "control_period = 0.001\ntorque_limit = [1.0, 2.0]"),
        ["torque_limit", "one per joint"],
    ),
    (
        (
            "ik_seed = { left = [-0.5252, -2.0501, 1.8489, 0.2012, 1.0456, 0.0], ",
            "ik_seed = { left = [-0.5252, 0.0], ",
        ),
        ["[simulation] ik_seed left", "6 angles"],
    ),
    (
        ("ik_seed = { left = [-0.5252, -2.0501, 1.8489, 0.2012, 1.0456, 0.0], ", "ik_seed = { "),
        ["[simulation] ik_seed", "one seed per arm"],
    ),
    (("[simulation]", "[sweep]\nn = 2\n\n[simulation]"), ["unknown table or key 'sweep'"]),
    (("[simulation]", "[limits]\nspeed = 1.0\n\n[simulation]"), ["[limits] speed", "unknown"]),
    (('robot = "ur5"', 'robot = "ur10"'), ["[arm 1] robot = 'ur10'"]),
]


@pytest.mark.parametrize("change, words", BAD, ids=[w[0] for _, w in BAD])
def test_bad_3d_file_is_one_line_exit_2_nothing_written(tmp_path, capsys, change, words):
    assert change[0] in UR5
    code, err, _, out = _simulate(tmp_path, UR5.replace(change[0], change[1], 1), capsys)
    assert code == 2 and "\n" not in err and err.startswith("error: "), err
    for word in words:
        assert word in err, (word, err)
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["scenario.toml"]


def test_an_engine_not_in_the_build_is_one_line(tmp_path, capsys, monkeypatch):
    """The engines are looked up by module and class name; a missing one is one line."""
    from closedchain.analysis import scenario3d

    monkeypatch.setitem(
        scenario3d.ENGINE_PLANTS, "mujoco", ("closedchain.simulation.no_such_module", "MujocoPlant3D")
    )
    code, err, _, out = _simulate(tmp_path, UR5, capsys, "--plant", "mujoco")
    assert code == 2 and "\n" not in err and "not available in this build" in err, err
    assert not out.exists()


# ---------------------------------------------------------------- the circle
def test_circle_derivatives_by_finite_differences():
    """Position: p', p'', p''' against central differences of p (h = 1e-4 s; truncation
    ~ h^2 |p^(5)| / 6 ~ 1e-8 of these magnitudes, rounding ~ eps |p| / h^3 ~ 1e-4 for the
    third: tolerances 1e-6, 1e-5, 2e-3 relative to each derivative's scale). Rotation:
    w = vee(log(R(t+h) R(t-h)^T)) / 2h, then w' and w'' by differences of w (h^2 again)."""
    circle = Circle3D(
        (0.1, -0.2, 0.5),
        0.07,
        (0.3, 1.0, -0.2),
        1.5,
        start_angle=0.4,
        turn_axis=(0.2, 0.1, 1.0),
        turn_angle=0.9,
        start_rotation=Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix(),
    )
    h = 1e-4

    def omega(t):
        relative = circle.sample(t + h).rotation @ circle.sample(t - h).rotation.T
        return Rotation.from_matrix(relative).as_rotvec() / (2 * h)

    for t in (0.2, 0.61, 1.1):
        p = [circle.sample(t + k * h).position for k in (-2, -1, 0, 1, 2)]
        s = circle.sample(t)
        assert abs(np.linalg.norm(s.position - circle.center) - 0.07) < 1e-15
        assert abs(np.dot(s.position - circle.center, circle.normal)) < 1e-15
        np.testing.assert_allclose(s.velocity, (p[3] - p[1]) / (2 * h), atol=1e-6 * np.abs(s.velocity).max())
        np.testing.assert_allclose(
            s.acceleration, (p[3] - 2 * p[2] + p[1]) / h**2, atol=1e-5 * np.abs(s.acceleration).max()
        )
        np.testing.assert_allclose(
            s.jerk, (p[4] - 2 * p[3] + 2 * p[1] - p[0]) / (2 * h**3), atol=2e-3 * np.abs(s.jerk).max()
        )
        np.testing.assert_allclose(s.angular_velocity, omega(t), atol=1e-7)
        w = [circle.sample(t + k * h).angular_velocity for k in (-1, 0, 1)]
        a = [circle.sample(t + k * h).angular_acceleration for k in (-1, 1)]
        np.testing.assert_allclose(s.angular_acceleration, (w[2] - w[0]) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(s.angular_jerk, (a[1] - a[0]) / (2 * h), atol=1e-4)
    rest = circle.sample(1.5)  # the end: back at the start, at rest
    np.testing.assert_allclose(rest.position, circle.sample(0.0).position, atol=1e-15)
    assert not np.any(rest.velocity) and not np.any(rest.angular_velocity)


# ---------------------------------------------------------------- pre-run checks
def test_joint_limit_is_named_at_the_first_sample_outside():
    mechanism = load_scenario_3d(FOLDER / "panda_box_lift_turn.toml").mechanism
    times = np.array([0.0, 0.5, 1.0, 1.5])
    q = np.tile(np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0] * 2), (4, 1))
    q[2:, 7 + 5] = 3.8  # right.panda_joint6 above 3.7525 from t = 1.0 s
    q[3, 3] = -3.2  # left.panda_joint4 below -3.0718, later
    with pytest.raises(ParameterError) as info:
        check_joint_limits_3d(mechanism, q, times)
    assert str(info.value) == (
        "desired path at t = 1 s: joint right.panda_joint6 = 3.8 rad "
        "leaves its URDF limits [-0.0175, 3.7525] rad"
    )
    check_joint_limits_3d(mechanism, q[:2], times[:2])


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("short") / "ur5_short.toml"
    path.write_text(SHORT, encoding="utf-8")
    return load_scenario_3d(path)


def test_torque_limit_is_named_at_the_first_sample_over_it(short_scenario):
    """A limit on left.elbow_joint between the static torques the path needs: the first
    sample over it, found from the numpy static_torques_3d at the check's joints."""
    import dataclasses

    on_path = dataclasses.replace(short_scenario, initial_position=None)  # start at t = 0's
    checked = check_scenario_3d(on_path)
    mechanism, j = short_scenario.mechanism, 2
    tau = np.array([static_torques_3d(mechanism, q, short_scenario.internal_setpoint) for q in checked.q])
    np.testing.assert_allclose(checked.tau, tau, rtol=1e-12, atol=1e-10)  # same equations
    magnitude = np.abs(tau[:, j])
    assert magnitude.max() - magnitude.min() > 1e-2  # the path changes it (N m)
    assert magnitude[0] < magnitude.max()  # the start is not the worst
    limit = 0.5 * (magnitude[0] + magnitude.max())
    first = int(np.flatnonzero(magnitude > limit)[0])
    limits = tuple(np.where(np.arange(12) == j, limit, short_scenario.torque_limits()))
    with pytest.raises(ParameterError) as info:
        check_scenario_3d(dataclasses.replace(on_path, torque_limit=limits))
    message = str(info.value)
    assert (
        message.startswith(
            f"desired path at t = {checked.time[first]:.6g} s: static torque of joint left.elbow_joint = "
        )
        and "\n" not in message
    )
    assert f"exceeds its torque limit {limit:.6g} N m" in message
    with pytest.raises(ParameterError, match="at the start"):
        check_torques_3d(mechanism, checked.q[0], short_scenario.internal_setpoint, np.full(12, 1e-3))


def test_an_unreachable_lift_is_one_line_before_any_run(tmp_path, capsys):
    text = (
        (FOLDER / "panda_box_lift_turn.toml")
        .read_text()
        .replace("end = [0.0, 0.0, 0.65]", "end = [0.0, 0.0, 1.65]")
    )
    code, err, _, out = _simulate(tmp_path, text, capsys)
    assert code == 2 and "\n" not in err and not out.exists(), err
    assert re.search(
        r"desired path at t = [0-9.]+ s: arm 'left': its grasp frame at .* is not "
        "reached",
        err,
    ), err


# ---------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("e2e")
    scenario = folder / "ur5_short.toml"
    scenario.write_text(SHORT, encoding="utf-8")
    code = main(["simulate", str(scenario), "--out", str(folder / "out"), "--quiet"])
    return code, folder / "out", load_scenario_3d(scenario)


def test_simulate_writes_the_run_folder(run_folder):
    code, out, scenario = run_folder
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "metrics.json",
        "overview.png",
        "scenario.toml",
        "timeseries.csv",
    ]
    header = (out / "timeseries.csv").read_text().split("\n", 1)[0].split(",")
    assert header == timeseries_columns_3d(scenario.mechanism)
    documented = run3d_files.__doc__
    for column in header:  # every column's name is in the module doc
        prefix = column.split(".")[0]
        assert f"``{prefix}" in documented or f"``{column}``" in documented, column
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert table.shape == (101, len(header)) and np.all(np.isfinite(table))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "success" and metrics["samples"] == 101
    assert metrics["relative_degrees"] == dict(
        zip(["com.x", "com.y", "com.z", "chart.x", "chart.y", "chart.z"], [3] * 6)
    ) | {name: 1 for name in list(metrics["relative_degrees"])[6:]}
    assert load_scenario_3d(out / "scenario.toml") == scenario


def test_animate_draws_a_3d_run_folder(run_folder, tmp_path, capsys):
    _, out, _ = run_folder
    gif = tmp_path / "run.gif"
    assert main(["animate", str(out), "--out", str(gif), "--fps", "5", "--speed", "1"]) == 0
    assert gif.stat().st_size > 0 and "wrote" in capsys.readouterr().out


def test_load_run_3d_reads_the_folder_back(run_folder, tmp_path):
    """The loaded arrays are the file's (written again, the same numbers), and they sit in
    their columns: com_d and R_d are the trajectory's samples at t, R is a rotation."""
    _, out, scenario = run_folder
    mechanism, result = load_run_3d(out)
    assert mechanism == scenario.mechanism and result.success
    assert result.control_period == scenario.control_period
    again = tmp_path / "again.csv"
    run3d_files.write_timeseries_3d(again, result, mechanism)
    np.testing.assert_allclose(
        np.loadtxt(again, delimiter=",", skiprows=1),
        np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1),
        rtol=1e-11,
        atol=1e-12,
    )  # 12 significant digits
    for k in (0, 37, 100):
        sample = scenario.trajectory.sample(result.time[k])
        np.testing.assert_allclose(result.com_desired[k], sample.position, atol=1e-11)
        np.testing.assert_allclose(result.rotation_desired[k], sample.rotation, atol=1e-11)
    np.testing.assert_allclose(
        np.einsum("kji,kjl->kil", result.rotation, result.rotation),
        np.broadcast_to(np.eye(3), result.rotation.shape),
        atol=1e-11,
    )
    assert abs(result.com[0, 2] - 0.44) < 1e-9  # the start, 1 cm below the path
    with pytest.raises(ConfigError, match="not a 3-D run folder"):
        load_run_3d(tmp_path)


def test_out_of_tolerance_exits_3_and_divergence_exits_1(tmp_path, capsys, run_folder):
    tight = SHORT.replace(
        "[simulation]",
        "[limits]\ntracking_tolerance_m = 1e-4\n"
        "divergence_factor_tracking = 1e3\n"
        "tracking_after_s = 0.1\n\n[simulation]",
    )
    code, err, _, out = _simulate(tmp_path, tight, capsys)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 3 and metrics["status"] == "out_of_tolerance", err
    assert err.startswith("error: out of tolerance: tracking error ") and "\n" not in err
    diverged = SHORT.replace(
        "[simulation]",
        "[limits]\nforce_tolerance_N = 1e-6\n"
        "divergence_factor_force = 1.0\nforce_after_s = 0.0\n\n"
        "[simulation]",
    )
    folder = tmp_path / "second"
    folder.mkdir()
    code, err, _, out = _simulate(folder, diverged, capsys)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 1 and metrics["status"] == "failed", err
    assert metrics["failure"]["criterion"] == "divergence_force"
    assert "diverged: internal-force error" in err and "\n" not in err
    assert 0 < metrics["samples"] < 101


def test_a_run_failed_at_its_first_sample_keeps_its_widths(short_scenario, tmp_path):
    """A closure limit below the start's own closure error (~1e-15 m on the reduced
    plant): FAILED at t = 0 with no sample, and the metrics, the CSV and the overview
    still come out (empty arrays of the right widths)."""
    import dataclasses

    from closedchain.analysis.scenario3d import ScenarioRun3D, run_metrics_3d
    from closedchain.interfaces.run_plots3d import run_overview_3d
    from closedchain.simulation import RunLimits
    from closedchain.simulation.plant3d import simulate_3d

    scenario = dataclasses.replace(short_scenario, limits=RunLimits(closure_limit_m=1e-300))
    plant, controller = scenario.build()
    start = scenario.start()
    result = simulate_3d(
        plant,
        controller,
        q0=start.q,
        tau0=start.tau,
        duration=0.01,
        control_period=scenario.control_period,
        limits=scenario.limits,
    )
    assert result.status == "failed" and result.failure.criterion.value == "closure_error"
    assert result.message.startswith("t = 0 s: the closure opened by ")
    assert result.theta.shape == (0, 12) and result.rotation.shape == (0, 3, 3)
    metrics = run_metrics_3d(result, scenario)
    assert metrics["samples"] == 0 and metrics["tracking_max_after_0.5s_m"] is None
    run3d_files.write_timeseries_3d(tmp_path / "t.csv", result, scenario.mechanism)
    run_overview_3d(ScenarioRun3D(scenario, result, metrics), tmp_path / "o.png", "failed")
    assert (tmp_path / "o.png").stat().st_size > 0
