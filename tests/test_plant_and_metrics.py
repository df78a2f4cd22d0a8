"""The saturating torque integrators, the integrators' accuracy, and the metrics, on the
paper's five-bar (the old checks) and on every mechanism of ``_mechanisms.CASES``."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources

import numpy as np
import pytest

from _mechanisms import CASES
from _plant_flow import length_scale, torque_scale
from closedchain import (
    Circle,
    FiveBar,
    Line,
    ParameterError,
    ReducedPlant,
    TrajectoryForceController,
    simulate,
)
from closedchain.analysis.config import load_scenario
from closedchain.analysis.metrics import run_metrics, saturation_intervals, settling_time
from closedchain.model import Chart
from closedchain.model.statics import static_torques


def test_torque_state_saturates_without_windup():
    plant = ReducedPlant(FiveBar(), torque_limit=150.0, backend="numpy")
    tau0 = np.array([140.0, -140.0, 0.0, 149.0])
    u = np.array([1000.0, -1000.0, 1000.0, -1000.0])  # N m/s for 0.1 s
    after = plant.torque_at(tau0, u, 0.1)
    np.testing.assert_allclose(after, [150.0, -150.0, 100.0, 49.0])
    # No wind-up: from the limit, reversing u leaves the limit at once.
    back = plant.torque_at(after, -u, 0.001)
    np.testing.assert_allclose(back, [149.0, -149.0, 99.0, 50.0])


def test_backends_agree_and_rk4_converges_to_solve_ivp():
    """RK4 is 4th order: halving the step cuts the error vs the adaptive reference ~16x."""
    model = FiveBar()
    theta = model.inverse_kinematics([0.5, 1.2])[0:2]
    state = np.array([*theta, 0.4, -0.3])
    tau = model.equilibrium_torques(theta, [1.0, 1.5]) + np.array([5.0, -3.0, 2.0, 1.0])
    u = np.array([200.0, -100.0, 50.0, 80.0])
    reference, _ = ReducedPlant(model, method="solve_ivp").advance(state, tau, u, 0.05)
    errors = []
    for substeps in (5, 10, 20):
        fast, tau_fast = ReducedPlant(model, substeps=substeps, backend="casadi").advance(state, tau, u, 0.05)
        slow, tau_slow = ReducedPlant(model, substeps=substeps, backend="numpy").advance(state, tau, u, 0.05)
        # Same equations, same arithmetic order up to rounding: agree to ~1e-12.
        np.testing.assert_allclose(fast, slow, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(tau_fast, tau_slow)
        errors.append(np.linalg.norm(fast - reference))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12.0) & (ratios < 20.0)), ratios  # 2^4 = 16


@pytest.mark.parametrize("name", [n for n in CASES if n != "five_bar"])  # five-bar: above
def test_backends_agree_and_rk4_converges_on_every_mechanism(name):
    """The same two properties for the other chains of ``_mechanisms.CASES``, over a period of
    0.2 / omega_0 (omega_0 = sqrt(g / L): 0.017 s for the three-finger disc, 0.064 s for
    the heavy five-bar) from a moving state (rates 0.3 omega_0), static torques plus 0.1 of
    the typical gravity torque and torque rates of 10 typical torques per second, so the
    chain moves by 0.1-0.4 of its scale. The compiled and numpy RK4 agree to 1e-12 of
    the state (measured <= 5e-16); against solve_ivp (DOP853, rtol 1e-10) the RK4 error
    falls 2^4 = 16x per halving of the step (measured ratios 15.3-16.3; asserted 12-20)."""
    factory, s0 = CASES[name]
    mech = factory()
    chart = Chart(mech)
    rng = np.random.default_rng(5)
    q, pose = chart.configuration(s0)
    definition = "paper" if name not in ("three_finger_disc",) else "virtual_linkage"
    tau = static_torques(mech, q, pose, np.zeros(mech.internal_count), definition)
    length = length_scale(mech)
    omega = np.sqrt(mech.gravity / length)
    linear = np.array([length if n in ("x", "y") else 1.0 for n in chart.names])
    state = np.concatenate([s0, 0.3 * omega * linear * rng.standard_normal(len(s0))])
    tau = tau + 0.1 * torque_scale(mech) * rng.standard_normal(len(tau))
    u = 10.0 * torque_scale(mech) * rng.standard_normal(len(tau))
    period = 0.2 / omega
    reference, _ = ReducedPlant(mech, torque_limit=1e9, method="solve_ivp").advance(state, tau, u, period)
    errors = []
    for substeps in (5, 10, 20):
        fast, _ = ReducedPlant(mech, torque_limit=1e9, substeps=substeps).advance(state, tau, u, period)
        if substeps == 5:  # the numpy graph is slow on the big chains: one comparison
            slow, _ = ReducedPlant(mech, torque_limit=1e9, substeps=substeps, backend="numpy").advance(
                state, tau, u, period
            )
            np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12 * np.abs(fast).max())
        errors.append(np.linalg.norm(fast - reference))
    assert np.linalg.norm(reference - state) > 0.05 * length  # it moved
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12.0) & (ratios < 20.0)), ratios


def test_torque_limits_per_joint_saturate_each_joint():
    """One limit per joint: each torque state clips at its own limit, exactly
    clip(tau0 + u s, -limit, limit), on a six-joint chain."""
    mech = CASES["dual_arm_box"][0]()
    limits = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)
    plant = ReducedPlant(mech, torque_limit=limits, backend="numpy")
    tau0 = np.array([9.0, -19.0, 0.0, 39.0, -49.0, 0.0])
    u = np.array([100.0, -100.0, 100.0, 100.0, -100.0, -100.0])  # N m/s for 0.1 s
    np.testing.assert_allclose(plant.torque_at(tau0, u, 0.1), [10.0, -20.0, 10.0, 40.0, -50.0, -10.0])
    with pytest.raises(ParameterError, match="torque_limit"):
        ReducedPlant(mech, torque_limit=(10.0, 20.0))


def test_run_metrics_of_a_rigid_object_run():
    """run_metrics on a run of the dual-arm box (rigid object, six joints, internal tension
    and moments) with its torque limit lowered from 60 to 14 N m so that both elbows
    saturate for a while (the start needs at most 10.5 N m): every metric against its
    definition evaluated here on the result arrays
    (1e-12: the same numbers, reduced in another order)."""
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml")
    scenario = dataclasses.replace(scenario, duration=0.6, torque_limit=14.0)
    plant, controller = scenario.build()
    result = simulate(
        plant,
        controller,
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=scenario.control_period,
    )
    assert result.success, result.message
    metrics = run_metrics(result, scenario.trajectory, scenario.duration)
    json.dumps(metrics)  # JSON-ready
    time, h = result.time, scenario.control_period
    position_error = np.hypot(*(result.pose[:, :2] - result.pose_desired[:, :2]).T)
    after = time >= 0.5 - 1e-12
    angle = np.abs((result.pose[:, 2] - result.pose_desired[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    force = np.sqrt(((result.internal - result.internal_desired) ** 2).sum(axis=1))
    expected = {
        "samples": 601,
        "final_position_error_m": position_error[-1],
        "tracking_max_after_0.5s_m": position_error[after].max(),
        "tracking_rms_after_0.5s_m": np.sqrt(np.mean(position_error[after] ** 2)),
        "force_error_max_N": force.max(),
        "force_error_max_after_0.1s_N": force[time >= 0.1 - 1e-12].max(),
        "angle_error_max_after_0.5s_rad": angle[after].max(),
        "max_condition_number": result.condition_number.max(),
        "max_closure_error_m": 0.0,
    }
    for key, value in expected.items():
        assert metrics[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    np.testing.assert_allclose(metrics["peak_torque_Nm"], np.abs(result.torque).max(axis=0), rtol=1e-12)
    assert len(metrics["saturation"]) == 6
    saturated = np.abs(result.torque) >= 14.0 - 1e-9
    assert saturated.any(), "the lowered limit was reached"
    for joint in range(6):
        entry = metrics["saturation"][f"tau{joint + 1}"]
        assert entry["saturated"] == bool(saturated[:, joint].any())
        assert entry["total_s"] == pytest.approx(saturated[:, joint].sum() * h, abs=1e-12)
        if entry["saturated"]:
            assert entry["first_s"] == pytest.approx(time[np.argmax(saturated[:, joint])])


def test_closed_loop_rk4_and_solve_ivp_agree():
    model = FiveBar()
    controller = TrajectoryForceController(model, Circle((0.5, 1.55), 0.25, 2.0))
    kwargs = dict(initial_position=(0.8, 1.55), duration=0.05, control_period=1e-3)
    for limit, tolerance in ((1e9, 1e-9), (150.0, 1e-6)):
        rk4 = simulate(ReducedPlant(model, torque_limit=limit), controller, **kwargs)
        ivp = simulate(ReducedPlant(model, torque_limit=limit, method="solve_ivp"), controller, **kwargs)
        assert rk4.success and ivp.success
        # Smooth inputs (no limit): RK4 with h = 0.25 ms on dynamics of ~100 rad/s has a local
        # error ~ (100 h)^5 / 120 ~ 1e-12 relative per step, far below 1e-9 m after 200 steps
        # (measured 4.7e-13 m; the first 0.05 s hold the largest differences, as over 0.2 s).
        # With the 150 N m limit the clipped torques have kinks where RK4 drops to low order
        # for one step each (measured 2.7e-7 m): tolerance 1e-6 m.
        assert np.max(np.linalg.norm(rk4.position - ivp.position, axis=1)) < tolerance


def test_a_singular_configuration_mid_run_ends_the_run_with_a_message():
    """A path ending with the right arm stretched: the run stops with status and message."""
    model = FiveBar()
    end = (0.0, np.sqrt(3.0) * (1.0 - 1e-9))  # 2 m - 2e-9 m from the right base (1, 0)
    trajectory = Line((0.3, 1.2), end, 0.2, "minimum_jerk")
    for cond_limit, words in (
        (1e3, ["t = ", "cond(Phi)", "> limit 1e+03"]),
        (1e12, ["t = ", "non-finite", "stretched or folded"]),
    ):
        controller = TrajectoryForceController(model, trajectory, cond_limit=cond_limit)
        result = simulate(
            ReducedPlant(model, torque_limit=1e9),
            controller,
            initial_position=(0.3, 1.2),
            duration=0.3,
            control_period=1e-3,
        )
        assert not result.success
        for word in words:
            assert word in result.message, (word, result.message)
        assert np.all(np.isfinite(result.table())), "no NaN in what the result carries"
        assert 0 < len(result.time) < 301


def test_settling_time_and_saturation_intervals():
    t = np.arange(6) * 0.1
    assert settling_time(t, np.array([5, 3, 0.5, 2, 0.1, 0.0]), 1.0) == pytest.approx(0.4)
    assert settling_time(t, np.zeros(6), 1.0) == 0.0
    assert settling_time(t, np.array([0, 0, 0, 0, 0, 2.0]), 1.0) is None
    flags = np.array([False, True, True, False, True, True])
    np.testing.assert_allclose(saturation_intervals(t, flags, 0.1), [[0.1, 0.3], [0.4, 0.6]])


def test_initial_state_options():
    model = FiveBar()
    controller = TrajectoryForceController(model, Line((0.1, 0.1), (0.9, 0.1), 1.0))
    with pytest.raises(ParameterError, match="initial_torques = 'warm'"):
        simulate(
            ReducedPlant(model),
            controller,
            initial_position=(0.05, 0.05),
            duration=0.01,
            initial_torques="warm",
        )
    zero = simulate(
        ReducedPlant(model), controller, initial_position=(0.05, 0.05), duration=0.002, initial_torques="zero"
    )
    np.testing.assert_allclose(zero.torque[0], 0.0)
    # The equilibrium torques hold the object at rest: zero acceleration, F_I = set-point.
    theta = model.inverse_kinematics((0.05, 0.05))[0:2]
    tau = model.equilibrium_torques(theta, (1.0, 1.5))
    np.testing.assert_allclose(model.joint_acceleration(theta, np.zeros(2), tau), 0.0, atol=1e-9)
    np.testing.assert_allclose(model.interaction_force(theta, tau), [1.0, 1.5], atol=1e-9)


@pytest.mark.parametrize("delay_periods", [0.0, 2.0, 0.5, 1.5])
def test_input_delay_applies_each_command_later(delay_periods):
    """Without saturation the torque state integrates exactly the delayed, held torque rates:
    tau[k+1] - tau[k] = h (f u[k-m-1] + (1 - f) u[k-m]) for a delay (m + f) h."""
    model = FiveBar()
    h = 1e-3
    controller = TrajectoryForceController(model, Circle((0.5, 1.55), 0.25, 2.0))
    result = simulate(
        ReducedPlant(model, torque_limit=1e9),
        controller,
        initial_position=(0.8, 1.55),
        duration=0.05,
        control_period=h,
        input_delay=delay_periods * h,
    )
    assert result.success
    whole, fraction = int(delay_periods), delay_periods % 1.0
    u = np.vstack([np.zeros((whole + 1, 4)), result.torque_rate])  # commands before t = 0: 0
    k = np.arange(len(result.time) - 1)
    expected = h * (fraction * u[k] + (1.0 - fraction) * u[k + 1])
    np.testing.assert_allclose(np.diff(result.torque, axis=0), expected, rtol=1e-9, atol=1e-9)
    with pytest.raises(ParameterError, match="input_delay = -0.001"):
        simulate(
            ReducedPlant(model), controller, initial_position=(0.8, 1.55), duration=0.01, input_delay=-1e-3
        )


def test_run_metrics_with_a_torque_limit_per_joint():
    """Per-joint limits (150, 140, 130, 120) N m on the paper's line: each joint's
    saturation is judged against its own limit."""
    model = FiveBar()
    controller = TrajectoryForceController(model, Line((0.1, 0.1), (0.9, 0.1), 1.0))
    limits = (150.0, 140.0, 130.0, 120.0)
    result = simulate(
        ReducedPlant(model, torque_limit=limits),
        controller,
        initial_position=(0.05, 0.05),
        duration=0.02,
        control_period=1e-3,
    )
    assert result.success, result.message
    metrics = run_metrics(result, controller.trajectory, 0.02)
    saturated = np.abs(result.torque) >= np.array(limits) - 1e-9
    for joint in range(4):
        assert metrics["saturation"][f"tau{joint + 1}"]["saturated"] == bool(saturated[:, joint].any())
