"""`closedchain validate`: three plants agree; the link-mass study shows what it claims.

The thresholds on agreement are the issue's: position difference after 0.5 s
below 1e-5 m and interaction-force difference after 0.1 s below 0.5 N at
1e-3 kg links, closure error below 1e-5 m. They hold because the only physics
the reduced model lacks is the links' 1e-3 kg (1e-4 of the object): the
engines' own tests show the differences scale linearly with link mass.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from closedchain.interfaces.cli import main

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def validation(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation") / "out"
    assert main(["validate", "--out", str(out), "--quiet"]) == 0
    with open(out / "agreement.csv") as handle:
        agreement = list(csv.DictReader(handle))
    with open(out / "link_mass.csv") as handle:
        link_mass = list(csv.DictReader(handle))
    return out, agreement, link_mass


def test_files(validation):
    out, agreement, link_mass = validation
    assert {(r["path"], r["plant"]) for r in agreement} == {
        (p, k) for p in ("line", "circle") for k in ("reduced", "mujoco", "pinocchio")
    }
    assert len(link_mass) == 10
    for name in ("line_mujoco", "circle_pinocchio"):
        with open(out / name / "timeseries.csv") as handle:
            assert handle.readline().strip().endswith(",closure_error")
        assert json.loads((out / name / "metrics.json").read_text())["link_mass_kg"] == 1e-3
    report = (out / "validation.md").read_text()
    assert "mujoco vs pinocchio" in report
    for figure in ("overlay_line.png", "overlay_circle.png", "link_mass_study.png"):
        assert f"figures/{figure}" in report and (out / "figures" / figure).is_file()


def test_engines_agree_with_the_reduced_model(validation):
    _, agreement, _ = validation
    for row in agreement:
        if row["plant"] == "reduced":
            continue
        assert float(row["position_difference_after_0.5s_m"]) < 1e-5, row
        assert float(row["force_difference_after_0.1s_N"]) < 0.5, row
        assert float(row["max_closure_error_m"]) < 1e-5, row
        reduced = next(r for r in agreement if r["path"] == row["path"] and r["plant"] == "reduced")
        assert row["saturated_joints"] == reduced["saturated_joints"]
        np.testing.assert_allclose(
            np.array(row["peak_torque_Nm"].split(), float),
            np.array(reduced["peak_torque_Nm"].split(), float),
            atol=0.5,
        )


def test_the_two_engines_agree_with_each_other_far_better(validation):
    """Both engines carry the same 1e-3 kg links, so their difference is not link mass but
    how each closes the loop: Pinocchio's constraint is rigid, MuJoCo's a stiff spring-damper
    (solref = 5 timesteps, see mujoco_plant.SOLREF_STEPS) whose lag moves the object by
    ~4e-7 m after 0.5 s (measured 3.6e-7 m on the line, 4.5e-7 m on the circle); bound
    1e-6 m, and at most a fifth of their common difference to the massless reduced model
    (measured 8e-6 m on the line, 3.6e-6 m on the circle: ratios 1/22 and 1/8)."""
    out, agreement, _ = validation
    for path in ("line", "circle"):
        a = np.loadtxt(out / f"{path}_mujoco" / "timeseries.csv", delimiter=",", skiprows=1)
        b = np.loadtxt(out / f"{path}_pinocchio" / "timeseries.csv", delimiter=",", skiprows=1)
        late = a[:, 0] >= 0.5
        between = np.linalg.norm(a[late, 1:3] - b[late, 1:3], axis=1).max()
        to_reduced = float(
            next(r for r in agreement if r["path"] == path and r["plant"] == "mujoco")[
                "position_difference_after_0.5s_m"
            ]
        )
        assert between < 1e-6
        assert between < 0.2 * to_reduced


def test_link_mass_study(validation):
    _, agreement, rows = validation
    for path in ("line", "circle"):
        mine = [r for r in rows if r["path"] == path]
        mass = np.array([float(r["link_mass_kg"]) for r in mine])
        tracking = np.array([float(r["tracking_rms_after_0.5s_m"]) for r in mine])
        force = np.array([float(r["force_error_max_after_0.5s_N"]) for r in mine])
        assert np.all(np.diff(mass) > 0)
        assert np.all(np.diff(tracking) > 0) and np.all(np.diff(force) > 0), (tracking, force)
        # At 1e-3 kg the study's run IS the MuJoCo agreement run (same scenario, engine and
        # link mass, run separately): the same numbers to the CSV's printing precision;
        # and it tracks as the reduced model does (the 8 um gap of the agreement table is
        # < 1 % of the ~1 mm tracking error, so 5 %).
        engine = next(r for r in agreement if r["path"] == path and r["plant"] == "mujoco")
        reduced = next(r for r in agreement if r["path"] == path and r["plant"] == "reduced")
        for key in (
            "tracking_max_after_0.5s_m",
            "position_difference_after_0.5s_m",
            "force_difference_after_0.1s_N",
        ):
            assert float(mine[0][key]) == pytest.approx(float(engine[key]), rel=1e-9), key
        assert float(reduced["tracking_max_after_0.5s_m"]) == pytest.approx(
            float(mine[0]["tracking_max_after_0.5s_m"]), rel=0.05
        )
        # Beyond ~0.1 kg the unmodelled link weight dominates and the errors grow linearly
        # with it (the offset of a loop without integral action is proportional to the
        # unmodelled force): doubling 1 -> 2 kg doubles them within 10 %.
        one, two = np.flatnonzero(mass == 1.0)[0], np.flatnonzero(mass == 2.0)[0]
        assert tracking[two] / tracking[one] == pytest.approx(2.0, rel=0.1)
    # Regression bands around the measured table (validation.md), so a change shows:
    # circle RMS tracking after 0.5 s at 2 kg links 5.4 mm, line max F_I error after 0.5 s 99 N.
    circle_2kg = next(r for r in rows if r["path"] == "circle" and float(r["link_mass_kg"]) == 2.0)
    line_2kg = next(r for r in rows if r["path"] == "line" and float(r["link_mass_kg"]) == 2.0)
    assert 4.5e-3 < float(circle_2kg["tracking_rms_after_0.5s_m"]) < 6.5e-3
    assert 80.0 < float(line_2kg["force_error_max_after_0.5s_N"]) < 120.0
