"""A time-varying interaction-force set-point with its derivative (feedforward)."""

from __future__ import annotations

import numpy as np

from closedchain import Circle, FiveBar, ReducedPlant, TrajectoryForceController, simulate

AMPLITUDE, FREQUENCY = 5.0, 2.0   # N, Hz
OMEGA = 2 * np.pi * FREQUENCY


def setpoint(t):
    force = np.array([1.0 + AMPLITUDE * np.sin(OMEGA * t), 1.5 + AMPLITUDE * np.cos(OMEGA * t)])
    rate = AMPLITUDE * OMEGA * np.array([np.cos(OMEGA * t), -np.sin(OMEGA * t)])
    return force, rate


def without_feedforward(t):
    return setpoint(t)[0], np.zeros(2)


def _force_error(force_setpoint):
    model = FiveBar()
    controller = TrajectoryForceController(model, Circle((0.5, 1.55), 0.25, 2.0),
                                           force_setpoint=force_setpoint)
    result = simulate(ReducedPlant(model, torque_limit=1e9), controller,
                      initial_position=(0.75, 1.55), duration=1.0, control_period=1e-3)
    assert result.success
    np.testing.assert_allclose(result.interaction_force_desired,
                               np.array([setpoint(t)[0] for t in result.time]))
    return result.force_error


def test_force_follows_a_moving_setpoint_with_feedforward():
    # Without dF_d/dt fed forward a first-order loop lags by |F_d'| / k_F = A w / 300 = 0.21 N.
    # With it, only the zero-order hold drives the error: the drift of d/dt(D tau) within a
    # period while the arms accelerate (the same floor as with a constant set-point, ~7 mN on
    # the paper's line) plus |F_d''| h / k_F ~ 3e-3 N; measured 0.011 N. Asserted: the
    # feedforward removes at least 90 % of the lag.
    with_ff = _force_error(setpoint)
    lag = _force_error(without_feedforward)
    predicted_lag = AMPLITUDE * OMEGA / 300.0
    assert with_ff.max() < 0.1 * predicted_lag
    assert 0.8 * predicted_lag < lag[200:].max() < 1.2 * predicted_lag
