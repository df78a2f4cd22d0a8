"""Every bad input gets one clear line, exit status 2 and no output (issue: "Bad input")."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from closedchain.interfaces.cli import main

PAPER_LINE = (resources.files("closedchain") / "scenarios" / "paper_line.toml").read_text()


def _scenario(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def _edit(key_line: str, replacement: str) -> str:
    assert key_line in PAPER_LINE, key_line
    return PAPER_LINE.replace(key_line, replacement)


def _run(tmp_path: Path, text: str, capsys) -> tuple[int, str]:
    out = tmp_path / "out"
    code = main(["simulate", str(_scenario(tmp_path, text)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert not out.exists(), "bad input must leave no partial output"
    assert [p.name for p in tmp_path.iterdir()] == ["scenario.toml"], "no staging left behind"
    return code, err


CASES = [
    # (description, edited text, words the one-line message must contain)
    (
        "unknown key",
        _edit("gravity = 9.81", "gravity = 9.81\ngravityy = 1.0"),
        ["[mechanism] gravityy", "unknown key"],
    ),
    ("unknown table", PAPER_LINE + "\n[plant]\nmass = 1.0\n", ["'plant'", "unknown table"]),
    (
        "wrong type",
        _edit("object_mass = 10.0", 'object_mass = "heavy"'),
        ["[mechanism] object_mass", "'heavy'", "number"],
    ),
    (
        "bool is not a number",
        _edit("force_gain = 300.0", "force_gain = true"),
        ["[controller] force_gain", "True"],
    ),
    (
        "pair of three",
        _edit("left_links = [1.0, 1.0]", "left_links = [1.0, 1.0, 1.0]"),
        ["[mechanism] left_links", "at most 2 values"],
    ),
    ("NaN", _edit("object_mass = 10.0", "object_mass = nan"), ["[mechanism] object_mass", "nan", "finite"]),
    (
        "non-positive mass",
        _edit("object_mass = 10.0", "object_mass = -1.0"),
        ["object_mass", "-1.0", "positive", "kg"],
    ),
    (
        "zero length",
        _edit("right_links = [1.0, 1.0]", "right_links = [1.0, 0.0]"),
        ["right_links", "0.0", "positive"],
    ),
    ("negative gravity", _edit("gravity = 9.81", "gravity = -9.81"), ["gravity", "-9.81", "non-negative"]),
    (
        "elbow sign",
        _edit("elbow_signs = [-1, 1]", "elbow_signs = [-1, 2]"),
        ["[mechanism] elbow_signs", "-1 or 1"],
    ),
    (
        "non-positive nominal mass",
        _edit("nominal_mass = 10.0", "nominal_mass = 0.0"),
        ["[controller] nominal_mass", "positive"],
    ),
    (
        "unstable poles",
        _edit("[-10.0, 0.0], [-86.67, 50.0], [-86.67, -50.0]", "[-10.0, 0.0], [86.67, 50.0], [86.67, -50.0]"),
        ["position_poles", "negative real part"],
    ),
    (
        "unknown trajectory kind",
        _edit('kind = "line"', 'kind = "spiral"'),
        ["[trajectory] kind", "'spiral'", "'line'"],
    ),
    (
        "circle key on a line",
        _edit('profile = "constant"', 'profile = "constant"\nradius = 1.0'),
        ["[trajectory] radius", "kind = 'line'"],
    ),
    ("missing end", _edit("end = [0.9, 0.1]\n", ""), ["[trajectory] end", "missing"]),
    (
        "unknown profile",
        _edit('profile = "constant"', 'profile = "fast"'),
        ["[trajectory] profile", "'fast'"],
    ),
    (
        "non-positive duration",
        _edit("duration = 1.0\nprofile", "duration = -1.0\nprofile"),
        ["duration", "-1.0", "positive"],
    ),
    (
        "zero control period",
        _edit("control_period = 0.001", "control_period = 0.0"),
        ["[simulation] control_period", "positive"],
    ),
    (
        "control period longer than run",
        _edit("control_period = 0.001", "control_period = 2.0"),
        ["[simulation] control_period = 2.0", "at most the duration 1 s"],
    ),
    (
        "zero substeps",
        _edit("rk4_substeps = 4", "rk4_substeps = 0"),
        ["[simulation] rk4_substeps", "integer >= 1 (steps)"],
    ),
    (
        "initial torques keyword",
        _edit('initial_torques = "equilibrium"', 'initial_torques = "hot"'),
        ["[simulation] initial_torques", "'hot'", "'equilibrium'"],
    ),
    (
        "unreachable start",
        _edit("initial_position = [0.05, 0.05]", "initial_position = [3.0, 0.0]"),
        ["scenario.toml: initial_position (3, 0) m", "reaches only distances", "between 0 and 2 m"],
    ),
    (
        "unreachable path",
        _edit("end = [0.9, 0.1]", "end = [2.5, 0.1]"),
        ["desired path at t =", "reaches only distances"],
    ),
    (
        "singular start (left arm stretched)",
        _edit("initial_position = [0.05, 0.05]", "initial_position = [1.9999999999, 0.0]"),
        ["initial_position", "singular", "cond(Phi)"],
    ),
    (
        "torques beyond the limit",
        _edit("torque_limit = 150.0", "torque_limit = 10.0"),
        ["initial torque", "exceeds torque_limit 10 N m"],
    ),
    (
        "absurd mass",
        _edit("object_mass = 10.0", "object_mass = 1e308"),
        ["[mechanism] object_mass = 1e+308", "magnitude 1e-12 to 1e+12"],
    ),
    (
        "underflowing period",
        _edit("control_period = 0.001", "control_period = 1e-320"),
        ["[simulation] control_period", "magnitude 1e-12"],
    ),
    (
        "400-digit integer",
        _edit("torque_limit = 150.0", "torque_limit = " + "9" * 400),
        ["[simulation] torque_limit", "finite number"],
    ),
    (
        "duration not a whole number of periods",
        _edit("duration = 1.0\ncontrol", "duration = 1.0004\ncontrol"),
        ["[simulation] duration = 1.0004", "whole number of control periods", "e.g. 1 s"],
    ),
    (
        "absurd substeps",
        _edit("rk4_substeps = 4", "rk4_substeps = 1000000000"),
        ["[simulation] rk4_substeps = 1000000000", "integer <= 1000"],
    ),
    (
        "repeated poles are placed, unstable ones refused",
        _edit("[-10.0, 0.0], [-86.67, 50.0], [-86.67, -50.0]", "[-10.0, 0.0], [-10.0, 0.0], [10.0, 0.0]"),
        ["position_poles", "negative real part"],
    ),
]


@pytest.mark.parametrize("text, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario_gets_one_clear_line(tmp_path, capsys, text, words):
    code, err = _run(tmp_path, text, capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: ")
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"


@pytest.mark.parametrize(
    "text, words",
    [
        (
            _edit("torque_limit = 150.0", "torque_limit = 10.0"),
            ["initial torque tau3", "exceeds torque_limit 10 N m"],
        ),
        (
            _edit("initial_position = [0.05, 0.05]", "initial_position = [1.9999999999, 0.0]"),
            ["initial_position", "singular", "cond(Phi)"],
        ),
        (
            _edit("initial_position = [0.05, 0.05]", "initial_position = [3.0, 0.0]"),
            ["initial_position (3, 0) m", "reaches only distances"],
        ),
    ],
    ids=["start torques beyond the limit", "singular start", "unreachable start"],
)
def test_a_bad_start_is_one_line_without_quiet(tmp_path, capsys, text, words):
    """Issue 12: without --quiet, the start torques beyond the limit were found inside the
    run, after the progress bar had been drawn (a line of '0/1' before the error). Every
    start check runs before anything starts, and the bar is drawn only at the first
    sample: stderr is the one error line (splitlines also splits at tqdm's carriage
    returns)."""
    out = tmp_path / "out"
    code = main(["simulate", str(_scenario(tmp_path, text)), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and not out.exists()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert "sample" not in lines[0] and "%" not in lines[0], lines[0]  # no bar on it
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    assert captured.out == ""


def test_a_byte_order_mark_is_not_an_error(tmp_path):
    """Editors on Windows may start a UTF-8 file with a BOM; TOML itself does not allow it."""
    from closedchain.analysis.config import load_scenario

    path = tmp_path / "bom.toml"
    path.write_text("\ufeff" + PAPER_LINE, encoding="utf-8")
    assert load_scenario(path).trajectory.end == (0.9, 0.1)


def test_missing_and_malformed_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", str(tmp_path / "nope.toml"), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "nope.toml: no such scenario file" in err and len(err.splitlines()) == 1
    bad = _scenario(tmp_path, "[mechanism\nobject_mass = 1")
    assert main(["simulate", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "not valid TOML" in err and len(err.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("command", ["simulate", "reproduce", "validate", "compare", "sweep", "animate"])
def test_an_unwritable_out_is_refused_before_any_work(tmp_path, capsys, monkeypatch, command):
    """--out under a file, or an existing file where a folder goes: one line, exit 2,
    checked before the run (reproduce would otherwise run for ~20 s, compare ~9 min):
    every command's work function is replaced by one that fails the test if called."""
    import closedchain.analysis.comparison as comparison
    import closedchain.analysis.config as config
    import closedchain.analysis.reproduction as reproduction
    import closedchain.analysis.scenario as scenario_module
    import closedchain.analysis.validation as validation
    import closedchain.interfaces.animate as animate
    import closedchain.analysis.sweep as sweep

    def work(*args, **kwargs):
        raise AssertionError("the command started its work before checking --out")

    # the CLI imports its work functions when a command runs: patch them where they live
    for module, name in (
        (reproduction, "run_reproduction"),
        (validation, "run_validation"),
        (comparison, "run_comparison"),
        (scenario_module, "run_scenario"),
        (animate, "animate_run"),
        (sweep, "run_sweep"),
        (config, "load_scenario"),
        (config, "read_toml"),
        (sweep, "load_sweep"),
    ):
        monkeypatch.setattr(module, name, work)
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    scenario = _scenario(tmp_path, PAPER_LINE)
    sweep = resources.files("closedchain") / "scenarios" / "sweep_line.toml"
    first = {"simulate": [str(scenario)], "sweep": [str(sweep), "--n", "2"], "animate": [str(tmp_path)]}.get(
        command, []
    )
    for out, words in ((blocker / "sub", "is a file, not a folder"), (blocker, "exists and is not a folder")):
        if command == "animate":
            out, words = (
                (blocker / "x.gif", "is a file, not a folder")
                if words.startswith("is")
                else (tmp_path, "exists and is a folder")
            )
        assert main([command, *first, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: --out") and words in err and len(err.splitlines()) == 1, err
    assert blocker.read_text() == "not a folder"


def test_sweep_refuses_a_fixed_path_that_leaves_the_workspace(tmp_path, capsys):
    """A desired point out of reach is bad input for every run: exit 2, nothing written
    (not 10 000 failed runs)."""
    text = (resources.files("closedchain") / "scenarios" / "sweep_line.toml").read_text()
    path = _scenario(tmp_path, text.replace("end = [0.9, 0.1]", "end = [3.0, 0.1]"))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--n", "4", "--out", str(out), "--scheduler", "none", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "desired path at t =" in err and "reaches only distances" in err
    assert len(err.splitlines()) == 1 and not out.exists()
    assert main(["sweep", str(path), "--n", "4", "--out", str(out), "--seed", "-1"]) == 2
    assert "--seed -1: expected a non-negative integer" in capsys.readouterr().err


def test_exit_status_of_the_installed_command(tmp_path):
    """The console script itself (not only main()) exits with 2 and prints no traceback."""
    path = _scenario(tmp_path, _edit("object_mass = 10.0", "object_mass = 0"))
    completed = subprocess.run(
        [sys.executable, "-m", "closedchain", "simulate", str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 2
    assert "Traceback" not in completed.stderr
    assert completed.stderr.strip().splitlines()[-1].startswith("error: ")
    assert "scenario.toml: [mechanism] object_mass = 0: expected a positive number (kg)" in completed.stderr
    assert not (tmp_path / "out").exists()


def test_api_boundary_errors_name_the_shape():
    from closedchain import FiveBar, ShapeError, UnreachableError

    model = FiveBar()
    with pytest.raises(ShapeError, match=r"theta_L: expected shape \(2,\), got \(3,\)"):
        model.H([0.1, 0.2, 0.3])
    with pytest.raises(ShapeError, match=r"tau: expected shape \(4,\), got \(2,\)"):
        model.interaction_force([0.1, -2.0], [1.0, 2.0])
    with pytest.raises(ShapeError, match="finite"):
        model.A([float("nan"), 1.0])
    with pytest.raises(UnreachableError, match="object position"):
        model.inverse_kinematics([5.0, 5.0])


BOX = (resources.files("closedchain") / "scenarios" / "dual_arm_box.toml").read_text()


def _box(old: str, new: str) -> str:
    assert old in BOX, old
    return BOX.replace(old, new, 1)


MECHANISM_CASES = [
    # (description, edited box scenario, words the one-line message must contain)
    (
        "grasp names no arm",
        _box('arm = "right"\npoint', 'arm = "middle"\npoint'),
        ["grasp arm = 'middle'", "one of the arms"],
    ),
    (
        "arm holds nothing",
        _box('[[grasp]]\narm = "right"', '[[graspx]]\narm = "right"'),
        ["graspx", "unknown table"],
    ),
    (
        "negative link mass",
        _box("{ length = 0.5, mass = 1.0,", "{ length = 0.5, mass = -1.0,"),
        ["[arm 1] links 1 mass = -1.0", "non-negative", "kg"],
    ),
    (
        "zero length",
        _box("{ length = 0.2, mass", "{ length = 0.0, mass"),
        ["[arm 1] links 3 length = 0.0", "positive", "m"],
    ),
    (
        "inertia not positive",
        _box("inertia = 0.028333", "inertia = -0.1"),
        ["[object] inertia = -0.1", "positive"],
    ),
    ("rigid object without inertia", _box("inertia = 0.028333", ""), ["[object] inertia", "missing"]),
    (
        "too few joints for a rigid grasp",
        _box("    { length = 0.2, mass = 1.0, inertia = 0.003333 },\n]\n\n[[arm]]", "]\n\n[[arm]]"),
        ["arm 'left' has 2 joint(s)", "rigid grasp constrains 3"],
    ),
    (
        "a self-motion joint the chain does not have",
        _box("gravity = 9.81", 'gravity = 9.81\nself_motion = ["left.1"]'),
        ["self_motion = ['left.1']", "expected 0 self-motion joint(s)"],
    ),
    (
        "unreachable grasp at the start",
        _box("initial_position = [-0.01, 0.59, 0.02]", "initial_position = [0.0, 1.6, 0.0]"),
        ["initial_position", "left arm reaches only distances"],
    ),
    (
        "set-point of the wrong size",
        _box("force_setpoint = [-20.0, 0.0, 0.0]", "force_setpoint = [-20.0, 0.0]"),
        ["[controller]", "expected 3 values", "tension.left-right"],
    ),
    (
        "paper definition on three fingers",
        (resources.files("closedchain") / "scenarios" / "three_finger_disc.toml")
        .read_text()
        .replace('internal_forces = "virtual_linkage"', 'internal_forces = "paper"'),
        ["internal_forces = 'paper'", "use 'virtual_linkage'"],
    ),
    (
        "pose of the wrong size",
        _box("initial_position = [-0.01, 0.59, 0.02]", "initial_position = [-0.01, 0.59]"),
        ["[simulation] initial_position", "expected 3 values"],
    ),
]


@pytest.mark.parametrize("description, text, words", MECHANISM_CASES, ids=[c[0] for c in MECHANISM_CASES])
def test_bad_mechanism_file_gets_one_clear_line(tmp_path, capsys, description, text, words):
    code, err = _run(tmp_path, text, capsys)
    assert code == 2
    assert len(err.splitlines()) == 1, err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"


def test_a_path_leaving_the_joint_limits_is_refused_before_the_run(tmp_path, capsys):
    """The box's left elbow goes from -1.81 (t = 0) through -1.86 (t = 1 s) rad along the
    path (the inverse kinematics of the desired poses); a lower limit of -1.85 rad is left
    mid-path, which stops the run before it starts."""
    text = _box(
        "elbow = -1\nlinks", "elbow = -1\njoint_limits = [[-3.2, 3.2], [-1.85, 2.0], [-3.2, 3.2]]\nlinks"
    )
    code, err = _run(tmp_path, text, capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "joint left.2" in err and "leaves its joint_limits [-1.85, 2] rad" in err, err


def test_an_unreachable_grasp_point_of_a_rigid_object_is_named_as_such(tmp_path, capsys):
    """A rigid object's grasp points are not its pose: the message said "desired pose
    (-0.15, 1.55) m" for the point an arm could not reach (and, for a rigid grasp, gave the
    wrist its first links must reach as if it were that point). It names the arm's grasp
    point, at the desired pose of the reported time carried to the grasp's point in the
    object frame (here (+-0.2, 0) m), and the joint axis a rigid grasp puts out of reach."""
    import re

    import numpy as np

    from closedchain.analysis.config import load_scenario

    text = (resources.files("closedchain") / "scenarios" / "dual_arm_box.toml").read_text()
    path = _scenario(tmp_path, text.replace("end = [0.15, 0.7]", "end = [0.15, 3.0]"))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and not out.exists(), err
    found = re.search(
        r"desired path at t = ([\d.]+) s: desired pose: its (\w+) grasp point "
        r"\(([-\d.]+), ([-\d.]+)\) m",
        err,
    )
    assert found and "reaches only distances" in err and "joint 3's axis at (" in err, err
    t, arm, point = float(found[1]), found[2], np.array([float(found[3]), float(found[4])])
    scenario = load_scenario(path)
    x, y, angle = scenario.trajectory.sample(t).pose_jet(3)[0]
    local = next(g.point for g in scenario.mechanism.grasps if g.arm == arm)
    turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    np.testing.assert_allclose(point, np.array([x, y]) + turn @ np.array(local), atol=1e-5)
