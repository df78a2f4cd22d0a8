"""Sensor noise in ``simulate`` (issue 12: the scenario file had no key for it, although
the sweep has it): the same measurement model as the sweep's compiled rollouts."""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config import parse_scenario, scenario_document
from closedchain.analysis.metrics import run_metrics
from closedchain.analysis.scenario import run_scenario
from closedchain.analysis.sweep import parse_sweep, run_sweep, sample_run
from closedchain.errors import ConfigError, ParameterError
from closedchain.interfaces.cli import main
from closedchain.simulation import SensorNoise, simulate

SCENARIOS = resources.files("closedchain") / "scenarios"


def _circle(duration=0.3, **noise) -> dict:
    document = tomllib.loads((SCENARIOS / "paper_circle.toml").read_text())
    document["simulation"]["duration"] = duration
    if noise:
        document["simulation"]["sensor_noise"] = noise
    return document


def test_simulate_with_the_sweeps_noise_gives_the_sweeps_row():
    """Two implementations of one measurement model: the sweep's compiled rollout adds its
    drawn noise to [q, q_dot] inside the compiled step; simulate() adds the same array
    before the numpy law. The metrics agree to 1e-7 (the tolerance of the noise-free
    comparison in test_sweep: force errors resolved from ~100 N wrenches)."""
    document = tomllib.loads((SCENARIOS / "sweep_line.toml").read_text())
    document["simulation"]["duration"] = 0.6
    document["sweep"] = {"object_mass": 11.0, "sensor_noise": {"angle_std": 2e-4, "rate_std": 5e-3}}
    scenario, spec = parse_sweep(document, source="noisy")
    row = run_sweep(scenario, spec, 1, seed=4, scheduler="none")[0]
    drawn = sample_run(spec, scenario, 4, 0)
    assert np.abs(drawn.noise).max() > 1e-4  # the noise is really there
    reference = scenario.with_plant_mass(11.0, "reference")
    plant, controller = reference.build()
    result = simulate(
        plant,
        controller,
        initial_position=reference.initial_position,
        duration=0.6,
        control_period=reference.control_period,
        measurement_noise=drawn.noise,
    )
    metrics = run_metrics(result, reference.trajectory, 0.6)
    for key in ("tracking_rms_after_0.5s_m", "tracking_max_after_0.5s_m", "force_error_max_after_0.1s_N"):
        assert row[key] == pytest.approx(metrics[key], rel=1e-7, abs=1e-12), key
    quiet = simulate(
        plant,
        controller,
        initial_position=reference.initial_position,
        duration=0.6,
        control_period=reference.control_period,
    )
    quiet_force = run_metrics(quiet, reference.trajectory, 0.6)["force_error_max_after_0.1s_N"]
    assert metrics["force_error_max_after_0.1s_N"] > 3 * quiet_force  # it changes the run (5.8x)


def test_the_scenario_key_round_trips_and_zero_noise_is_no_noise():
    noisy = parse_scenario(_circle(angle_std=1e-4, rate_std=1e-3, seed=3), source="n")
    assert noisy.sensor_noise == SensorNoise(1e-4, 1e-3, 3)
    assert parse_scenario(scenario_document(noisy)) == noisy
    zero = dataclasses.replace(noisy, sensor_noise=SensorNoise(0.0, 0.0, 3))
    exact = dataclasses.replace(noisy, sensor_noise=None)
    a, b = run_scenario(zero).result, run_scenario(exact).result
    np.testing.assert_array_equal(a.theta, b.theta)  # bit for bit
    c = run_scenario(noisy).result
    assert np.abs(c.theta - b.theta).max() > 0.0
    # the draw is the seed's: rows are samples, angles (std 1e-4) then rates (1e-3)
    sequence = noisy.sensor_noise.samples(20000, 4)
    assert np.std(sequence[:, :4]) == pytest.approx(1e-4, rel=0.02)
    assert np.std(sequence[:, 4:]) == pytest.approx(1e-3, rel=0.02)
    np.testing.assert_array_equal(sequence, noisy.sensor_noise.samples(20000, 4))


@pytest.mark.parametrize(
    "noise, words",
    [
        ({"angle_std": -1e-3}, "angle_std"),
        ({"rate_std": "big"}, "rate_std"),
        ({"seed": -1}, "seed"),
        ({"angle": 1e-3}, "angle"),
    ],
)
def test_bad_noise_keys_are_one_line_and_exit_2(tmp_path, capsys, noise, words):
    import tomli_w

    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(_circle(**noise)))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sensor_noise" in err and words in err, err
    assert not out.exists()


def test_bad_noise_in_the_api_and_in_a_sweep_file():
    with pytest.raises(ParameterError, match="angle_std = -1"):
        SensorNoise(angle_std=-1.0)
    with pytest.raises(ParameterError, match="seed = True"):
        SensorNoise(seed=True)
    scenario = parse_scenario(_circle())
    plant, controller = scenario.build()
    with pytest.raises(ParameterError, match=r"measurement_noise of shape \(3, 8\)"):
        simulate(
            plant,
            controller,
            initial_position=scenario.initial_position,
            duration=0.3,
            measurement_noise=np.zeros((3, 8)),
        )
    document = tomllib.loads((SCENARIOS / "sweep_line.toml").read_text())
    document["simulation"]["sensor_noise"] = {"angle_std": 1e-4}
    with pytest.raises(ConfigError, match=r"expected it in the \[sweep\] table"):
        parse_sweep(document, source="s")
