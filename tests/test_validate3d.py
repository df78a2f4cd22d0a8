"""``closedchain validate`` for 3-D scenario files (issue 10: "each scenario is validated on
both engines ... within stated bounds"; "MuJoCo's and Pinocchio's reported grasp wrenches
agree with each other, so sign and frame conventions are pinned down") and ``closedchain
view RUN_DIR``.

* The shipped 3-D scenarios, shortened (a duration override: 0.1 s of the UR5 circle
  and the finger ball; the Panda lift's controller build does not fit this file's time
  budget: it is validated at full length by ``closedchain validate`` of the three files,
  README "Validating the 3-D scenarios"), run on the reduced plant, MuJoCo and Pinocchio:
  every check of analysis.validation.study3d is within its stated bound (the bounds and
  why they hold are stated in study3d.BOUNDS; MuJoCo's come from its soft equalities'
  ~1e-2 relative wrench deficit at a fresh state, README "The 3-D MuJoCo plant"), and
  the table discriminates (a 10 um offset of one engine's centre of mass exceeds it).
* three_finger_ball.toml is the hand, turn and squeeze of tests/_fingers3d.py and
  tests/test_fingers3d.py.
* Sign and frame of the grasp wrenches, pinned by physics, not by agreement: on each
  engine the arms' forces on the object add up to m (a - g) (Newton in impulse form over
  each control period, world axes), and the two engines agree.
* The CLI writes validation3d.md, agreement3d.csv/.json, runs3d.csv and loadable run
  folders, exit 0 (3, naming the check, when one exceeds its bound); a bad file (and a
  planar file among 3-D ones) is one line, exit 2, nothing written.
* view: argument errors and the missing optional extra (viser) are one line, exit 2 (no
  server is started here).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import tomllib
from importlib import resources

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

import _fingers3d as fh  # noqa: E402

from closedchain.analysis.config3d import load_scenario_3d  # noqa: E402
from closedchain.analysis.mechanism3d_file import parse_mechanism3d  # noqa: E402
from closedchain.analysis.run3d_files import load_run_3d  # noqa: E402
from closedchain.analysis.validation.study3d import (  # noqa: E402
    MUJOCO_WRENCH,
    Validation3D,
    run_validation_3d,
)
from closedchain.interfaces.cli import main  # noqa: E402

FOLDER = resources.files("closedchain") / "scenarios"
NAMES = ("ur5_box_circle", "three_finger_ball")
SHORT = 0.1  # s of each scenario: enough samples for MuJoCo's fresh-state deficit
#                       to relax (5e-4 s) and for the start offsets to move the chain
FINGERS = (FOLDER / "three_finger_ball.toml").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def validation() -> Validation3D:
    scenarios = {
        name: dataclasses.replace(load_scenario_3d(FOLDER / f"{name}.toml"), duration=SHORT) for name in NAMES
    }
    return run_validation_3d(scenarios)


def test_every_shipped_3d_scenario_agrees_across_the_plants(validation):
    assert validation.plants == ("reduced", "mujoco", "pinocchio")
    assert {r["status"] for r in validation.run_rows()} == {"success"}
    assert all(r["samples"] == round(SHORT / 1e-3) + 1 for r in validation.run_rows())
    checks = validation.checks()
    over = [c.row() for c in checks if c.verdict == "exceeds"]
    assert not over, over
    # n/a only where the quantity does not exist: moments of the point-grasped ball
    assert {(c.scenario, c.quantity) for c in checks if c.verdict == "n/a"} == {
        ("three_finger_ball", "internal_moment_difference_Nm"),
        ("three_finger_ball", "wrench_moment_difference_Nm"),
    }
    per_scenario = {name: sum(c.scenario == name for c in checks) for name in NAMES}
    assert per_scenario == {name: 1 + 2 * 6 + 2 for name in NAMES}  # 15 checks each


def test_the_shipped_ball_is_the_tested_hand():
    """three_finger_ball.toml: the mechanism tables of tests/_fingers3d.TOML, the turn of
    tests/test_fingers3d.py (30 deg about the palm normal in 0.6 s, centre fixed, then 0.1 s
    at rest), 5 N per finger (-5/sqrt(3) N on each tension), the seed, the URDF's 1 N m."""
    scenario = load_scenario_3d(FOLDER / "three_finger_ball.toml")
    assert scenario.mechanism == parse_mechanism3d(tomllib.loads(fh.TOML), source="fh")
    turn = scenario.trajectory
    assert turn.start == turn.end == tuple(fh.CENTRE) and turn.axis == (0.0, 0.0, 1.0)
    assert turn.angle == pytest.approx(math.radians(30.0), abs=1e-15) and turn.duration == 0.6
    assert (scenario.duration, scenario.control_period) == (0.7, 1e-3)
    assert np.allclose(scenario.internal_setpoint, -5.0 / math.sqrt(3.0), rtol=0, atol=1e-15)
    assert all(np.array_equal(seed, fh.SEED) for seed in scenario.seeds())
    assert np.array_equal(scenario.torque_limits(), np.ones(9))


def test_the_table_discriminates(validation):
    """A 10 um shift of MuJoCo's centre of mass (10x its bound) is caught, and only there."""
    name = "ur5_box_circle_mujoco"
    run = validation.runs[name]
    shifted = dataclasses.replace(
        run, result=dataclasses.replace(run.result, com=run.result.com + np.array([1e-5, 0.0, 0.0]))
    )
    changed = dataclasses.replace(validation, runs={**validation.runs, name: shifted})
    over = [(c.scenario, c.compared, c.quantity) for c in changed.checks() if c.verdict == "exceeds"]
    assert over == [("ur5_box_circle", "mujoco vs reduced", "com_difference_m")]


@pytest.mark.parametrize("name", NAMES)
def test_grasp_wrenches_sign_and_frame_pinned_by_newton(validation, name):
    """The arms' forces on the object add up to m (a - g), world axes, on both engines.

    Newton in impulse form over each control period: m (v_{k+1} - v_k) = the integral of
    (sum f + m g), the integral by the trapezoid rule on the reported forces, whose error
    is h^2/12 |f''| in force units (h = 1 ms: 1e-4 F allows |f''| up to 1.2e3 F/s^2;
    measured <= 3e-7 F on both engines; central differences of v instead would carry the
    jerk of the UR5's start, 0.09 N). Tolerance: 1e-4 F (Pinocchio: rigid to rounding),
    MUJOCO_WRENCH F (MuJoCo: its stated wrench bound, the fresh-state deficit; measured
    2e-5 F at the first period). The sum is m |a - g| ~ 2-20 N, so a flipped sign or a
    force in body axes would fail by newtons."""
    mechanism = validation.runs[f"{name}_reduced"].scenario.mechanism
    mass, gravity = mechanism.object.mass, np.array(mechanism.gravity)
    scale = validation.scales(name)["F"]
    for engine, tolerance in (("mujoco", MUJOCO_WRENCH * scale), ("pinocchio", 1e-4 * scale)):
        result = validation.runs[f"{name}_{engine}"].result
        h, velocity = result.control_period, result.com_rate
        forces = sum(result.wrenches[:, piece][:, :3] for piece in mechanism.constraint_slices())
        residual = mass * (velocity[1:] - velocity[:-1]) / h - (forces[1:] + forces[:-1]) / 2 - mass * gravity
        assert np.abs(residual).max() < tolerance, (engine, np.abs(residual).max())
        assert np.linalg.norm(forces, axis=1).min() > 0.9 * mass * 9.81


def test_engines_grasp_wrenches_agree_with_each_other(validation):
    rows = [c for c in validation.checks() if c.compared == "mujoco vs pinocchio"]
    assert {c.verdict for c in rows} <= {"within", "n/a"}
    assert len([c for c in rows if c.verdict == "within"]) == 2 + 1  # UR5: f, m; ball: f


def _write(tmp_path, text, name):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """``closedchain validate`` on 0.1 s of the finger ball: (exit status, out, stderr)."""
    folder = tmp_path_factory.mktemp("validate3d")
    path = _write(folder, FINGERS.replace("duration = 0.7", "duration = 0.1"), "ball.toml")
    out = folder / "out"
    code = main(["validate", str(path), "--out", str(out), "--quiet"])
    return code, out


def test_cli_writes_the_agreement_table(written, capsys):
    code, out = written
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert names == {
        "validation3d.md",
        "agreement3d.csv",
        "agreement3d.json",
        "runs3d.csv",
        "three_finger_ball_reduced",
        "three_finger_ball_mujoco",
        "three_finger_ball_pinocchio",
    }
    with (out / "agreement3d.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    table = json.loads((out / "agreement3d.json").read_text(encoding="utf-8"))
    assert [r["quantity"] for r in rows] == [r["quantity"] for r in table]
    assert list(rows[0]) == [
        "scenario",
        "compared",
        "quantity",
        "unit",
        "value",
        "bound",
        "bound_rule",
        "verdict",
    ]
    assert {r["verdict"] for r in rows} == {"within", "n/a"}
    for row in table:  # a value is a number or null, never NaN
        assert row["value"] is None or np.isfinite(row["value"])
    markdown = (out / "validation3d.md").read_text(encoding="utf-8")
    assert "| mujoco vs pinocchio | wrench_force_difference_N |" in markdown
    mechanism, result = load_run_3d(out / "three_finger_ball_mujoco")
    assert len(result.time) == 101 and mechanism.joint_count == 9


def test_cli_exit_3_names_a_check_over_its_bound(tmp_path, capsys, monkeypatch):
    """A bound tightened below MuJoCo's closure residual (~3e-8 m on the ball): exit 3, one
    error line naming the check, the table still written."""
    from closedchain.analysis.validation import study3d

    monkeypatch.setitem(study3d.BOUNDS, ("mujoco", "closure_error_m"), study3d.Bound(1e-12))
    path = _write(tmp_path, FINGERS.replace("duration = 0.7", "duration = 0.05"), "ball.toml")
    out = tmp_path / "out"
    assert main(["validate", str(path), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: three_finger_ball: mujoco closure_error_m = ") and "\n" not in err
    assert "exceeds its bound 1e-12" in err, err
    assert (out / "validation3d.md").is_file()


#: (replace this, with that) in the finger file -> words the one line must hold.
BAD = [
    (("thumb = [0.0, 0.25, 1.3]", "thumb = [0.0, 0.25]"), ["ik_seed thumb", "3 angles"]),
    (("end = [0.0, 0.0, 0.06]", "end = [0.0, 0.0, 0.6]"), ["desired path at t =", "thumb"]),
    (('kind = "line_turn"', 'kind = "spiral"'), ["[trajectory] kind = 'spiral'"]),
]


@pytest.mark.parametrize("change, words", BAD, ids=[w[0] for _, w in BAD])
def test_bad_3d_file_is_one_line_exit_2_nothing_written(tmp_path, capsys, change, words):
    assert change[0] in FINGERS
    bad = _write(tmp_path, FINGERS.replace(*change), "bad.toml")
    out = tmp_path / "out"
    code = main(["validate", str(bad), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and err.startswith(f"error: {bad}"), err
    assert all(word in err for word in words), err
    assert not out.exists()


def test_planar_among_3d_files_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "validate",
            str(FOLDER / "dual_arm_box.toml"),
            str(FOLDER / "three_finger_ball.toml"),
            "--out",
            str(out),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "a planar scenario among 3-D ones" in err, err
    assert not out.exists()


def test_view_without_viser_names_the_extra(written, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser -> ImportError
    code = main(["view", str(written[1] / "three_finger_ball_reduced"), "--port", "8123"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "pip install 'closedchain[viewer]'" in err, err


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--port", "0"], ["--port 0", "1 to 65535"]),
        (["--port", "70000"], ["--port 70000", "1 to 65535"]),
        ([], ["not a 3-D run folder", "scenario.toml"]),
    ],
)
def test_view_argument_errors(tmp_path, capsys, argv, words):
    code = main(["view", str(tmp_path), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and all(w in err for w in words), err


def test_view_needs_a_run_folder(capsys):
    with pytest.raises(SystemExit) as info:
        main(["view"])
    assert info.value.code == 2
    assert "run_dir" in capsys.readouterr().err
