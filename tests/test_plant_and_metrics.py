"""The saturating torque integrators, the integrators' accuracy, and the metrics."""

from __future__ import annotations

import numpy as np
import pytest

from closedchain import (Circle, FiveBar, Line, ParameterError, ReducedPlant,
                         TrajectoryForceController, simulate)
from closedchain.analysis.metrics import saturation_intervals, settling_time


def test_torque_state_saturates_without_windup():
    plant = ReducedPlant(FiveBar(), torque_limit=150.0, backend="numpy")
    tau0 = np.array([140.0, -140.0, 0.0, 149.0])
    u = np.array([1000.0, -1000.0, 1000.0, -1000.0])   # N m/s for 0.1 s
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
        fast, tau_fast = ReducedPlant(model, substeps=substeps,
                                      backend="casadi").advance(state, tau, u, 0.05)
        slow, tau_slow = ReducedPlant(model, substeps=substeps,
                                      backend="numpy").advance(state, tau, u, 0.05)
        # Same equations, same arithmetic order up to rounding: agree to ~1e-12.
        np.testing.assert_allclose(fast, slow, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(tau_fast, tau_slow)
        errors.append(np.linalg.norm(fast - reference))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12.0) & (ratios < 20.0)), ratios   # 2^4 = 16


def test_closed_loop_rk4_and_solve_ivp_agree():
    model = FiveBar()
    controller = TrajectoryForceController(model, Circle((0.5, 1.55), 0.25, 2.0))
    kwargs = dict(initial_position=(0.8, 1.55), duration=0.2, control_period=1e-3)
    for limit, tolerance in ((1e9, 1e-9), (150.0, 1e-6)):
        rk4 = simulate(ReducedPlant(model, torque_limit=limit), controller, **kwargs)
        ivp = simulate(ReducedPlant(model, torque_limit=limit, method="solve_ivp"), controller,
                       **kwargs)
        assert rk4.success and ivp.success
        # Smooth inputs (no limit): RK4 with h = 0.25 ms on dynamics of ~100 rad/s has a local
        # error ~ (100 h)^5 / 120 ~ 1e-12 relative per step, far below 1e-9 m after 800 steps.
        # With the 150 N m limit the clipped torques have kinks where RK4 drops to low order
        # for one step each (measured 2.7e-7 m): tolerance 1e-6 m.
        assert np.max(np.linalg.norm(rk4.position - ivp.position, axis=1)) < tolerance


def test_a_singular_configuration_mid_run_ends_the_run_with_a_message():
    """A path ending with the right arm stretched: the run stops with status and message."""
    model = FiveBar()
    end = (0.0, np.sqrt(3.0) * (1.0 - 1e-9))   # 2 m - 2e-9 m from the right base (1, 0)
    trajectory = Line((0.3, 1.2), end, 0.2, "minimum_jerk")
    for cond_limit, words in ((1e3, ["t = ", "cond(Phi)", "> limit 1e+03"]),
                              (1e12, ["t = ", "non-finite", "stretched or folded"])):
        controller = TrajectoryForceController(model, trajectory, cond_limit=cond_limit)
        result = simulate(ReducedPlant(model, torque_limit=1e9), controller,
                          initial_position=(0.3, 1.2), duration=0.3, control_period=1e-3)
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
        simulate(ReducedPlant(model), controller, initial_position=(0.05, 0.05), duration=0.01,
                 initial_torques="warm")
    zero = simulate(ReducedPlant(model), controller, initial_position=(0.05, 0.05),
                    duration=0.002, initial_torques="zero")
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
    result = simulate(ReducedPlant(model, torque_limit=1e9), controller,
                      initial_position=(0.8, 1.55), duration=0.05, control_period=h,
                      input_delay=delay_periods * h)
    assert result.success
    whole, fraction = int(delay_periods), delay_periods % 1.0
    u = np.vstack([np.zeros((whole + 1, 4)), result.torque_rate])   # commands before t = 0: 0
    k = np.arange(len(result.time) - 1)
    expected = h * (fraction * u[k] + (1.0 - fraction) * u[k + 1])
    np.testing.assert_allclose(np.diff(result.torque, axis=0), expected, rtol=1e-9, atol=1e-9)
    with pytest.raises(ParameterError, match="input_delay = -0.001"):
        simulate(ReducedPlant(model), controller, initial_position=(0.8, 1.55), duration=0.01,
                 input_delay=-1e-3)
