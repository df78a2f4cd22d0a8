"""The actuator loss found from a residual, not told (issue 11, section 4, the optional item).

The runs are the shipped ``paper_circle_actuator_loss.toml`` (joint 3, ``right.1``, lost at
0.8 s) with ``detect = "residual"`` and the default detector (momentum-style observer, T =
10 ms, threshold 3.4 N m), cut short as in ``test_actuator_loss.py``, and the plain
``paper_circle.toml`` (no failure) for the false-alarm checks. Claims, each with its own
reference:

* the residual's signature of joint j is column j of Phi's motion rows: checked against a
  central finite difference of the model's y'' (the normal coordinates) in tau;
* the observer follows a known constant torque disturbance with the lag 1 / (1 + s T):
  the single-joint fit of its residual is d (1 - exp(-(t - t0) / T));
* no alarm on a healthy run, exact model (and the detector's own torque integrator *is*
  the plant's, to 1e-9 N m), and on the user's plant: sensor noise, a 2 ms input delay
  and +/-50 % object mass error, with the stated margin (peak <= threshold / 1.25);
* zero mode: the first sample over the threshold is where the lagged jump crosses it
  (the jump read from the unfiltered residual of the same run), the alarm within 5 ms;
  stuck mode within 80 ms with its held torque; the right joint, mode and onset;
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
from closedchain.control.failure_detection import (
    DetectingFailoverController,
    ResidualDetection,
    motion_residual,
    single_joint_fit,
)
from closedchain.interfaces.cli import main
from closedchain.model.statics import assemble
from closedchain.simulation import simulate
from closedchain.simulation.noise import SensorNoise

SCENARIOS = resources.files("closedchain") / "scenarios"
TEXT = (SCENARIOS / "paper_circle_actuator_loss.toml").read_text()
DEAD = 2  # right.1
DEFAULT = ResidualDetection()
#: The README's noise of the sensor-noise study: 1e-5 rad, 1e-4 rad/s.
NOISE = SensorNoise(angle_std=1e-5, rate_std=1e-4, seed=0)
#: The stated margin of the default threshold over the worst healthy peak.
MARGIN = 1.25


def _scenario(duration: float, *, mode: str = "zero", threshold: float | None = None):
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    detection = DEFAULT if threshold is None else ResidualDetection(threshold)
    return dataclasses.replace(
        scenario,
        duration=duration,
        failure_detection=detection,
        actuator_failure=dataclasses.replace(scenario.actuator_failure, mode=mode),
    )


@pytest.fixture(scope="module")
def runs():
    """zero (to 1.2 s: the settling window and 0.1 s beyond) and stuck (to 0.95 s: its
    alarm comes about 70 ms after the failure), both with the default detector."""
    return {"zero": run_scenario(_scenario(1.2)), "stuck": run_scenario(_scenario(0.95, mode="stuck"))}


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
        columns.append(
            (lin.normal_coordinates(x + step)[accel] - lin.normal_coordinates(x - step)[accel]) / 2.0
        )
    phi = lin.Phi(x)[system.third_order]
    np.testing.assert_allclose(np.array(columns).T, phi, rtol=1e-7, atol=1e-9 * np.abs(phi).max())


def _healthy(mass: float, *, noisy: bool, duration: float):
    """The plain circle with the default detector, object mass ``mass`` kg against the
    controller's nominal 10 kg; noisy: the sensor noise and a 2 ms input delay."""
    base = load_scenario(SCENARIOS / "paper_circle.toml")
    plant_model = dataclasses.replace(
        base.mechanism, object=dataclasses.replace(base.mechanism.object, mass=mass)
    )
    scenario = dataclasses.replace(base, mechanism=plant_model, nominal_mass=10.0)
    plant, controller = scenario.build()
    detector = DetectingFailoverController(controller, DEFAULT)
    samples = int(round(duration / scenario.control_period)) + 1
    return simulate(
        plant,
        detector,
        initial_position=scenario.initial_position,
        duration=duration,
        initial_torques=scenario.initial_torques,
        input_delay=0.002 if noisy else 0.0,
        measurement_noise=NOISE.samples(samples, 4) if noisy else None,
    )


def test_no_false_alarm_on_the_exact_model_and_the_integrator_is_the_plants():
    """Exact model, no noise: only the trapezoid's O(h^2) and rounding (1 s: 0.7 s armed)."""
    result = _healthy(10.0, noisy=False, duration=1.0)
    memories = result.controller_memory
    assert memories[-1].detected is None
    statistic = np.array([m.statistic for m in memories])
    armed = np.isfinite(statistic)
    assert armed.sum() >= 600
    assert np.max(statistic[armed]) < 1e-3
    # the detector's commanded torque (memory k is for sample k + 1) is the plant's
    commanded = np.array([m.tau for m in memories[:-1]])
    np.testing.assert_allclose(commanded, result.torque[1:], rtol=0, atol=1e-9)


@pytest.mark.parametrize("mass", [15.0, 5.0])
def test_no_false_alarm_on_a_noisy_delayed_mis_modelled_run(mass):
    """The whole 2 s path with noise, a 2 ms delay and +/-50 % mass: no alarm, and the
    peak leaves the stated margin (the default threshold is MARGIN x the worst peak)."""
    result = _healthy(mass, noisy=True, duration=2.0)
    memories = result.controller_memory
    assert memories[-1].detected is None
    statistic = np.array([m.statistic for m in memories])
    armed = np.isfinite(statistic)
    assert armed.sum() >= 1600
    assert np.max(statistic[armed]) <= DEFAULT.threshold / MARGIN


class _Disturbed:
    """A plant whose joint ``joint`` gets ``torque`` N m more than it is commanded from
    ``time`` s on (its torque state jumps there and integrates u as before): a known
    constant torque disturbance the controller does not see."""

    def __init__(self, plant, joint: int, torque: float, time: float):
        self.plant, self.joint, self.torque, self.time = plant, joint, torque, time
        self.model, self.torque_limit = plant.model, plant.torque_limit
        self.reports_closure = plant.reports_closure

    def reset(self, q, pose, tau):
        return [self.plant.reset(q, pose, tau), 0.0]

    def step(self, data, u, period):
        self.plant.step(data[0], u, period)
        before, data[1] = data[1], data[1] + period
        if before < self.time - 1e-9 <= data[1]:
            tau = np.array(data[0].tau, dtype=float)
            tau[self.joint] += self.torque
            data[0].tau = tau

    def observe(self, data):
        return self.plant.observe(data[0])


def test_the_observer_follows_a_constant_disturbance_with_its_first_order_lag():
    """left.2 gets 5 N m more from 0.5 s: the joint's single-joint fit of the observer
    residual's change since 0.5 s is 5 (1 - exp(-(t - 0.5) / T)). Tolerance: A_j moves
    along the path while the lag averages it over ~T; bounded by its relative change over
    3 T (measured on this run) times d, plus 1e-3 N m (the exact model's residual)."""
    scenario = load_scenario(SCENARIOS / "paper_circle.toml")
    plant, controller = scenario.build()
    joint, torque, t0 = 1, 5.0, 0.5
    detector = DetectingFailoverController(controller, ResidualDetection(threshold=1e3))
    result = simulate(
        _Disturbed(plant, joint, torque, t0),
        detector,
        initial_position=scenario.initial_position,
        duration=0.6,
        initial_torques=scenario.initial_torques,
    )
    memories, time = result.controller_memory, result.time
    assert memories[-1].detected is None
    lin, system = controller.linearization, controller.system
    k0 = int(np.argmin(np.abs(time - t0)))
    T = DEFAULT.time_constant
    fits, columns = [], []
    for k in range(k0, len(time)):
        x = np.concatenate([result.theta[k], result.theta_dot[k], memories[k].tau])
        matrix = lin.Phi(x)[system.third_order]
        columns.append(matrix[:, joint])
        d, _ = single_joint_fit(matrix, memories[k].filtered - memories[k0].filtered)
        fits.append(d[joint])
    columns = np.array(columns)
    lag = int(round(3 * T / scenario.control_period))
    drift = np.max(
        np.linalg.norm(columns[lag:] - columns[:-lag], axis=1) / np.linalg.norm(columns[lag:], axis=1)
    )
    expected = torque * -np.expm1(-(time[k0:] - t0) / T)
    np.testing.assert_allclose(fits, expected, rtol=0, atol=drift * torque + 1e-3)
    assert fits[-1] == pytest.approx(torque, rel=0.05)  # settled after 10 T


def test_zero_mode_is_found_where_the_lagged_jump_crosses_the_threshold(runs):
    """The jump J (N m) read from the *unfiltered* residual (motion_residual of the
    detector's own y', y'' at 0.800 and 0.801 s) crosses the threshold through the lag at
    0.800 + m h, m the first with J (1 - exp(-m h / T)) > threshold; the alarm is
    ``consecutive`` samples later, within 5 ms of the failure."""
    run = runs["zero"]
    found = run.result.controller_memory[-1].detected
    detection = run.metrics["actuator_failure"]["detection"]
    assert found is not None and detection["joint_correct"] and detection["mode_correct"]
    assert found.joint == "right.1" and found.mode == "zero" and found.torque == 0.0
    memories, time = run.result.controller_memory, run.result.time
    k = int(np.argmin(np.abs(time - 0.801)))
    h = run.scenario.control_period
    raw = motion_residual(memories[k].rate, memories[k].accel, memories[k - 1].rate, memories[k - 1].accel, h)
    before = motion_residual(
        memories[k - 1].rate, memories[k - 1].accel, memories[k - 2].rate, memories[k - 2].accel, h
    )
    controller = run.scenario.controller()
    x = np.concatenate([run.result.theta[k], run.result.theta_dot[k], memories[k].tau])
    matrix = controller.linearization.Phi(x)[controller.system.third_order]
    jump = float(np.linalg.norm(np.linalg.lstsq(matrix, raw - before, rcond=None)[0]))
    m = np.arange(1, 50)
    crossing = 0.8 + h * m[np.argmax(jump * -np.expm1(-m * h / DEFAULT.time_constant) > DEFAULT.threshold)]
    assert found.first == pytest.approx(crossing, abs=1.5 * h)  # J varies by a sample
    assert found.time == pytest.approx(found.first + (DEFAULT.consecutive - 1) * h, abs=1e-9)
    assert detection["delay_samples"] <= 5
    assert found.onset == pytest.approx(0.8, abs=1.5 * h)
    misfit = np.array(found.misfit)
    assert misfit[DEAD] < 1e-2 and np.all(np.delete(misfit, DEAD) > 0.1)


def test_stuck_mode_is_found_within_80_ms_with_its_torque(runs):
    """The default threshold; the held torque within 0.5 N m (the commanded torque's
    drift over 10 samples, about 0.045 N m per ms here: the onset fit within 10 ms)."""
    run = runs["stuck"]
    found = run.result.controller_memory[-1].detected
    detection = run.metrics["actuator_failure"]["detection"]
    assert found is not None and found.joint == "right.1" and found.mode == "stuck"
    assert 0 < detection["delay_samples"] <= 80
    held = run.result.torque[-1, DEAD]
    assert abs(held) > 10.0  # not a zero in disguise
    assert found.torque == pytest.approx(held, abs=0.5)
    assert found.onset == pytest.approx(0.8, abs=0.01)
    misfit = np.array(found.misfit)
    assert misfit[DEAD] < 1e-2 and np.all(np.delete(misfit, DEAD) > 0.1)


@pytest.mark.parametrize("name", ["zero", "stuck"])
def test_after_the_alarm_the_run_tracks_its_designed_error_dynamics(runs, name):
    """The declared test's bound, from the alarm's sample (the error state there includes
    the few samples the paper's law ran on a dead joint)."""
    run = runs[name]
    found = run.result.controller_memory[-1].detected
    at_alarm = dataclasses.replace(
        run,
        scenario=dataclasses.replace(
            run.scenario, actuator_failure=dataclasses.replace(run.scenario.actuator_failure, time=found.time)
        ),
    )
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
    (
        "threshold",
        _edit('detect = "residual"\nthreshold = -1'),
        ["[actuator_failure] threshold = -1", "positive"],
    ),
    (
        "consecutive",
        _edit('detect = "residual"\nconsecutive = 0'),
        ["[actuator_failure] consecutive = 0", ">= 1"],
    ),
    (
        "armed after the failure",
        _edit('detect = "residual"\narmed_after = 0.9'),
        ["[actuator_failure] armed_after = 0.9 s", "at most the failure time 0.8 s"],
    ),
    (
        "key without detect",
        _edit("threshold = 3"),
        ["[actuator_failure] threshold = 3", 'detect = "residual"'],
    ),
    (
        "time constant",
        _edit('detect = "residual"\ntime_constant = 0.02'),
        ["[actuator_failure] time_constant = 0.02 s", "at most a third of window x control_period"],
    ),
    ("detect", _edit('detect = "magic"'), ["[actuator_failure] detect = 'magic'", "'residual'"]),
    (
        "no switch",
        TEXT.replace("switch = true", 'switch = false\ndetect = "residual"'),
        ['[actuator_failure] detect = "residual"', "switch = true"],
    ),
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
