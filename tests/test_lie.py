"""The general input-output linearization routine against hand-derived answers.

``io_linearize(f, g, h, x)`` (closedchain.control.lie) is checked on small
textbook systems whose relative degrees, decoupling matrix Phi (rows
L_g L_f^(rho_i - 1) h_i), drift (L_f^rho_i h_i) and normal coordinates
(h_i, L_f h_i, ..., L_f^(rho_i - 1) h_i) are worked out by hand in the
comments, then on the paper's five-bar (Yun & Kumar 1991, eqs. (11), (13),
(17)) against the model's own numeric A, D and joint acceleration.

Tolerances. The textbook expressions are a handful of floating-point
operations on O(1) numbers, so CasADi's graph and the hand formula agree to a
few ulps: 1e-13 absolute/relative leaves a factor ~100 over 2.2e-16. For the
five-bar, Phi comes from algorithmic differentiation of A tau + B and D tau with
respect to tau, which reproduces the entries of A and D up to the rounding of
the (different but equivalent) operation order: a few ulps of the largest
entry, so 1e-12 relative to max|Phi| holds with a margin of > 100.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from closedchain import FiveBar, LinearizingFeedback, io_linearize
from closedchain.control.lie import lie_derivative
from _random_states import extended_states

TEXTBOOK_TOL = 1e-13


def _numeric(lin, x_value):
    """(Phi, drift, z) of an IOLinearization evaluated at x_value, as numpy arrays."""
    fun = ca.Function("lin", [lin.x], [lin.Phi, lin.drift, lin.normal_coordinates])
    phi, drift, z = fun(np.asarray(x_value, float))
    return np.asarray(phi), np.asarray(drift).ravel(), np.asarray(z).ravel()


def _assert_close(actual, expected, tol=TEXTBOOK_TOL):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    # Mixed absolute/relative test: entries are O(1) here (see the module docstring).
    np.testing.assert_allclose(actual, expected, rtol=tol, atol=tol)


def _states(rng, n, size, low=-2.0, high=2.0):
    return rng.uniform(low, high, size=(n, size))


# ------------------------------------------------------------ textbook systems
def test_lie_derivative_by_hand():
    # s = x1^2 x2, v = (x2, -x1): L_v s = 2 x1 x2 * x2 + x1^2 * (-x1) = 2 x1 x2^2 - x1^3.
    x = ca.SX.sym("x", 2)
    s = x[0] ** 2 * x[1]
    v = ca.vertcat(x[1], -x[0])
    fun = ca.Function("L", [x], [lie_derivative(s, v, x)])
    rng = np.random.default_rng(10)
    for x1, x2 in _states(rng, 20, 2):
        value = float(fun([x1, x2]))
        _assert_close(value, 2 * x1 * x2**2 - x1**3)


def test_double_integrator_position_output():
    # x1' = x2, x2' = u, y = x1: L_g x1 = 0, L_f x1 = x2, L_g x2 = 1  ->  rho = 2,
    # Phi = [[1]], drift = L_f x2 = 0, z = (x1, x2).
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(x[1], 0)
    g = ca.vertcat(0, 1)
    lin = io_linearize(f, g, x[0], x)
    assert lin.relative_degrees == (2,)
    rng = np.random.default_rng(11)
    for state in _states(rng, 10, 2):
        phi, drift, z = _numeric(lin, state)
        _assert_close(phi, [[1.0]])
        _assert_close(drift, [0.0])
        _assert_close(z, state)


def _pendulum():
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(x[1], -ca.sin(x[0]))
    g = ca.vertcat(0, 1)
    return x, f, g


def test_pendulum_angle_output():
    # x1' = x2, x2' = -sin x1 + u, y = x1: rho = 2, Phi = 1, drift = -sin x1, z = (x1, x2).
    x, f, g = _pendulum()
    lin = io_linearize(f, g, x[0], x)
    assert lin.relative_degrees == (2,)
    rng = np.random.default_rng(12)
    for state in _states(rng, 20, 2, -3.0, 3.0):
        phi, drift, z = _numeric(lin, state)
        _assert_close(phi, [[1.0]])
        _assert_close(drift, [-np.sin(state[0])])
        _assert_close(z, state)


def test_pendulum_rate_output():
    # y = x2: L_g x2 = 1 at once -> rho = 1, Phi = 1, drift = L_f x2 = -sin x1, z = (x2,).
    x, f, g = _pendulum()
    lin = io_linearize(f, g, x[1], x)
    assert lin.relative_degrees == (1,)
    rng = np.random.default_rng(13)
    for state in _states(rng, 20, 2, -3.0, 3.0):
        phi, drift, z = _numeric(lin, state)
        _assert_close(phi, [[1.0]])
        _assert_close(drift, [-np.sin(state[0])])
        _assert_close(z, [state[1]])


def test_pendulum_height_output_state_dependent_phi():
    # y = cos x1: L_g y = 0; L_f y = -sin x1 x2; L_g L_f y = -sin x1 -> rho = 2,
    # Phi = -sin x1, drift = L_f^2 y = d(-sin x1 x2)/dx . f
    #      = (-cos x1 x2) x2 + (-sin x1)(-sin x1) = -x2^2 cos x1 + sin^2 x1,
    # z = (cos x1, -x2 sin x1).
    x, f, g = _pendulum()
    lin = io_linearize(f, g, ca.cos(x[0]), x)
    assert lin.relative_degrees == (2,)
    rng = np.random.default_rng(14)
    for x1, x2 in _states(rng, 20, 2, -3.0, 3.0):
        phi, drift, z = _numeric(lin, [x1, x2])
        _assert_close(phi, [[-np.sin(x1)]])
        _assert_close(drift, [-x2**2 * np.cos(x1) + np.sin(x1) ** 2])
        _assert_close(z, [np.cos(x1), -x2 * np.sin(x1)])


def test_chain_of_three_integrators_with_nonlinear_gain():
    # x1' = x2, x2' = x3, x3' = x1 x2 + exp(x1) u, y = x1:
    # rho = 3, Phi = exp(x1), drift = L_f^3 x1 = L_f x3 = x1 x2, z = (x1, x2, x3).
    x = ca.SX.sym("x", 3)
    f = ca.vertcat(x[1], x[2], x[0] * x[1])
    g = ca.vertcat(0, 0, ca.exp(x[0]))
    lin = io_linearize(f, g, x[0], x)
    assert lin.relative_degrees == (3,)
    rng = np.random.default_rng(15)
    for state in _states(rng, 20, 3):
        phi, drift, z = _numeric(lin, state)
        _assert_close(phi, [[np.exp(state[0])]])
        _assert_close(drift, [state[0] * state[1]])
        _assert_close(z, state)


def test_two_inputs_mixed_relative_degrees():
    # x1' = x2, x2' = x1 x3 + u1 + x3 u2, x3' = x1^2 + u2, y = (x1, x3).
    # y1 = x1: L_g x1 = 0, L_f x1 = x2, L_g x2 = (1, x3) -> rho1 = 2, drift1 = L_f x2 = x1 x3.
    # y2 = x3: L_g x3 = (0, 1) -> rho2 = 1, drift2 = x1^2.
    # Phi = [[1, x3], [0, 1]], z = (x1, x2, x3).
    x = ca.SX.sym("x", 3)
    f = ca.vertcat(x[1], x[0] * x[2], x[0] ** 2)
    g = ca.horzcat(ca.vertcat(0, 1, 0), ca.vertcat(0, x[2], 1))
    lin = io_linearize(f, g, ca.vertcat(x[0], x[2]), x)
    assert lin.relative_degrees == (2, 1)
    rng = np.random.default_rng(16)
    for x1, x2, x3 in _states(rng, 20, 3):
        phi, drift, z = _numeric(lin, [x1, x2, x3])
        _assert_close(phi, [[1.0, x3], [0.0, 1.0]])
        _assert_close(drift, [x1 * x3, x1**2])
        _assert_close(z, [x1, x2, x3])


def test_two_input_point_mass_with_input_matrix():
    # p' = w, w' = c(p, w) + M(p) u with p, w in R^2, y = p:
    # rho = (2, 2), Phi = M(p), drift = c(p, w), z = (p1, w1, p2, w2).
    # M = [[2 + cos p1, sin p2], [p1, 3]], c = (-w1 w2, sin p1).
    x = ca.SX.sym("x", 4)  # (p1, p2, w1, w2)
    p1, p2, w1, w2 = x[0], x[1], x[2], x[3]
    f = ca.vertcat(w1, w2, -w1 * w2, ca.sin(p1))
    g = ca.vertcat(ca.SX(2, 2), ca.vertcat(ca.horzcat(2 + ca.cos(p1), ca.sin(p2)),
                                          ca.horzcat(p1, 3)))
    lin = io_linearize(f, g, ca.vertcat(p1, p2), x)
    assert lin.relative_degrees == (2, 2)
    rng = np.random.default_rng(17)
    for q1, q2, r1, r2 in _states(rng, 20, 4):
        phi, drift, z = _numeric(lin, [q1, q2, r1, r2])
        _assert_close(phi, [[2 + np.cos(q1), np.sin(q2)], [q1, 3.0]])
        _assert_close(drift, [-r1 * r2, np.sin(q1)])
        _assert_close(z, [q1, r1, q2, r2])


def test_output_without_relative_degree_is_rejected():
    # x1' = -x1, x2' = u, y = x1: every L_g L_f^k x1 = 0, no finite relative degree.
    x = ca.SX.sym("x", 2)
    f = ca.vertcat(-x[0], 0)
    g = ca.vertcat(0, 1)
    with pytest.raises(ValueError, match="relative degree"):
        io_linearize(f, g, x[0], x)


def test_shape_mismatch_is_rejected():
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError):
        io_linearize(ca.vertcat(x[1], 0, 0), ca.vertcat(0, 1), x[0], x)


# ------------------------------------------------------------------ five-bar
MODELS = [
    FiveBar(base_separation=1.0, left_links=(1.0, 1.0), right_links=(1.0, 1.0),
            object_mass=10.0, elbow_signs=(-1, 1)),
    FiveBar(0.8, (0.9, 0.7), (1.1, 0.6), object_mass=3.0, elbow_signs=(1, -1)),
    FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=25.0, elbow_signs=(1, 1)),
]


@pytest.mark.parametrize("model", MODELS, ids=["paper", "short-3kg", "long-25kg"])
def test_fivebar_relative_degrees(model):
    # Paper eq. (11): theta1, theta2 need three derivatives before u = tau_dot
    # appears; F_I = D tau only one. 3 + 3 + 1 + 1 = 8 = n: no zero dynamics.
    assert LinearizingFeedback(model).relative_degrees == (3, 3, 1, 1)


@pytest.mark.parametrize("model", MODELS, ids=["paper", "short-3kg", "long-25kg"])
def test_fivebar_phi_is_A_over_D(model):
    # Eq. (13): Phi = [A; D], independent of theta_dot and tau. 1e-12 relative to
    # max|Phi|: see the module docstring (a few ulps of the largest entry).
    lin = LinearizingFeedback(model)
    rng = np.random.default_rng(18)
    for x in extended_states(model, rng, 25):
        expected = np.vstack([model.A(x[0:2]), model.D(x[0:2])])
        phi = lin.Phi(x)
        assert phi.shape == (4, 4)
        scale = np.abs(expected).max()
        assert np.abs(phi - expected).max() <= 1e-12 * scale


@pytest.mark.parametrize("model", MODELS, ids=["paper", "short-3kg", "long-25kg"])
def test_fivebar_normal_coordinates(model):
    # Eq. (17): z = (theta1, theta1', theta1'', theta2, theta2', theta2'', F_Ix, F_Iy)
    # with theta'' = A tau + B (eq. (4)) and F_I = D tau (eq. (6)) from the numpy model.
    # The accelerations are sums of terms up to ~|A||tau| + |B|, so the rounding
    # scale is that sum, not |theta''| (which may cancel): 1e-12 of it.
    lin = LinearizingFeedback(model)
    rng = np.random.default_rng(19)
    for x in extended_states(model, rng, 25):
        theta, theta_dot, tau = x[0:2], x[2:4], x[4:8]
        acc = model.joint_acceleration(theta, theta_dot, tau)
        force = model.interaction_force(theta, tau)
        expected = np.array([theta[0], theta_dot[0], acc[0], theta[1], theta_dot[1], acc[1],
                             force[0], force[1]])
        scale = np.concatenate([
            np.ones(2), np.abs(model.A(theta)) @ np.abs(tau) + np.abs(model.B(theta, theta_dot)),
            np.abs(model.D(theta)) @ np.abs(tau)])
        scale = scale[[0, 0, 2, 1, 1, 3, 4, 5]]
        z = lin.normal_coordinates(x)
        assert np.all(np.abs(z - expected) <= 1e-12 * scale), np.abs(z - expected) / scale
