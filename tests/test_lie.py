"""The general input-output linearization routine against hand-derived answers.

``io_linearize(f, g, h, x)`` (closedchain.control.lie) is checked on small
textbook systems whose relative degrees, decoupling matrix Phi (rows
L_g L_f^(rho_i - 1) h_i), drift (L_f^rho_i h_i) and normal coordinates
(h_i, L_f h_i, ..., L_f^(rho_i - 1) h_i) are worked out by hand in the
comments, then on the paper's five-bar (Yun & Kumar 1991, eqs. (11), (13),
(17)) against the model's own numeric A, D and joint acceleration, and on every
mechanism of ``_mechanisms.CASES`` (every motion output and internal-force definition
that applies) against the plant: relative degrees, Phi as the plant's torque-to-(y'', t)
map, and the normal coordinates.

Tolerances. The textbook expressions are a handful of floating-point
operations on O(1) numbers, so CasADi's graph and the hand formula agree to a
few ulps: 1e-13 absolute/relative leaves a factor ~100 over 2.2e-16. For the
five-bar, Phi comes from algorithmic differentiation of A tau + B and D tau with
respect to tau, which reproduces the entries of A and D up to the rounding of
the (different but equivalent) operation order: a few ulps of the largest
entry, so 1e-12 relative to max|Phi| holds with a margin of > 100. The general
checks' budgets are in their docstrings.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pytest

from _mechanisms import CASES
from _plant_flow import PlantFlow, chart_states, torque_scale
from _random_states import full_states
from closedchain import FiveBar, LinearizingFeedback, TrajectoryForceController, io_linearize
from closedchain.control import ChannelKind, ExtendedSystem
from closedchain.control.lie import lie_derivative
from closedchain.errors import ParameterError
from closedchain.model import Chart
from closedchain.model.internal import check_internal_definition
from closedchain.trajectories import Hold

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
        _assert_close(drift, [-(x2**2) * np.cos(x1) + np.sin(x1) ** 2])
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
    g = ca.vertcat(ca.SX(2, 2), ca.vertcat(ca.horzcat(2 + ca.cos(p1), ca.sin(p2)), ca.horzcat(p1, 3)))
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
    FiveBar(
        base_separation=1.0,
        left_links=(1.0, 1.0),
        right_links=(1.0, 1.0),
        object_mass=10.0,
        elbow_signs=(-1, 1),
    ),
    FiveBar(0.8, (0.9, 0.7), (1.1, 0.6), object_mass=3.0, elbow_signs=(1, -1)),
    FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=25.0, elbow_signs=(1, 1)),
]
MODEL_IDS = ["paper", "short-3kg", "long-25kg"]


def _controller(model):
    """The general controller of a five-bar (its outputs: theta1, theta2, F_I)."""
    return TrajectoryForceController(model, Hold((0.5, 1.2)))


@pytest.mark.parametrize("model", MODELS, ids=MODEL_IDS)
def test_fivebar_relative_degrees(model):
    # Paper eq. (11): theta1, theta2 need three derivatives before u = tau_dot
    # appears; F_I = D tau only one. 3 + 3 + 1 + 1 = 8: with the 12 states of the
    # general x = [q, q_dot, tau] the remaining 4 are the closure's redundancy
    # (theta3, theta4 and their rates follow from theta1, theta2).
    controller = _controller(model)
    assert controller.linearization.relative_degrees == (3, 3, 1, 1)
    assert [c.name for c in controller.system.channels] == ["left.1", "left.2", "FIx", "FIy"]


@pytest.mark.parametrize("model", MODELS, ids=MODEL_IDS)
def test_fivebar_phi_is_A_over_D(model):
    # Eq. (13): Phi = [A; D], independent of theta_dot and tau (columns theta1..theta4).
    # 1e-12 relative to max|Phi|: see the module docstring (a few ulps of the largest entry).
    lin = _controller(model).linearization
    rng = np.random.default_rng(18)
    for x in full_states(model, rng, 25):
        expected = np.vstack([model.A(x[0:2]), model.D(x[0:2])])
        phi = lin.Phi(x)
        assert phi.shape == (4, 4)
        scale = np.abs(expected).max()
        assert np.abs(phi - expected).max() <= 1e-12 * scale


@pytest.mark.parametrize("model", MODELS, ids=MODEL_IDS)
def test_fivebar_normal_coordinates(model):
    # Eq. (17): z = (theta1, theta1', theta1'', theta2, theta2', theta2'', F_Ix, F_Iy)
    # with theta'' = A tau + B (eq. (4)) and F_I = D tau (eq. (6)) from the numpy model.
    # The accelerations are sums of terms up to ~|A||tau| + |B|, so the rounding
    # scale is that sum, not |theta''| (which may cancel): 1e-12 of it.
    lin = _controller(model).linearization
    rng = np.random.default_rng(19)
    for x in full_states(model, rng, 25):
        theta, theta_dot, tau = x[0:2], x[4:6], x[8:12]
        acc = model.joint_acceleration(theta, theta_dot, tau)
        force = model.interaction_force(theta, tau)
        expected = np.array(
            [theta[0], theta_dot[0], acc[0], theta[1], theta_dot[1], acc[1], force[0], force[1]]
        )
        scale = np.concatenate(
            [
                np.ones(2),
                np.abs(model.A(theta)) @ np.abs(tau) + np.abs(model.B(theta, theta_dot)),
                np.abs(model.D(theta)) @ np.abs(tau),
            ]
        )
        scale = scale[[0, 0, 2, 1, 1, 3, 4, 5]]
        z = lin.normal_coordinates(x)
        assert np.all(np.abs(z - expected) <= 1e-12 * scale), np.abs(z - expected) / scale


# ------------------------------------------------------------- every mechanism
def _variants():
    """(case, motion, internal definition) for every motion output kind ("object", and the
    first arm whose grasp alone fixes the pose and has no self-motion joint) and every
    definition of the internal coordinates that applies to the case."""
    out = []
    for name, (factory, _) in CASES.items():
        mech = factory()
        arms = [
            g.arm
            for g in mech.grasps
            if g.kind.constraints == mech.object.pose_size
            and not any(j.startswith(g.arm + ".") for j in mech.self_motion)
        ]
        motions = ["object"] + arms[:1]  # the first such arm (runtime)
        definitions = []
        for definition in ("paper", "virtual_linkage"):
            try:
                check_internal_definition(mech, definition)
                definitions.append(definition)
            except ParameterError:
                pass
        out += [(name, motion, d) for motion in motions for d in definitions]
    return out


VARIANTS = _variants()


@functools.lru_cache(maxsize=None)
def _linearized(name, motion, definition):
    """(system, its LinearizingFeedback), built once per variant."""
    system = ExtendedSystem(CASES[name][0](), motion, definition)
    return system, LinearizingFeedback(system)


def test_variants_cover_every_kind():
    """The variants below include arm and object motion outputs, both definitions, pins
    and rigid grasps, and self-motion channels."""
    assert {m == "object" for _, m, _ in VARIANTS} == {True, False}
    assert {d for *_, d in VARIANTS} == {"paper", "virtual_linkage"}
    assert len(VARIANTS) >= 12


@pytest.mark.parametrize("name, motion, definition", VARIANTS, ids=[f"{n}-{m}-{d}" for n, m, d in VARIANTS])
def test_relative_degrees_of_every_chain(name, motion, definition):
    """Derived, not assumed (eq. (11) generalized): every motion and self-motion output
    has relative degree 3 (u = tau' reaches the accelerations through tau), every internal
    coordinate t = E w relative degree 1 (w is affine in tau with a full-rank map); the
    outputs count the actuators, and the normal layout places y, y', y'' of each
    third-order channel and t of each internal one in order."""
    system, lin = _linearized(name, motion, definition)
    mech = system.mechanism
    kinds = [c.kind for c in system.channels]
    assert lin.relative_degrees == tuple(1 if k is ChannelKind.INTERNAL else 3 for k in kinds)
    assert len(kinds) == mech.joint_count
    assert kinds.count(ChannelKind.MOTION) == mech.object.pose_size
    assert kinds.count(ChannelKind.INTERNAL) == mech.internal_count
    assert kinds.count(ChannelKind.SELF_MOTION) == len(mech.self_motion)
    starts = np.cumsum([0, *lin.relative_degrees])[:-1]
    np.testing.assert_array_equal(lin.layout.third, [starts[i] + np.arange(3) for i in system.third_order])
    np.testing.assert_array_equal(lin.layout.internal, starts[system.internal])


@pytest.mark.parametrize("name, motion, definition", VARIANTS, ids=[f"{n}-{m}-{d}" for n, m, d in VARIANTS])
def test_phi_and_normal_coordinates_against_the_plant(name, motion, definition):
    """Phi is the plant's map from the torques to (y'', t), and z = (y, y', y''; t).

    On the plant (``_plant_flow``: a ReducedPlant whose chart coordinates are the
    third-order outputs, E written from its definition) the chart accelerations y'' and
    the internal coordinates t are affine in tau, and y''' = d y''/d tau u + ..., t' =
    d t/d tau u + ...: so Phi's rows are d(y'', t)/d tau, measured exactly by differences
    at torque steps T (the typical torque scale; affine, so no truncation). Rounding:
    ~eps |(y'', t)| / T per entry with |(y'', t)| <~ 1e2 |Phi| T here (the velocity
    products): 1e-11 of max |Phi row| (measured <= 1e-13). z: (c, c', c'') of the chart
    and t, the accelerations and t relative to their sum-of-terms scale, 1e-10 (the
    Lie-derivative graph and the plant take different operation orders on the same
    physics; measured <= 1e-13)."""
    system, lin = _linearized(name, motion, definition)
    flow = PlantFlow(system)
    factory, s0 = CASES[name]
    q0, pose0 = Chart(factory()).configuration(s0)  # the case's own chart
    centre = np.array(flow.plant.chart.from_configuration(q0, pose0), dtype=float)
    rng = np.random.default_rng(len(VARIANTS) + VARIANTS.index((name, motion, definition)))
    torque = torque_scale(flow.mechanism)
    n = flow.n
    for s, tau in chart_states(flow.mechanism, flow.plant.chart, [centre], rng, 4):
        x = flow.state(s, tau)
        phi, _, z = lin.evaluate(x)
        base = np.concatenate(flow.measure(s, tau))
        columns = (
            np.column_stack(
                [np.concatenate(flow.measure(s, tau + torque * np.eye(n)[j])) - base for j in range(n)]
            )
            / torque
        )
        expected = np.empty_like(columns)
        third = len(system.third_order)
        expected[system.third_order], expected[system.internal] = columns[:third], columns[third:]
        rows = np.abs(expected).max(axis=1, keepdims=True)
        assert np.all(np.abs(phi - expected) <= 1e-11 * rows), np.abs(phi - expected) / rows
        m = flow.m
        y = np.column_stack([s[:m], s[m:], base[:third]])  # (n_third, 3)
        scale = np.abs(columns[:third]) @ np.abs(tau) + np.abs(base[:third]) + 1.0
        np.testing.assert_allclose(z[lin.layout.third][:, 0:2], y[:, 0:2], rtol=0, atol=1e-12)
        assert np.all(np.abs(z[lin.layout.third][:, 2] - y[:, 2]) <= 1e-10 * scale)
        t_scale = np.abs(columns[third:]) @ np.abs(tau) + 1.0
        assert np.all(np.abs(z[lin.layout.internal] - base[third:]) <= 1e-10 * t_scale)
