"""Input delay and measurement noise in the 3-D loop (simulate_3d), with the planar rules
(closedchain.simulation._delay), and their scenario keys.

On the UR5 box circle shortened to 0.01 s (11 samples at 1 ms) on the reduced plant:

* a delay of one period is the commands shifted by one sample (zero rate first): replaying
  the recorded torque rates, shifted, on a fresh plant gives the run's states bit for bit
  (the same floating-point operations in the same order: tolerance 0); half a period is
  each period split in two (the previous command, then the new one), exactly;
* noise with a fixed seed is reproducible bit for bit, zero noise is no noise bit for bit,
  and noise of 1e-6 rad / 1e-5 rad/s does change the run;
* the keys ``[simulation] input_delay`` and ``sensor_noise`` round-trip, reach
  metrics.json, and bad values are one line (exit 2, nothing written).
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config3d import load_scenario_3d, parse_scenario_3d, scenario_document_3d
from closedchain.errors import ParameterError
from closedchain.interfaces.cli import main
from closedchain.simulation import SensorNoise, simulate_3d

UR5 = (resources.files("closedchain") / "scenarios" / "ur5_box_circle.toml").read_text()
PERIOD = 1e-3
DURATION = 0.01
SAMPLES = 11


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    path = tmp_path_factory.mktemp("ur5") / "ur5_box_circle.toml"
    path.write_text(UR5, encoding="utf-8")
    scenario = dataclasses.replace(load_scenario_3d(path), duration=DURATION)
    plant, controller = scenario.build("reduced")
    start = scenario.start()

    def run(**options):
        return simulate_3d(
            plant,
            controller,
            q0=start.q,
            tau0=start.tau,
            duration=DURATION,
            control_period=PERIOD,
            limits=scenario.limits,
            **options,
        )

    return scenario, plant, start, run


def _replay(plant, start, result, pieces):
    """States (theta, theta_dot, torque) per sample of a fresh plant stepped, per period k,
    by ``pieces(k)`` = [(u, duration), ...]."""
    data = plant.reset(start.q, start.tau)
    rows = []
    for k in range(len(result.time)):
        seen = plant.observe(data)
        rows.append(np.concatenate([seen.theta, seen.theta_dot, seen.torque]))
        if k + 1 < len(result.time):
            for u, duration in pieces(k):
                plant.step(data, u, duration)
    return np.array(rows)


def _states(result):
    return np.hstack([result.theta, result.theta_dot, result.torque])


def test_a_delay_of_one_period_shifts_the_commands_by_one_sample(loop):
    scenario, plant, start, run = loop
    result = run(input_delay=PERIOD)
    assert result.success, result.message
    u, zero = result.torque_rate, np.zeros(scenario.mechanism.joint_count)
    shifted = _replay(plant, start, result, lambda k: [(u[k - 1] if k else zero, PERIOD)])
    np.testing.assert_array_equal(_states(result), shifted)
    half = run(input_delay=PERIOD / 2)
    uh = half.torque_rate
    split = _replay(
        plant, start, half, lambda k: [(uh[k - 1] if k else zero, PERIOD / 2), (uh[k], PERIOD - PERIOD / 2)]
    )
    np.testing.assert_array_equal(_states(half), split)
    # Not vacuous: the delayed run differs from the undelayed one.
    assert np.abs(_states(run()) - _states(result)).max() > 1e-6


def test_noise_is_reproducible_and_zero_noise_is_no_noise(loop):
    scenario, _, _, run = loop
    n = scenario.mechanism.joint_count
    clean = run()
    rows = SensorNoise(angle_std=1e-6, rate_std=1e-5, seed=3).samples(SAMPLES, n)
    first, second = run(measurement_noise=rows), run(measurement_noise=rows.copy())
    again = run(measurement_noise=SensorNoise(angle_std=1e-6, rate_std=1e-5, seed=3).samples(SAMPLES, n))
    for other in (second, again):
        np.testing.assert_array_equal(_states(first), _states(other))
    zero = run(measurement_noise=SensorNoise(seed=7).samples(SAMPLES, n))
    np.testing.assert_array_equal(_states(zero), _states(clean))
    assert np.abs(first.torque_rate - clean.torque_rate).max() > 1e-3  # it reached the law
    with pytest.raises(ParameterError, match=r"measurement_noise of shape \(10, 24\)"):
        run(measurement_noise=np.zeros((SAMPLES - 1, 2 * n)))


SHORT = UR5.replace("duration = 2.0\ncontrol_period = 0.001", "duration = 0.01\ncontrol_period = 0.001")


def test_the_scenario_keys_round_trip_and_reach_metrics_json(tmp_path, capsys):
    text = SHORT.replace(
        "control_period = 0.001",
        "control_period = 0.001\ninput_delay = 0.002\n"
        "sensor_noise = {angle_std = 1e-6, rate_std = 1e-5, seed = 4}",
        1,
    )
    path = tmp_path / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    scenario = load_scenario_3d(path)
    assert scenario.input_delay == 0.002 and scenario.sensor_noise == SensorNoise(1e-6, 1e-5, 4)
    assert parse_scenario_3d(scenario_document_3d(scenario), folder=tmp_path) == scenario
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) in (0, 3), capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["input_delay_s"] == 0.002
    assert metrics["sensor_noise"] == {"angle_std": 1e-6, "rate_std": 1e-5, "seed": 4}
    assert metrics["scenario"]["simulation"]["input_delay"] == 0.002


@pytest.mark.parametrize(
    "line, words",
    [
        ("input_delay = -0.001", ["[simulation] input_delay", "-0.001"]),
        ("input_delay = 0.01", ["input_delay = 0.01", "less than the duration"]),
        ("sensor_noise = {angle_std = 1e-6, colour = 1}", ["[simulation] sensor_noise", "colour"]),
        ("sensor_noise = {seed = -1}", ["[simulation] sensor_noise", "seed"]),
    ],
)
def test_bad_delay_or_noise_is_one_line(tmp_path, capsys, line, words):
    path = tmp_path / "scenario.toml"
    path.write_text(
        SHORT.replace("control_period = 0.001", f"control_period = 0.001\n{line}", 1), encoding="utf-8"
    )
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and all(w in err for w in words), err
    assert not out.exists()


def test_a_delayed_baseline_torque_replaces_the_torque_state_when_it_arrives(loop):
    """The planar rule for torque commands (simulate._apply): the torque computed at sample
    k is the torque state from sample k + 2 on (delay one period), whatever the state
    became meanwhile. tau_cmd = tau_k + u_k T is rebuilt from the record: rounding only
    (1e-12 of the torques)."""
    from closedchain.analysis.comparison.study3d import build_controller_3d
    from closedchain.simulation.torque_hold import TorqueHoldPlant

    scenario, plant, start, _ = loop
    short = dataclasses.replace(scenario, duration=0.005)
    result = simulate_3d(
        TorqueHoldPlant(plant),
        build_controller_3d("minimum_norm", short),
        q0=start.q,
        tau0=start.tau,
        duration=0.005,
        control_period=PERIOD,
        limits=scenario.limits,
        input_delay=PERIOD,
    )
    assert result.completed, result.message
    command = result.torque + PERIOD * result.torque_rate
    np.testing.assert_array_equal(result.torque[1], start.tau)  # the start torque held
    scale = np.abs(result.torque).max()
    assert np.abs(result.torque[2:] - command[:-2]).max() <= 1e-12 * scale
    assert np.abs(command[1:-1] - command[:-2]).max() > 1e-6 * scale  # the commands move
