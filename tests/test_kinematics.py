"""Kinematics of TwoLinkArm and FiveBar: FK/IK, Jacobian and its rates, closure rates, reach errors.

References are independent of the package: hand-written forward kinematics
and a circle-intersection inverse kinematics (tests/_random_states.py),
central finite differences with the step and the error budget stated at
each check, and sympy differentiation of the tip along a polynomial joint
curve for the IK derivatives.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from _random_states import ELBOW_SETS, LINK_SETS, circle_ik, jac, make_model, sample_state, tip, wrap
from closedchain import FiveBar, SingularConfigurationError, TwoLinkArm, UnreachableError

EPS = np.finfo(float).eps


def random_arm(rng, sign=None) -> TwoLinkArm:
    base = tuple(rng.uniform(-1.0, 1.0, 2))
    links = tuple(rng.uniform(0.4, 1.6, 2))
    sign = int(rng.choice([-1, 1])) if sign is None else sign
    return TwoLinkArm(base=base, links=links, elbow_sign=sign, name="test arm")


def random_q(rng, sign, min_sin=0.2):
    lo = math.asin(min_sin)
    return np.array([rng.uniform(-math.pi, math.pi), sign * rng.uniform(lo, math.pi - lo)])


def random_point_in_annulus(rng, arm, rel_margin=1e-3):
    inner, outer = arm.reach
    r = rng.uniform(inner + rel_margin * outer, outer * (1.0 - rel_margin))
    phi = rng.uniform(-math.pi, math.pi)
    return np.asarray(arm.base) + r * np.array([math.cos(phi), math.sin(phi)])


# ------------------------------------------------------------------- FK / IK
def test_arm_forward_kinematics_matches_hand_formula():
    # 1e-14 m: the same few trig terms summed in another order; rounding ~ a few eps * 3 m.
    rng = np.random.default_rng(1)
    for _ in range(100):
        arm = random_arm(rng)
        q = rng.uniform(-4, 4, 2)
        np.testing.assert_allclose(arm.forward_kinematics(q), tip(arm.base, arm.links, q), rtol=0, atol=1e-14)
        joints = arm.joint_positions(q)
        np.testing.assert_allclose(joints[0], arm.base, atol=0)
        np.testing.assert_allclose(np.linalg.norm(joints[1] - joints[0]), arm.links[0], atol=1e-14)
        np.testing.assert_allclose(joints[2], arm.forward_kinematics(q), atol=1e-15)


def test_arm_ik_round_trip_from_points():
    """fk(ik(p)) = p over the annulus (up to 1e-3 of the reach from its edges).

    The residual is well conditioned even where q itself is not (near the
    edges an arccos amplifies rounding in q2, but the tip moves only by
    l1 l2 sin(q2) dq2 ~ eps): 1e-12 m is > 100x the expected ~1e-15 m.
    """
    rng = np.random.default_rng(2)
    for _ in range(200):
        arm = random_arm(rng)
        p = random_point_in_annulus(rng, arm)
        q = arm.inverse_kinematics(p)
        np.testing.assert_allclose(tip(arm.base, arm.links, q), p, rtol=0, atol=1e-12)
        assert np.sign(q[1]) == arm.elbow_sign
        assert -math.pi < q[0] <= math.pi


def test_arm_ik_recovers_the_joint_angles():
    """ik(fk(q)) = q (mod 2 pi) when sign(q2) = elbow_sign; also equals the circle IK.

    |sin q2| > 0.2 bounds the arccos amplification of rounding by 5, so the
    angles agree to ~1e-15 rad; tolerance 1e-10 rad.
    """
    rng = np.random.default_rng(3)
    for _ in range(200):
        arm = random_arm(rng)
        q = random_q(rng, arm.elbow_sign)
        p = tip(arm.base, arm.links, q)
        q_ik = arm.inverse_kinematics(p)
        np.testing.assert_allclose(wrap(q_ik - q), 0.0, atol=1e-10)
        np.testing.assert_allclose(
            wrap(q_ik - circle_ik(arm.base, arm.links, p, arm.elbow_sign)), 0.0, atol=1e-10
        )


@pytest.mark.parametrize("signs", ELBOW_SETS)
@pytest.mark.parametrize("lengths", LINK_SETS)
def test_chain_inverse_kinematics(lengths, signs):
    """FiveBar.inverse_kinematics puts both tips on the point with the chosen elbow signs.

    Tolerances as in the arm round trip (1e-12 m on tips, 1e-10 rad on angles
    with |sin| > 0.2).
    """
    model = make_model(lengths, signs)
    rng = np.random.default_rng(4)
    for _ in range(20):
        theta_L, theta_R, _, _ = sample_state(model, rng)
        p = tip((0.0, 0.0), model.left_links, theta_L)
        theta = model.inverse_kinematics(p)
        assert theta.shape == (4,)
        np.testing.assert_allclose(tip((0.0, 0.0), model.left_links, theta[:2]), p, atol=1e-12)
        np.testing.assert_allclose(
            tip((model.base_separation, 0.0), model.right_links, theta[2:]), p, atol=1e-12
        )
        assert (np.sign(theta[1]), np.sign(theta[3])) == tuple(signs)
        np.testing.assert_allclose(wrap(theta[:2] - theta_L), 0.0, atol=1e-10)
        np.testing.assert_allclose(wrap(theta[2:] - theta_R), 0.0, atol=1e-10)
        np.testing.assert_allclose(model.object_position(theta_L), p, atol=1e-14)
        np.testing.assert_allclose(wrap(model.right_angles(theta_L) - theta_R), 0.0, atol=1e-10)


# ------------------------------------------------------- Jacobian and rates
# Central differences, f'(x) ~ (f(x + h) - f(x - h)) / (2h): truncation h^2/6 |f'''|,
# rounding ~eps |f| / h. Arms here have |base| + l1 + l2 < 4.6 m and joint rates <= 3 rad/s.


def test_jacobian_against_finite_differences_of_fk():
    """Gamma = d fk / d q. h = 1e-6 rad: rounding eps * 4.6 m / 1e-6 ~ 1e-9, truncation
    1e-12/6 * 3.2 m ~ 5e-13; atol 1e-8 m/rad (> 10x), entries are O(1) m/rad."""
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(100):
        arm = random_arm(rng)
        q = rng.uniform(-4, 4, 2)
        fd = np.column_stack(
            [
                (arm.forward_kinematics(q + h * e) - arm.forward_kinematics(q - h * e)) / (2 * h)
                for e in np.eye(2)
            ]
        )
        np.testing.assert_allclose(arm.jacobian(q), fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(arm.jacobian(q), jac(arm.links, q), rtol=0, atol=1e-14)


def test_jacobian_rate_against_finite_differences():
    """d/dt Gamma(q + t q') at t = 0. h = 1e-6 s: rounding eps * 3.2 / 1e-6 ~ 7e-10,
    truncation h^2/6 * |q'|^3 * 3.2 < 2e-11; atol 1e-8 (entries up to ~10)."""
    rng = np.random.default_rng(6)
    h = 1e-6
    for _ in range(100):
        arm = random_arm(rng)
        q, q_dot = rng.uniform(-4, 4, 2), rng.uniform(-3, 3, 2)
        fd = (arm.jacobian(q + h * q_dot) - arm.jacobian(q - h * q_dot)) / (2 * h)
        np.testing.assert_allclose(arm.jacobian_rate(q, q_dot), fd, rtol=0, atol=1e-8)


def test_jacobian_second_rate_against_finite_differences():
    """d^2/dt^2 Gamma(q(t)) along q(t) = q + q' t + q'' t^2 / 2.

    (a) second central difference of Gamma, h = 1e-4 s: rounding 4 eps |Gamma| / h^2
        ~ 3e-7, truncation h^2/12 |d^4 Gamma/dt^4| ~ 1e-9 * (|q'|^4 + ...) * 3.2 < 1e-6;
        atol 1e-5 (entries up to ~50).
    (b) central difference of jacobian_rate(q(t), q'(t)), h = 1e-6 s: rounding
        eps * 30 / 1e-6 ~ 7e-9, truncation < 1e-9; atol 1e-7.
    """
    rng = np.random.default_rng(7)
    for _ in range(100):
        arm = random_arm(rng)
        q, q_dot, q_ddot = rng.uniform(-4, 4, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)

        def q_at(t):
            return q + q_dot * t + 0.5 * q_ddot * t * t

        expected = arm.jacobian_second_rate(q, q_dot, q_ddot)
        h = 1e-4
        fd2 = (arm.jacobian(q_at(h)) - 2 * arm.jacobian(q) + arm.jacobian(q_at(-h))) / h**2
        np.testing.assert_allclose(expected, fd2, rtol=0, atol=1e-5)
        h = 1e-6
        fd1 = (
            arm.jacobian_rate(q_at(h), q_dot + q_ddot * h) - arm.jacobian_rate(q_at(-h), q_dot - q_ddot * h)
        ) / (2 * h)
        np.testing.assert_allclose(expected, fd1, rtol=0, atol=1e-7)


# ----------------------------------------------------- IK time derivatives
def _tip_derivatives_function():
    """numpy function of (l1, l2, bx, by, q0, w, a, j) -> (p, p', p'', p''') at t = 0
    for the tip along q(t) = q0 + w t + a t^2/2 + j t^3/6, by sympy differentiation."""
    sp = pytest.importorskip("sympy")
    t, l1, l2, bx, by = sp.symbols("t l1 l2 bx by", real=True)
    q0 = sp.symbols("q0_1:3", real=True)
    w = sp.symbols("w1:3", real=True)
    a = sp.symbols("a1:3", real=True)
    j = sp.symbols("j1:3", real=True)
    q = [q0[i] + w[i] * t + a[i] * t**2 / 2 + j[i] * t**3 / 6 for i in range(2)]
    p = sp.Matrix(
        [bx + l1 * sp.cos(q[0]) + l2 * sp.cos(q[0] + q[1]), by + l1 * sp.sin(q[0]) + l2 * sp.sin(q[0] + q[1])]
    )
    derivatives = [p]
    for _ in range(3):
        derivatives.append(derivatives[-1].diff(t))
    at_zero = [d.subs(t, 0) for d in derivatives]
    return sp.lambdify((l1, l2, bx, by, q0, w, a, j), at_zero, "numpy")


@pytest.fixture(scope="module")
def tip_derivatives():
    return _tip_derivatives_function()


def test_inverse_kinematics_derivatives_recover_the_joint_curve(tip_derivatives):
    """From the tip's p, p', p'', p''' (exact, by sympy) the arm returns q, q', q'', q'''.

    Three 2x2 solves with cond(Gamma) <~ 40 (|sin q2| > 0.3, l1/l2 in [1/4, 4]):
    each result is exact to ~cond * eps ~ 1e-14 relative to its right-hand side.
    Those right-hand sides are bounded by a few times
    scale = 1 + |j| + |w| |a| + |w|^3 (the terms of the jerk equation
    j = Gamma q3 + 2 Gamma' q2 + Gamma'' q1 with q1, q2, q3 = q', q'', q'''),
    so atol 1e-11 * scale is > 100x the expected error (measured worst ~1e-12
    against atol ~5e-10), and any wrong factor (e.g. 1 instead of 2 Gamma' q'')
    is O(1).
    """
    rng = np.random.default_rng(8)
    for _ in range(100):
        arm = random_arm(rng)
        q0 = random_q(rng, arm.elbow_sign, min_sin=0.3)
        w, a, j = rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2), rng.uniform(-20, 20, 2)
        p, v, acc, jerk = (
            np.asarray(x, float).ravel() for x in tip_derivatives(*arm.links, *arm.base, q0, w, a, j)
        )
        q, q_dot, q_ddot, q_dddot = arm.inverse_kinematics_derivatives(p, v, acc, jerk)
        wm, am, jm = np.abs(w).max(), np.abs(a).max(), np.abs(j).max()
        scale = 1.0 + jm + wm * am + wm**3
        np.testing.assert_allclose(wrap(q - q0), 0.0, atol=1e-11)
        np.testing.assert_allclose(q_dot, w, rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(q_ddot, a, rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(q_dddot, j, rtol=0, atol=1e-11 * scale)


def test_inverse_kinematics_derivatives_refuse_a_singular_pose():
    arm = TwoLinkArm(links=(1.0, 1.0))
    # 1e-6 inside the outer reach: the elbow is ~2.8e-3 rad from stretched, cond ~1.8e3 > 1e3.
    p = np.array([2.0 * (1 - 1e-6), 0.0])
    with pytest.raises(SingularConfigurationError, match="condition number"):
        arm.inverse_kinematics_derivatives(p, np.zeros(2), np.zeros(2), np.zeros(2), cond_limit=1e3)


# ---------------------------------------------------------- closure rates
@pytest.mark.parametrize("signs", ELBOW_SETS)
@pytest.mark.parametrize("lengths", LINK_SETS)
def test_right_rates_closure(lengths, signs):
    """Gamma2 w_R = Gamma1 w_L, and w_R = d/dt right_angles(theta_L + t w_L).

    Closure: products of O(1) numbers, atol 1e-12 m/s (rounding ~1e-15).
    Finite difference, h = 1e-6 s: right_angles goes through arccos, whose slope
    is 1/|sin theta4| < 5 here, so rounding is ~5 eps * 3 / h ~ 3e-9 rad/s;
    truncation h^2/6 |d^3 theta_R/dt^3| ~ 1e-10; atol 1e-7 * (1 + |w_R|).
    """
    model = make_model(lengths, signs)
    rng = np.random.default_rng(9)
    h = 1e-6
    for _ in range(10):
        theta_L, theta_R, w_L, w_R_own = sample_state(model, rng)
        w_R = model.right_rates(theta_L, w_L)
        np.testing.assert_allclose(
            model.Gamma2(theta_L) @ w_R, model.Gamma1(theta_L) @ w_L, rtol=0, atol=1e-12
        )
        # against the test's own Jacobians (cond <~ 30, so ~1e-14 expected)
        np.testing.assert_allclose(w_R, w_R_own, rtol=0, atol=1e-10 * (1 + np.abs(w_R).max()))
        fd = wrap(model.right_angles(theta_L + h * w_L) - model.right_angles(theta_L - h * w_L)) / (2 * h)
        np.testing.assert_allclose(fd, w_R, rtol=0, atol=1e-7 * (1 + np.abs(w_R).max()))
        np.testing.assert_allclose(
            model.object_velocity(theta_L, w_L), jac(model.left_links, theta_L) @ w_L, rtol=0, atol=1e-12
        )


# ------------------------------------------------------------ reach errors
def _assert_one_line_naming(error, point, reach):
    message = str(error.value)
    assert "\n" not in message
    assert f"({point[0]:.6g}, {point[1]:.6g})" in message
    for radius in reach:
        assert re.search(rf"\b{re.escape(f'{radius:.6g}')}\b", message), (radius, message)


@pytest.mark.parametrize("point", [(2.5, 0.0), (0.0, -1.71), (0.2, 0.1), (0.0, 0.0), (1.7, 0.0), (0.3, 0.0)])
def test_unreachable_point_raises_for_the_arm(point):
    """Outside the open annulus 0.3 < r < 1.7 (l1 = 1.0, l2 = 0.7): beyond, inside, on the edges."""
    arm = TwoLinkArm(links=(1.0, 0.7), name="left arm")
    with pytest.raises(UnreachableError) as error:
        arm.inverse_kinematics(point)
    _assert_one_line_naming(error, point, (0.3, 1.7))
    assert "left arm" in str(error.value)


def test_points_just_inside_the_annulus_are_reachable():
    arm = TwoLinkArm(links=(1.0, 0.7))
    for r in (0.3 * (1 + 1e-9), 1.7 * (1 - 1e-9)):
        q = arm.inverse_kinematics((0.0, r))
        np.testing.assert_allclose(tip(arm.base, arm.links, q), (0.0, r), atol=1e-12)


def test_chain_ik_names_the_arm_that_cannot_reach():
    model = FiveBar()  # both arms reach 0 < r < 2 about their bases (0, 0) and (1, 0)
    left_only = (-1.5, 0.0)  # 1.5 m from the left base, 2.5 m from the right base
    with pytest.raises(UnreachableError) as error:
        model.inverse_kinematics(left_only)
    _assert_one_line_naming(error, left_only, (0.0, 2.0))
    assert "right arm" in str(error.value)
    right_only = (2.5, 0.0)  # 2.5 m from the left base, 1.5 m from the right base
    with pytest.raises(UnreachableError) as error:
        model.inverse_kinematics(right_only)
    _assert_one_line_naming(error, right_only, (0.0, 2.0))
    assert "left arm" in str(error.value)
    # the closure of a left-arm pose whose tip the right arm cannot reach
    with pytest.raises(UnreachableError, match="right arm"):
        model.right_angles(np.array([math.pi, 0.5]))  # tip near (-1.88, -0.48): 2.9 m from (1, 0)
