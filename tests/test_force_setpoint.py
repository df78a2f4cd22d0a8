"""A time-varying internal-force set-point with its derivative (feedforward), on the
paper's five-bar (F_I = F1 - F2) and on a rigid box held by two rigid grasps (the
virtual linkage's tension between the grasp points)."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np

from closedchain import Circle, FiveBar, ReducedPlant, TrajectoryForceController, simulate
from closedchain.analysis.config import load_scenario

AMPLITUDE, FREQUENCY = 5.0, 2.0  # N, Hz
OMEGA = 2 * np.pi * FREQUENCY
K_F = 300.0  # 1/s, the force gain of both runs
DURATION = 0.35  # s: the lag window [0.2, 0.35] s holds a peak of |cos w t|


def setpoint(t):
    force = np.array([1.0 + AMPLITUDE * np.sin(OMEGA * t), 1.5 + AMPLITUDE * np.cos(OMEGA * t)])
    rate = AMPLITUDE * OMEGA * np.array([np.cos(OMEGA * t), -np.sin(OMEGA * t)])
    return force, rate


def without_feedforward(t):
    return setpoint(t)[0], np.zeros(2)


def box_setpoint(t):
    """Tension -20 + 5 sin(w t) N (a squeeze), internal moments 0 N m."""
    force = np.array([-20.0 + AMPLITUDE * np.sin(OMEGA * t), 0.0, 0.0])
    rate = np.array([AMPLITUDE * OMEGA * np.cos(OMEGA * t), 0.0, 0.0])
    return force, rate


def box_without_feedforward(t):
    return box_setpoint(t)[0], np.zeros(3)


def _force_error(force_setpoint):
    model = FiveBar()
    controller = TrajectoryForceController(
        model, Circle((0.5, 1.55), 0.25, 2.0), force_setpoint=force_setpoint
    )
    result = simulate(
        ReducedPlant(model, torque_limit=1e9),
        controller,
        initial_position=(0.75, 1.55),
        duration=DURATION,
        control_period=1e-3,
    )
    assert result.success
    np.testing.assert_allclose(
        result.interaction_force_desired, np.array([setpoint(t)[0] for t in result.time])
    )
    return result.force_error


def _box_force_error(force_setpoint):
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml")
    controller = dataclasses.replace(scenario.controller(), force_setpoint=force_setpoint)
    assert controller.internal_forces.value == "virtual_linkage"
    plant = ReducedPlant(scenario.mechanism, torque_limit=1e9)
    result = simulate(
        plant,
        controller,
        initial_position=scenario.initial_position,
        duration=DURATION,
        control_period=scenario.control_period,
    )
    assert result.success, result.message
    np.testing.assert_allclose(result.internal_desired, np.array([box_setpoint(t)[0] for t in result.time]))
    return result.force_error


def test_force_follows_a_moving_setpoint_with_feedforward():
    # Without dF_d/dt fed forward a first-order loop lags by |F_d'| / k_F = A w / 300 = 0.21 N.
    # With it, only the zero-order hold drives the error: the drift of d/dt(D tau) within a
    # period while the arms accelerate (the same floor as with a constant set-point, ~7 mN on
    # the paper's line) plus |F_d''| h / k_F ~ 3e-3 N; measured 0.011 N (0.05 of the lag). Asserted: the
    # feedforward removes at least 90 % of the lag. The lag's magnitude |(sin, cos)| is
    # constant, so its maximum after the 0.2 s transient (60 samples of the decay
    # exp(-k_F t)) is the predicted one.
    with_ff = _force_error(setpoint)
    lag = _force_error(without_feedforward)
    predicted_lag = AMPLITUDE * OMEGA / K_F
    assert with_ff.max() < 0.1 * predicted_lag
    assert 0.8 * predicted_lag < lag[200:].max() < 1.2 * predicted_lag


def test_tension_follows_a_moving_setpoint_on_a_rigid_box():
    # The same budget on the box (1 kg links, rigid grasps, the virtual-linkage tension):
    # without feedforward the tension lags by |t_d'| / k_F = A w |cos w t| / 300, at most
    # 0.21 N (reached in the window at t = 0.25 s); with it only the hold's floor is left
    # (measured 1.3e-3 N over the whole run, start included). Asserted as above.
    with_ff = _box_force_error(box_setpoint)
    lag = _box_force_error(box_without_feedforward)
    predicted_lag = AMPLITUDE * OMEGA / K_F
    assert with_ff.max() < 0.1 * predicted_lag
    assert 0.8 * predicted_lag < lag[200:].max() < 1.2 * predicted_lag
