"""FiveBar's reduced dynamics against an independent full-coordinate KKT formulation.

Written from scratch here, with none of closedchain's H, C, G, A, B, D or Jacobians:

* generalized coordinates q = (theta1, theta2, theta3, theta4);
* the object (mass m) rides on the left tip p_L(theta1, theta2); links are massless,
  so T = 1/2 m |d/dt p_L|^2 and V = m g p_L,y;
* loop closure phi(q) = p_L(theta1, theta2) - p_R(theta3, theta4) = 0, with the
  right base at (l0, 0);
* Lagrange's equations with multipliers: M q'' + c + g = tau + J^T lambda, J = d phi/d q,
  together with the closure at acceleration level J q'' + J' q' = 0, solved as
  one 6x6 system [[M, -J^T], [J, 0]] [q''; lambda] = [tau - c - g; -J' q'].

M, c, g, J and J' q' come from CasADi automatic differentiation of T, V and phi.

Sign of the multiplier: M, c and g have no theta3, theta4 entries (massless right
arm, object on the left tip) and d phi / d theta_R = -Gamma2, so the rows of theta3,
theta4 read 0 = tau_R - Gamma2^T lambda, i.e. tau_R = Gamma2^T lambda. The massless right
arm is in static balance, so tau_R = Gamma2^T F2 with F2 the force the right arm
exerts on the object: lambda = F2. The left rows then give Gamma1^T (m p'' + m g e_y
- F2) = tau_L, so F1 = m p'' + m g e_y - F2 is the left arm's force on the object.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from _random_states import ELBOW_SETS, LINK_SETS, make_model, sample_state  # noqa: E402

STATES_PER_CASE = 5  # 3 link sets x 4 assembly modes x 5 = 60 states
#: Tolerance for quantities solved from the two formulations (see test docstring).
RTOL = 1e-10


def _build_kkt_function():
    """CasADi function (lengths(5), m, g, q(4), qd(4)) -> M, c, g, J, J'q', p_L, dp/dq_L,
    d(dp/dq_L qd)/dq qd."""
    lengths = ca.SX.sym("l", 5)
    m, g = ca.SX.sym("m"), ca.SX.sym("g")
    q, qd = ca.SX.sym("q", 4), ca.SX.sym("qd", 4)
    l0, l1, l2, l3, l4 = (lengths[i] for i in range(5))
    p_left = ca.vertcat(
        l1 * ca.cos(q[0]) + l2 * ca.cos(q[0] + q[1]), l1 * ca.sin(q[0]) + l2 * ca.sin(q[0] + q[1])
    )
    p_right = ca.vertcat(
        l0 + l3 * ca.cos(q[2]) + l4 * ca.cos(q[2] + q[3]), l3 * ca.sin(q[2]) + l4 * ca.sin(q[2] + q[3])
    )
    velocity = ca.jtimes(p_left, q, qd)  # d/dt p_L
    kinetic = 0.5 * m * ca.dot(velocity, velocity)
    potential = m * g * p_left[1]
    mass_matrix = ca.hessian(kinetic, qd)[0]
    # d/dt dT/dq' - dT/dq = M q'' + [d(dT/dq')/dq] q' - dT/dq
    coriolis = ca.jtimes(ca.gradient(kinetic, qd), q, qd) - ca.gradient(kinetic, q)
    gravity = ca.gradient(potential, q)
    phi = p_left - p_right
    jac_phi = ca.jacobian(phi, q)
    jac_phi_dot_qd = ca.jtimes(ca.mtimes(jac_phi, qd), q, qd)
    # object acceleration p'' = (dp_L/dq) q'' + [d/dq (dp_L/dq q')] q'
    dp_dq = ca.jacobian(p_left, q)
    dp_dq_dot_qd = ca.jtimes(ca.mtimes(dp_dq, qd), q, qd)
    return ca.Function(
        "kkt",
        [lengths, m, g, q, qd],
        [mass_matrix, coriolis, gravity, jac_phi, jac_phi_dot_qd, phi, dp_dq, dp_dq_dot_qd],
    )


KKT = _build_kkt_function()


def kkt_solve(model, theta, rates, tau):
    """Full-coordinate solution: returns q'' (4,), lambda (2,), p'' (2,), and cond of the KKT matrix."""
    lengths = [model.base_separation, *model.left_links, *model.right_links]
    out = [np.array(x) for x in KKT(lengths, model.object_mass, model.gravity, theta, rates)]
    mass_matrix, coriolis, gravity, jac_phi, jac_phi_dot_qd, phi, dp_dq, dp_dq_dot_qd = out
    assert np.abs(phi).max() < 1e-12, "state does not satisfy the closure"
    assert np.abs(jac_phi @ rates).max() < 1e-12, "rates do not satisfy the closure"
    kkt = np.block([[mass_matrix, -jac_phi.T], [jac_phi, np.zeros((2, 2))]])
    rhs = np.concatenate([tau - coriolis.ravel() - gravity.ravel(), -jac_phi_dot_qd.ravel()])
    solution = np.linalg.solve(kkt, rhs)
    q_ddot, lam = solution[:4], solution[4:]
    p_ddot = dp_dq @ q_ddot + dp_dq_dot_qd.ravel()
    return q_ddot, lam, p_ddot, np.linalg.cond(kkt)


def _states():
    rng = np.random.default_rng(20240611)
    for lengths in LINK_SETS:
        for signs in ELBOW_SETS:
            model = make_model(lengths, signs)
            for _ in range(STATES_PER_CASE):
                theta_L, theta_R, w_L, w_R = sample_state(model, rng)
                tau = rng.uniform(-60.0, 60.0, 4)
                yield model, theta_L, theta_R, w_L, w_R, tau


CASES = list(_states())


def _close(actual, expected, scale, what):
    """|actual - expected| <= RTOL * (|expected| + scale), component-wise."""
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, err_msg=what)


def test_enough_states_and_all_modes():
    assert len(CASES) >= 50
    assert {m.elbow_signs for m, *_ in CASES} == set(ELBOW_SETS)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_reduced_model_matches_kkt(case):
    """Accelerations and forces of eqs. (1)-(7) agree with the KKT solution.

    Tolerance: both sides solve the same linear equations in double precision,
    so they differ by ~cond * eps relative to the solution's size. With |sin
    theta2|, |sin theta4| > 0.2 the KKT matrices have cond < 1e4 (asserted;
    ~6e2 measured), so the expected difference is < 1e4 * 2.2e-16 ~ 2e-12 of
    the scale; RTOL 1e-10 leaves a factor ~50 over that bound (the measured
    worst is ~3e-14) yet catches any error in a term (a wrong sign, a missing
    Coriolis term or a wrong length changes the result at O(1e-2) or more).
    Scales: accelerations 1 + |q''|_max rad/s^2, forces 1 + |F|_max N.
    """
    model, theta_L, theta_R, w_L, w_R, tau = CASES[case]
    theta = np.concatenate([theta_L, theta_R])
    rates = np.concatenate([w_L, w_R])
    q_ddot, lam, p_ddot, cond = kkt_solve(model, theta, rates, tau)
    assert cond < 1e4

    # the package's closure finds the same right-arm angles as the test's circle IK;
    # 1e-10 rad: both are O(1) trig evaluations whose rounding (~1e-16) is amplified
    # at most by 1/|sin theta4| < 5 through arccos, i.e. ~1e-15 rad expected.
    right = model.right_angles(theta_L)
    np.testing.assert_allclose(np.angle(np.exp(1j * (right - theta_R))), 0.0, atol=1e-10)

    acc_scale = 1.0 + np.abs(q_ddot).max()
    _close(model.joint_acceleration(theta_L, w_L, tau), q_ddot[:2], acc_scale, "theta_L''")
    _close(model.A(theta_L) @ tau + model.B(theta_L, w_L), q_ddot[:2], acc_scale, "A tau + B")

    m, g = model.object_mass, model.gravity
    force_2 = lam
    force_1 = m * p_ddot + np.array([0.0, m * g]) - force_2
    force_scale = 1.0 + max(np.abs(force_1).max(), np.abs(force_2).max())
    f1, f2 = model.arm_forces(theta_L, tau)
    _close(f1, force_1, force_scale, "F1")
    _close(f2, force_2, force_scale, "F2")
    _close(model.interaction_force(theta_L, tau), force_1 - force_2, force_scale, "F_I")
    _close(model.D(theta_L) @ tau, force_1 - force_2, force_scale, "D tau")
    _close(model.object_acceleration(theta_L, tau), p_ddot, acc_scale * max(model.left_links), "p''")


@pytest.mark.parametrize("case", range(0, len(CASES), 3))
def test_right_arm_acceleration_closure(case):
    """theta_R'' of the KKT solution keeps the tips together at acceleration level.

    (a) with the package's arm Jacobians: Gamma2 theta_R'' + Gamma2' theta_R' =
        Gamma1 theta_L'' + Gamma1' theta_L' (tolerance as above: RTOL of the
        acceleration scale, the terms being O(1) products of O(1) factors);
    (b) theta_R'' = d/dt FiveBar.right_rates(theta_L(t), theta_L'(t)) along the
        KKT motion, by a central difference with h = 1e-6 s: truncation
        ~h^2 |d^3 w_R/dt^3| / 6 ~ 1e-10 and rounding ~eps |w_R| / h ~ 2e-9 (with
        |w_R| up to ~7 rad/s); atol 1e-7 * acc_scale is > 30x that (measured worst
        3e-10 * acc_scale) while a wrong right-rate formula would be off at O(1).
    """
    model, theta_L, theta_R, w_L, w_R, tau = CASES[case]
    q_ddot, _, _, _ = kkt_solve(model, np.concatenate([theta_L, theta_R]), np.concatenate([w_L, w_R]), tau)
    a_L, a_R = q_ddot[:2], q_ddot[2:]
    acc_scale = 1.0 + np.abs(q_ddot).max()
    left, right = model.left_arm, model.right_arm
    tip_acc_left = left.jacobian(theta_L) @ a_L + left.jacobian_rate(theta_L, w_L) @ w_L
    tip_acc_right = right.jacobian(theta_R) @ a_R + right.jacobian_rate(theta_R, w_R) @ w_R
    _close(tip_acc_right, tip_acc_left, acc_scale * max(model.left_links), "tip accelerations")

    h = 1e-6

    def rates_at(t):
        return model.right_rates(theta_L + w_L * t + 0.5 * a_L * t * t, w_L + a_L * t)

    np.testing.assert_allclose(model.right_rates(theta_L, w_L), w_R, rtol=RTOL, atol=RTOL)
    fd = (rates_at(h) - rates_at(-h)) / (2.0 * h)
    np.testing.assert_allclose(fd, a_R, rtol=0.0, atol=1e-7 * acc_scale)


def test_kkt_detects_a_wrong_model():
    """The comparison has teeth: a plant with 10 % more mass disagrees at O(1e-2)."""
    model, theta_L, theta_R, w_L, w_R, tau = CASES[0]
    heavier = make_model(
        (model.base_separation, *model.left_links, *model.right_links),
        model.elbow_signs,
        mass=1.1 * model.object_mass,
    )
    q_ddot, _, _, _ = kkt_solve(model, np.concatenate([theta_L, theta_R]), np.concatenate([w_L, w_R]), tau)
    wrong = heavier.joint_acceleration(theta_L, w_L, tau)
    assert np.abs(wrong - q_ddot[:2]).max() > 1e-3 * (1.0 + np.abs(q_ddot).max())
    assert math.isfinite(float(np.abs(wrong).max()))


def test_symbolic_object_mass_gives_the_numeric_model():
    """FiveBar(object_mass=SX symbol), as the sweep builds its plant: substituting a mass
    gives the numeric model of that mass (same expressions, so to rounding: 1e-12)."""
    import dataclasses
    from closedchain.errors import ParameterError

    mass = ca.SX.sym("m")
    rng = np.random.default_rng(12)
    for lengths in LINK_SETS:
        numeric = make_model(lengths, mass=7.5)
        symbolic = dataclasses.replace(numeric, object_mass=mass)
        theta, _, theta_dot, _ = sample_state(numeric, rng)
        tau = rng.normal(0.0, 20.0, 4)
        f = ca.Function(
            "f", [mass], [symbolic.joint_acceleration(ca.SX(theta), ca.SX(theta_dot), ca.SX(tau))]
        )
        np.testing.assert_allclose(
            np.asarray(f(7.5)).ravel(),
            numeric.joint_acceleration(theta, theta_dot, tau),
            rtol=1e-12,
            atol=1e-12,
        )
    with pytest.raises(ParameterError, match="object_mass = -1"):
        dataclasses.replace(numeric, object_mass=-1.0)
