"""Every shipped scenario file: it loads, round-trips through TOML, passes the pre-run
checks, derives the relative degrees the controller needs, and runs.

The scenarios (``closedchain/scenarios/*.toml``) cover the paper's five-bar (line,
circle, and the sweep's copy of the line), heavy links with arm-joint outputs, a rigid
box held by two rigid grasps, a disc held by three pinned fingers and a biped stance.
The round trip ``parse_scenario(tomllib.loads(dump_scenario(s))) == s`` compares the
frozen dataclasses field by field (mechanism with every link, object, grasp; outer loop
poles and gains; trajectory; run settings). A programmatic scenario adds the keys no
shipped file uses (self-motion joints and their poles, per-channel gains, joint limits).
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from _mechanisms import CASES
from closedchain.analysis.config import dump_scenario, is_3d_document, load_scenario, parse_scenario
from closedchain.analysis.path_checks import check_scenario
from closedchain.analysis.scenario import Scenario, run_scenario
from closedchain.control import ChannelKind, OuterLoop
from closedchain.model.mechanism import Arm
from closedchain.trajectories import Line, Turning

FOLDER = resources.files("closedchain") / "scenarios"
#: The planar files (the 3-D ones, an [[arm]] from a URDF, are tests/test_scenario3d.py's).
FILES = sorted(
    p.name
    for p in FOLDER.iterdir()
    if p.name.endswith(".toml") and not is_3d_document(tomllib.loads(p.read_text()))
)
EXPECTED = {
    "paper_line.toml",
    "paper_circle.toml",
    "sweep_line.toml",
    "heavy_five_bar.toml",
    "dual_arm_box.toml",
    "three_finger_disc.toml",
    "biped_stance.toml",
}
SHORT_PERIODS = 20  # control periods of the short run


def _load(name) -> Scenario:
    return load_scenario(FOLDER / name)


def _degrees_expected(controller):
    return tuple(1 if c.kind is ChannelKind.INTERNAL else 3 for c in controller.system.channels)


def test_every_expected_scenario_is_shipped():
    assert EXPECTED <= set(FILES), sorted(EXPECTED - set(FILES))


@pytest.mark.parametrize("name", FILES)
def test_scenario_loads_and_round_trips(name):
    """The file loads; its dump reads back to an equal scenario, and the dump is a
    fixed point (dumping the read-back scenario gives the same text)."""
    scenario = _load(name)
    text = dump_scenario(scenario)
    again = parse_scenario(tomllib.loads(text))
    assert again == scenario
    assert dump_scenario(again) == text


def test_the_round_trip_comparison_is_not_vacuous():
    """Scenario equality sees a link's mass, a grasp's angle, a pole and the duration."""
    scenario = _load("dual_arm_box.toml")
    document = tomllib.loads(dump_scenario(scenario))
    for table, change in (
        ("arm", lambda d: d["arm"][0]["links"][2].update(mass=1.5)),
        ("grasp", lambda d: d["grasp"][1].update(angle=3.0)),
        (
            "controller",
            lambda d: d["controller"].update(position_poles=[[-11.0, 0.0], [-86.67, 50.0], [-86.67, -50.0]]),
        ),
        ("simulation", lambda d: d["simulation"].update(duration=2.0)),
    ):
        changed = tomllib.loads(dump_scenario(scenario))
        change(changed)
        assert parse_scenario(changed) != scenario, table
    assert parse_scenario(document) == scenario


@pytest.mark.parametrize("name", FILES)
def test_scenario_passes_the_checks_and_has_the_relative_degrees(name):
    """check_scenario (start and every control sample of the desired path: reach,
    reference, cond(Phi) at rest, joint limits) passes; every motion and self-motion output
    has relative degree 3 and every internal output 1, counting the actuators; the
    controller's model is the plant's apart from the declared nominal values."""
    scenario = _load(name)
    check_scenario(scenario)
    controller = scenario.controller()
    degrees = controller.linearization.relative_degrees
    assert degrees == _degrees_expected(controller)
    assert len(degrees) == scenario.mechanism.joint_count
    assert sum(d == 1 for d in degrees) == scenario.mechanism.internal_count
    nominal = scenario.nominal_mass if scenario.nominal_mass is not None else scenario.mechanism.object.mass
    assert controller.system.mechanism.object.mass == nominal


@pytest.mark.parametrize("name", FILES)
def test_scenario_runs_briefly_on_the_reduced_plant(name):
    """A short run (20 control periods) of the scenario as written succeeds: finite
    results, the torque limit respected, the start at rest at the file's pose, and the
    metrics JSON-ready with the derived relative degrees per output."""
    scenario = _load(name)
    short = dataclasses.replace(scenario, duration=SHORT_PERIODS * scenario.control_period)
    run = run_scenario(short)
    result, metrics = run.result, run.metrics
    assert result.success, result.message
    assert metrics["status"] == "success"
    assert len(result.time) == SHORT_PERIODS + 1
    assert np.all(np.isfinite(result.table()))
    np.testing.assert_allclose(result.pose[0], scenario.initial_position, atol=1e-12)
    np.testing.assert_allclose(result.pose_rate[0], 0.0, atol=1e-12)
    assert np.abs(result.torque).max() <= np.max(scenario.torque_limit)
    json.dumps(metrics)
    controller = scenario.controller()
    assert metrics["relative_degrees"] == dict(
        zip((c.name for c in controller.system.channels), _degrees_expected(controller))
    )


def test_sweep_line_is_the_paper_line():
    """The sweep's file carries the paper line's tables (and a [sweep] table that the
    scenario ignores)."""
    line, sweep = _load("paper_line.toml"), _load("sweep_line.toml")
    assert dataclasses.replace(sweep, name=line.name) == line
    assert "sweep" in tomllib.loads((FOLDER / "sweep_line.toml").read_text())


def _redundant_scenario() -> Scenario:
    """The 4-R box with self-motion joints, per-channel poles and gains, self-motion poles
    and joint limits: the keys no shipped file sets."""
    mechanism = CASES["redundant_box"][0]()
    limited = dataclasses.replace(mechanism.arms[0], joint_limits=((-3.0, 3.0),) * 4)
    mechanism = dataclasses.replace(mechanism, arms=(limited, mechanism.arms[1]))
    assert isinstance(limited, Arm)
    loop = OuterLoop(
        position_poles=((-5.0, -20.0 + 10j, -20.0 - 10j), (-6.0, -30.0, -31.0), (-7.0, -8.0, -9.0)),
        force_gain=(100.0, 200.0, 300.0),
        self_motion_poles=(-11.0, -12.0 + 1j, -12.0 - 1j),
    )
    return Scenario(
        name="redundant_box",
        mechanism=mechanism,
        outer_loop=loop,
        trajectory=Turning(Line((0.0, 0.55), (0.05, 0.6), 1.0, "minimum_jerk"), 0.1, 0.2, 1.0),
        initial_position=(-0.005, 0.545, 0.08),
        duration=0.5,
        force_setpoint=(-10.0, 0.0, 0.0),
        initial_self_motion=(1.9, 1.25),
        self_motion_setpoint=(1.93, 1.22),
        torque_limit=(80.0,) * 8,
        rk4_substeps=2,
        method="rk4",
    )


def test_a_redundant_scenario_round_trips_and_runs():
    scenario = _redundant_scenario()
    text = dump_scenario(scenario)
    again = parse_scenario(tomllib.loads(text))
    assert again == scenario
    document = tomllib.loads(text)
    assert document["controller"]["self_motion_poles"] == [[-11.0, 0.0], [-12.0, 1.0], [-12.0, -1.0]]
    assert document["simulation"]["initial_self_motion"] == [1.9, 1.25]
    check_scenario(again)
    controller = again.controller()
    assert controller.linearization.relative_degrees == (3, 3, 3, 1, 1, 1, 3, 3)
    # one limit for the run: run_metrics fails on per-joint limits (xfail in
    # test_plant_and_metrics::test_run_metrics_with_a_torque_limit_per_joint)
    run = run_scenario(
        dataclasses.replace(again, duration=SHORT_PERIODS * again.control_period, torque_limit=80.0)
    )
    assert run.result.success, run.result.message
    np.testing.assert_allclose(run.result.theta[0, [0, 4]], [1.9, 1.25], atol=1e-12)


@pytest.mark.parametrize(
    "trajectory",
    [
        "FigureEight((0.5, 1.55), 0.2, 0.1, 4.0)",
        "Hold((0.5, 1.5))",
        "Turning(Circle((0.5, 1.55), 0.25, 2.0, 0.3, -1), 0.0, 0.2, 1.0, 'constant')",
    ],
)
def test_every_trajectory_kind_round_trips(trajectory):
    """The file format covers every shipped trajectory kind (FigureEight had none), with
    every parameter: dump -> parse gives an equal trajectory, so an equal scenario."""
    from closedchain.trajectories import Circle, FigureEight, Hold  # noqa: F401 - eval

    base = load_scenario(resources.files("closedchain") / "scenarios" / "paper_circle.toml")
    scenario = dataclasses.replace(base, trajectory=eval(trajectory))
    again = parse_scenario(tomllib.loads(dump_scenario(scenario)))
    assert again.trajectory == scenario.trajectory
    assert again == scenario


def test_the_checks_are_still_importable_from_the_scenario_module():
    """The pre-run checks moved to analysis.path_checks; user code importing them from
    analysis.scenario (as the bring-your-own-mechanism tutorial does) keeps working."""
    import closedchain.analysis.path_checks as path_checks
    import closedchain.analysis.scenario as scenario_module

    for name in ("check_scenario", "check_path", "check_start", "check_start_torques", "check_joint_limits"):
        assert getattr(scenario_module, name) is getattr(path_checks, name)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        scenario_module.nope  # noqa: B018
