"""The actuator loss found from a residual, not told (issue 11, section 4, the optional item).

The runs are the shipped ``paper_circle_actuator_loss.toml`` (joint 3, ``right.1``, lost at
0.8 s) with ``detect = "residual"``, cut short as in ``test_actuator_loss.py``, and the
plain ``paper_circle.toml`` (no failure) with the detector for the false-alarm checks.
Claims, each with its own reference:

* the residual's signature of joint j is column j of Phi's motion rows: checked against a
  central finite difference of the model's y'' (the normal coordinates) in tau;
* no alarm on a healthy run, exact model and +/-50 % object mass error (threshold 8 N m),
  and the detector's own torque integrator *is* the plant's (equal to 1e-9 N m: the same
  clip of the same sum), so before an alarm the law is the paper's law;
* zero mode: the first residual after the failure already holds the torque jump, so the
  alarm fires after exactly ``consecutive`` samples; stuck mode (threshold 2 N m, below
  a 50 % mass error's residual: see the module docstring): within the 50-sample window;
  the right joint (its single-joint misfit under 1 %, the others' over 10 %) and mode;
* after the alarm the motion error follows the designed error dynamics from the switch
  state, within the bound the declared-switch test uses (design + 10 % + 1 urad).
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest
from test_actuator_loss import _designed_error

from closedchain.analysis.actuator_loss import SETTLE_S
from closedchain.analysis.config import load_scenario, parse_scenario, scenario_document
from closedchain.analysis.scenario import run_scenario
from closedchain.control.failure_detection import (DetectingFailoverController,
                                                   ResidualDetection)
from closedchain.interfaces.cli import main
from closedchain.model.statics import assemble
from closedchain.simulation import simulate

SCENARIOS = resources.files("closedchain") / "scenarios"
TEXT = (SCENARIOS / "paper_circle_actuator_loss.toml").read_text()
DEAD = 2                # right.1


def _scenario(duration: float, *, mode: str = "zero", threshold: float | None = None):
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    detection = ResidualDetection() if threshold is None else ResidualDetection(threshold)
    return dataclasses.replace(scenario, duration=duration, failure_detection=detection,
                               actuator_failure=dataclasses.replace(scenario.actuator_failure,
                                                                    mode=mode))


@pytest.fixture(scope="module")
def runs():
    """zero (default threshold, to 1.2 s: the settling window and 0.1 s beyond) and stuck
    (threshold 2 N m, to 0.9 s as the declared test's stuck run)."""
    return {"zero": run_scenario(_scenario(1.2)),
            "stuck": run_scenario(_scenario(0.9, mode="stuck", threshold=2.0))}


def test_the_residual_signature_is_phi_motion_rows():
    """d(y'')/d(tau) by central differences (tau enters y'' affinely: the step's size
    does not matter beyond rounding; 1 N m against torques of tens) equals Phi's rows."""
    scenario = load_scenario(SCENARIOS / "paper_circle.toml")
    controller = scenario.controller()
    lin, system = controller.linearization, controller.system
    q, _ = assemble(system.mechanism, (0.6, 1.5), ())
    rng = np.random.default_rng(5)
    x = np.concatenate([q, rng.normal(0, 0.5, 4), rng.normal(0, 30, 4)])
    accel = lin.layout.third[:, 2]
    columns = []
    for j in range(4):
        step = np.zeros(12)
        step[8 + j] = 1.0
        columns.append((lin.normal_coordinates(x + step)[accel]
                        - lin.normal_coordinates(x - step)[accel]) / 2.0)
    phi = lin.Phi(x)[system.third_order]
    np.testing.assert_allclose(np.array(columns).T, phi, rtol=1e-7, atol=1e-9 * np.abs(phi).max())


@pytest.mark.parametrize("mass", [10.0, 15.0, 5.0])
def test_no_false_alarm_on_a_healthy_run(mass):
    """The plain circle (no failure) with the detector, exact and +/-50 % object mass
    (the controller's nominal 10 kg); 1 s: 0.7 s armed, past the start's transient."""
    base = load_scenario(SCENARIOS / "paper_circle.toml")
    plant_model = dataclasses.replace(base.mechanism, object=dataclasses.replace(
        base.mechanism.object, mass=mass))
    scenario = dataclasses.replace(base, mechanism=plant_model, nominal_mass=10.0)
    plant, controller = scenario.build()
    detector = DetectingFailoverController(controller, ResidualDetection())
    result = simulate(plant, detector, initial_position=scenario.initial_position,
                      duration=1.0, initial_torques=scenario.initial_torques)
    memories = result.controller_memory
    assert memories[-1].detected is None
    statistic = np.array([m.statistic for m in memories])
    armed = np.isfinite(statistic)
    assert armed.sum() >= 600
    assert np.max(statistic[armed]) < 0.5 * ResidualDetection().threshold
    if mass == 10.0:             # exact model: only the trapezoid's O(h^2) and rounding
        assert np.max(statistic[armed]) < 1e-3
    # the detector's commanded torque (memory k is for sample k + 1) is the plant's
    commanded = np.array([m.tau for m in memories[:-1]])
    np.testing.assert_allclose(commanded, result.torque[1:], rtol=0, atol=1e-9)


def test_zero_mode_is_found_after_consecutive_samples_on_the_right_joint(runs):
    found = runs["zero"].result.controller_memory[-1].detected
    detection = runs["zero"].metrics["actuator_failure"]["detection"]
    assert found is not None and detection["joint_correct"] and detection["mode_correct"]
    assert found.joint == "right.1" and found.mode == "zero" and found.torque == 0.0
    assert detection["delay_samples"] == ResidualDetection().consecutive
    assert found.first == pytest.approx(0.801, abs=1e-12)     # the first residual after it
    misfit = np.array(found.misfit)
    assert misfit[DEAD] < 1e-2 and np.all(np.delete(misfit, DEAD) > 0.1)


def test_stuck_mode_is_found_within_the_window_with_its_torque(runs):
    run = runs["stuck"]
    found = run.result.controller_memory[-1].detected
    detection = run.metrics["actuator_failure"]["detection"]
    assert found is not None and found.joint == "right.1" and found.mode == "stuck"
    assert 0 < detection["delay_samples"] <= ResidualDetection().window
    held = run.result.torque[-1, DEAD]
    assert abs(held) > 10.0                                     # not a zero in disguise
    assert found.torque == pytest.approx(held, abs=1.0)        # half the threshold
    misfit = np.array(found.misfit)
    assert misfit[DEAD] < 1e-2 and np.all(np.delete(misfit, DEAD) > 0.1)


@pytest.mark.parametrize("name", ["zero", "stuck"])
def test_after_the_alarm_the_run_tracks_its_designed_error_dynamics(runs, name):
    """The declared test's bound, from the alarm's sample (the error state there includes
    the few samples the paper's law ran on a dead joint)."""
    run = runs[name]
    found = run.result.controller_memory[-1].detected
    at_alarm = dataclasses.replace(run, scenario=dataclasses.replace(
        run.scenario, actuator_failure=dataclasses.replace(run.scenario.actuator_failure,
                                                           time=found.time)))
    times, predicted, measured = _designed_error(at_alarm)
    assert np.max(measured) <= 1.1 * np.max(predicted) + 1e-6
    later = times >= SETTLE_S - 1e-12
    if later.any():
        assert np.max(measured[later]) <= 1.1 * np.max(predicted[later]) + 1e-6
    result = run.result
    assert result.success, result.message
    assert run.metrics["actuator_failure"]["kept_internal"] == ["FIx"]
    assert not result.internal_controlled[result.time >= found.time - 1e-9, 1].any()
    assert result.internal_controlled[result.time < found.time - 1e-9].all()


def test_the_detector_round_trips():
    scenario = _scenario(2.0, threshold=2.0)
    assert parse_scenario(scenario_document(scenario)) == scenario


def _edit(extra: str) -> str:
    return TEXT.replace("switch = true", "switch = true\n" + extra)


BAD = [
    ("threshold", _edit('detect = "residual"\nthreshold = -1'),
     ["[actuator_failure] threshold = -1", "positive"]),
    ("consecutive", _edit('detect = "residual"\nconsecutive = 0'),
     ["[actuator_failure] consecutive = 0", ">= 1"]),
    ("armed after the failure", _edit('detect = "residual"\narmed_after = 0.9'),
     ["[actuator_failure] armed_after = 0.9 s", "at most the failure time 0.8 s"]),
    ("key without detect", _edit("threshold = 3"),
     ["[actuator_failure] threshold = 3", 'detect = "residual"']),
    ("detect", _edit('detect = "magic"'), ["[actuator_failure] detect = 'magic'", "'residual'"]),
    ("no switch", TEXT.replace("switch = true", 'switch = false\ndetect = "residual"'),
     ['[actuator_failure] detect = "residual"', "switch = true"]),
]


@pytest.mark.parametrize("text, words", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_detector_gets_one_line_and_exit_2(tmp_path, capsys, text, words):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert not out.exists()
