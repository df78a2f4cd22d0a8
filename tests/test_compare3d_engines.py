"""The 3-D baselines on the engines' plants (MuJoCo, Pinocchio) and ``compare FILE3D
--plant``.

The QP baseline (torques held over the period through
:class:`~closedchain.simulation.torque_hold.TorqueHoldPlant`, which writes the engine
data's torque state) runs on the UR5 box circle, shortened to 0.05 s, on the reduced
plant and on both engines. Its commands are a function of the sampled state only, so
the engines' runs differ from the reduced one by what the engines differ by under the
paper's controller: the bounds are ``validate``'s (analysis.validation.study3d.BOUNDS,
each justified there): Pinocchio (rigid constraints, the same equations, RK4 on the Lie
group) 1e-9 m, 1e-8 rad, 1e-8 of the run's force / torque scales; MuJoCo (soft welds: a
2e-2 fresh-state wrench deficit) 1 um, 1e-5 rad, 2e-2 F, 1e-2 T.
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.comparison.study3d import CONTROLLERS_3D, run_controller_3d
from closedchain.analysis.config3d import load_scenario_3d
from closedchain.analysis.scenario3d import ScenarioRun3D
from closedchain.analysis.validation.study3d import Validation3D
from closedchain.interfaces.cli import main

FOLDER = resources.files("closedchain") / "scenarios"
UR5 = (FOLDER / "ur5_box_circle.toml").read_text()
ENGINES = tuple(e for e in ("pinocchio", "mujoco") if importlib.util.find_spec(e) is not None)
pytestmark = pytest.mark.skipif(len(ENGINES) < 2, reason="needs mujoco and pinocchio")


@pytest.fixture(scope="module")
def qp_runs(tmp_path_factory):
    path = tmp_path_factory.mktemp("ur5") / "ur5_box_circle.toml"
    path.write_text(UR5, encoding="utf-8")
    scenario = dataclasses.replace(load_scenario_3d(path), duration=0.05)
    runs = {
        plant: run_controller_3d(scenario, "optimal_load", plant=plant) for plant in ("reduced", *ENGINES)
    }
    return scenario, runs


def test_qp_on_the_engines_agrees_with_the_reduced_plant(qp_runs):
    scenario, runs = qp_runs
    for plant, run in runs.items():
        assert run.result.success, (plant, run.result.message)
        assert len(run.result.time) == 51  # 0.05 s at 1 ms
    # The torque state the engines held is the commanded one, clipped (the QP keeps it
    # inside the limits): it equals the reduced run's up to the state differences.
    validation = Validation3D(
        {
            f"ur5_{plant}": ScenarioRun3D(scenario, run.result, run.metrics, plant)
            for plant, run in runs.items()
        },
        ("ur5",),
        ("reduced", *ENGINES),
    )
    checks = validation.checks()
    assert len(checks) == 1 + 6 * len(ENGINES) + 2
    failed = [(c.compared, c.quantity, c.value, c.bound) for c in checks if c.verdict == "exceeds"]
    assert not failed, failed
    # Not vacuous: the baseline's wrenches and torques are tens of N / N m here.
    scales = validation.scales("ur5")
    assert scales["F"] > 10.0 and scales["T"] > 10.0
    pinocchio = runs["pinocchio"].result
    assert np.abs(pinocchio.torque - runs["reduced"].result.torque).max() <= 1e-8 * scales["T"]


SHORT = UR5.replace("duration = 2.0\ncontrol_period = 0.001", "duration = 0.01\ncontrol_period = 0.002")


def test_compare_runs_on_the_plant_asked_for(tmp_path, capsys):
    path = tmp_path / "ur5_short.toml"
    path.write_text(SHORT, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["compare", str(path), "--out", str(out), "--quiet", "--plant", "pinocchio"]) == 0, (
        capsys.readouterr().err
    )
    assert "pinocchio plant" in capsys.readouterr().out
    with (out / "comparison.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == list(CONTROLLERS_3D)
    assert all(r["status"] in ("success", "out_of_tolerance") for r in rows)
    assert "the Pinocchio plant" in (out / "comparison.md").read_text()


def test_compare_plant_without_a_file_is_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["compare", "--out", str(out), "--plant", "mujoco", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--plant mujoco without a scenario file" in err, err
    assert not out.exists()
