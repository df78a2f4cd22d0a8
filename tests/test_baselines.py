"""Baseline controllers: each does what its law says, and each drives the plant on an easy case.

Paper's five-bar. The unit tests evaluate a law at states sampled by ``_random_states``
(left elbow and closure away from singular poses, |sin theta2|, |sin theta4| > 0.2),
completed to the general state x = [q (4), q_dot (4), tau (4)] by that module's own
closure, and check the law's defining property with the FiveBar's own closed-form A, B, D,
eq. (4) and (6) (the laws use the general model's CasADi map: two implementations).
Equalities solved by LAPACK hold to a few ulps times the condition number of the matrix
solved (cond <= ~1e3 at these states), hence rtol 1e-9 relative to the largest term. The
QP is checked against closed forms and against scipy's independent solvers.

Any chain. On two 3-R arms rigidly holding a box (``_mechanisms.CASES['dual_arm_box']``:
heavy links, a rigid object, internal force and moment), every law is checked against
the independent KKT model of ``_kkt_reference`` and run in closed loop; leader-follower
refuses the chains it does not apply to.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import linprog

import _random_states
from _random_states import extended_states
from closedchain import CallableTrajectory, Circle, FiveBar, ReducedPlant, simulate
from closedchain.control.baselines import (
    BASELINES,
    AlgebraicForceController,
    LQRController,
    LeaderFollowerController,
    MinimumNormController,
    OptimalLoadController,
    make_controller,
    pd_gains,
)
from closedchain.errors import ParameterError, SingularConfigurationError

CIRCLE = Circle((0.5, 1.4), 0.15, 2.0)  # the easy case: starts at (0.65, 1.4)
START = CIRCLE.sample(0.0).position
FORCE_D = np.array([1.0, 1.5])  # N, ConstantForce() default
MODEL = FiveBar()
LEFT = MODEL.mechanism().joint_slice("left")  # theta1, theta2 in q
N_Q = 4


def full_state(short):
    """The general state [q, q_dot, tau] (12,) of a five-bar state [theta_L, theta_L', tau]
    (8,): the right arm by ``_random_states``' own closure (not the package's)."""
    return _random_states.full_state(MODEL, short)


def theta_of(x):
    return x[LEFT]


def rates_of(x):
    return x[N_Q : 2 * N_Q][LEFT]


STATES = [full_state(x) for x in extended_states(MODEL, np.random.default_rng(7), 6)]


def _near_path_states():
    """(t, x) near the circle's reference: 3 mrad, 30 mrad/s off, torque state random.

    Far states (STATES) demand accelerations no torques within 150 N m can
    give; these keep the QP's demand feasible so that its constraints decide.
    """
    rng = np.random.default_rng(3)
    probe = MinimumNormController(MODEL, CIRCLE)
    states = []
    for t in 0.25 * np.arange(8):
        theta_d = probe.reference.sample(t).third
        states.append(
            (
                float(t),
                full_state(
                    np.concatenate(
                        [
                            theta_d[0] + rng.normal(0, 3e-3, 2),
                            theta_d[1] + rng.normal(0, 3e-2, 2),
                            rng.uniform(-100, 100, 4),
                        ]
                    )
                ),
            )
        )
    return states


NEAR_PATH = _near_path_states()


def _pd_command(controller, t, x):
    """a_cmd recomputed here from the PD law and the controller's gains (2,) rad/s^2."""
    theta_d = controller.reference.sample(t).third
    error = (theta_d[0] - theta_of(x) + np.pi) % (2 * np.pi) - np.pi
    return theta_d[2] + controller.kd * (theta_d[1] - rates_of(x)) + controller.kp * error


def _scale(*arrays):
    return max(float(np.max(np.abs(a))) for a in arrays)


# ------------------------------------------------------------------ gains
def test_pd_gains_place_the_poles():
    kp, kd = pd_gains((-10.0, -86.67))
    assert (kp, kd) == pytest.approx((866.7, 96.67), rel=1e-12)
    for poles in ((-10.0, -86.67), (-86.67 + 50j, -86.67 - 50j)):
        kp, kd = pd_gains(poles)
        np.testing.assert_allclose(
            np.sort_complex(np.roots([1.0, kd, kp])), np.sort_complex(np.array(poles, complex)), rtol=1e-12
        )
    for bad in ((10.0, -86.67), (-1 + 1j, -2 - 1j), (-1.0,)):
        with pytest.raises(ParameterError):
            pd_gains(bad)


# ------------------------------------------------------- 2. minimum norm
@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0, 1.0), (1.0, 4.0, 0.5, 2.0)])
def test_minimum_norm_torques_have_least_norm(weights):
    controller = MinimumNormController(MODEL, CIRCLE, torque_weights=weights)
    w = np.diag(weights)
    rng = np.random.default_rng(1)
    for k, x in enumerate(STATES):
        t = 0.1 * k
        tau = controller.evaluate(t, x).torque
        a_cmd = _pd_command(controller, t, x)
        acceleration = MODEL.joint_acceleration(theta_of(x), rates_of(x), tau)
        scale = _scale(a_cmd, MODEL.B(theta_of(x), rates_of(x)))
        np.testing.assert_allclose(acceleration, a_cmd, rtol=0, atol=1e-9 * scale)
        null = null_space(MODEL.A(theta_of(x)))  # (4, 2): same acceleration
        # Optimality: the W-gradient is orthogonal to every direction keeping the acceleration.
        assert np.max(np.abs(null.T @ w @ tau)) < 1e-9 * np.linalg.norm(w @ tau)
        for z in rng.normal(size=(5, 2)):
            other = tau + null @ z * 0.1 * np.linalg.norm(tau)
            np.testing.assert_allclose(
                MODEL.joint_acceleration(theta_of(x), rates_of(x), other),
                acceleration,
                atol=1e-9 * _scale(a_cmd, acceleration),
            )
            assert other @ w @ other > tau @ w @ tau
    # Unweighted: the textbook pseudo-inverse.
    if weights == (1.0, 1.0, 1.0, 1.0):
        x = STATES[0]
        rhs = _pd_command(controller, 0.0, x) - MODEL.B(theta_of(x), rates_of(x))
        np.testing.assert_allclose(
            controller.evaluate(0.0, x).torque, np.linalg.pinv(MODEL.A(theta_of(x))) @ rhs, rtol=1e-9
        )


# -------------------------------------------------- 3. algebraic forces
def test_algebraic_distribution_gives_acceleration_and_force():
    def setpoint(t):
        return np.array([3.0 * np.sin(t), -2.0 + t]), np.array([3.0 * np.cos(t), 1.0])

    controller = AlgebraicForceController(MODEL, CIRCLE, force_setpoint=setpoint)
    for k, x in enumerate(STATES):
        t = 0.13 * k
        output = controller.evaluate(t, x)
        a_cmd = _pd_command(controller, t, x)
        np.testing.assert_allclose(
            MODEL.joint_acceleration(theta_of(x), rates_of(x), output.torque),
            a_cmd,
            rtol=0,
            atol=1e-9 * _scale(a_cmd, MODEL.B(theta_of(x), rates_of(x))),
        )
        np.testing.assert_allclose(
            MODEL.interaction_force(theta_of(x), output.torque),
            setpoint(t)[0],
            rtol=0,
            atol=1e-9 * _scale(output.torque),
        )
        np.testing.assert_allclose(output.force_desired, setpoint(t)[0])


# --------------------------------------------------- 4. leader-follower
def test_leader_follower_law():
    """Unclipped: theta'' = a_cmd, F2 = F2_cmd, and F_I = F_d + m (p'' - a_d) - 2 K e - 2 B e'."""
    controller = LeaderFollowerController(MODEL, CIRCLE, torque_limit=None)
    assert (controller.leader, controller.followers) == ("left", ("right",))
    assert controller.stiffness == pytest.approx(5.0 * 866.7)
    assert controller.damping == pytest.approx(5.0 * 96.67)
    for k, x in enumerate(STATES):
        t = 0.1 * k
        tau = controller.evaluate(t, x).torque
        theta, rates = theta_of(x), rates_of(x)
        a_cmd = _pd_command(controller, t, x)
        np.testing.assert_allclose(
            MODEL.joint_acceleration(theta, rates, tau),
            a_cmd,
            rtol=0,
            atol=1e-9 * _scale(a_cmd, MODEL.B(theta, rates)),
        )
        _, force_right = MODEL.arm_forces(theta, tau)
        np.testing.assert_allclose(force_right, controller.follower_wrenches(t, x)[0], rtol=1e-9)
        sample = CIRCLE.sample(t)
        p, v = MODEL.object_position(theta), MODEL.object_velocity(theta, rates)
        p_ddot = MODEL.object_acceleration(theta, tau)
        expected = (
            FORCE_D
            + 10.0 * (p_ddot - sample.acceleration)
            - 2 * controller.stiffness * (sample.position - p)
            - 2 * controller.damping * (sample.velocity - v)
        )
        np.testing.assert_allclose(
            MODEL.interaction_force(theta, tau), expected, rtol=0, atol=1e-8 * _scale(expected, force_right)
        )


def test_leader_follower_clips_the_follower_and_the_leader_compensates():
    controller = LeaderFollowerController(MODEL, CIRCLE, torque_limit=20.0)
    x = STATES[1].copy()
    x[N_Q : 2 * N_Q] = 0.0
    tau = controller.evaluate(0.0, x).torque
    unclipped = LeaderFollowerController(MODEL, CIRCLE, torque_limit=None).evaluate(0.0, x).torque
    assert np.max(np.abs(unclipped[2:4])) > 20.0  # the limit is active ...
    assert np.max(np.abs(tau[2:4])) <= 20.0 + 1e-12
    a_cmd = _pd_command(controller, 0.0, x)  # ... yet the motion is kept
    np.testing.assert_allclose(MODEL.joint_acceleration(theta_of(x), rates_of(x), tau), a_cmd, rtol=1e-9)


# ----------------------------------------------- 5. optimal distribution
def _qp_data(controller, t, x):
    a_matrix, d_matrix = MODEL.A(theta_of(x)), MODEL.D(theta_of(x))
    rhs = _pd_command(controller, t, x) - MODEL.B(theta_of(x), rates_of(x))
    return a_matrix, d_matrix, rhs


def test_qp_equals_closed_form_when_constraints_inactive():
    """Band and limits present but not binding: tau = W^-1 A^T (A W^-1 A^T)^-1 r."""
    weights = np.array([1.0, 3.0, 0.5, 2.0])
    for t, x in NEAR_PATH[:4] + [(0.1 * k, x) for k, x in enumerate(STATES[:3])]:
        probe = OptimalLoadController(MODEL, CIRCLE, torque_weights=weights)
        a_matrix, d_matrix, rhs = _qp_data(probe, t, x)
        w_inv = np.diag(1.0 / weights)
        closed = w_inv @ a_matrix.T @ np.linalg.solve(a_matrix @ w_inv @ a_matrix.T, rhs)
        margin = np.abs(d_matrix @ closed - FORCE_D) + 1.0  # band 1 N wider than needed
        controller = OptimalLoadController(
            MODEL,
            CIRCLE,
            torque_weights=weights,
            force_tolerance=tuple(margin),
            torque_limit=float(np.max(np.abs(closed))) + 1.0,
        )
        np.testing.assert_allclose(
            controller.evaluate(t, x).torque, closed, rtol=1e-8, atol=1e-9 * np.max(np.abs(closed))
        )


def _assert_kkt(tau, a_matrix, d_matrix, rhs, force_d, tolerance, limit):
    """Certificate of optimality of min 1/2 |tau|^2 s.t. A tau = r, G tau <= h (convex: KKT suffices).

    With the active rows G_a (slack < 1e-7 of the scale), there must be lambda
    and mu >= 0 with tau + A^T lambda + G_a^T mu = 0: solved by least squares,
    the residual must vanish (1e-8 relative) and mu >= -1e-8 |tau|.
    """
    g_matrix = np.vstack([d_matrix, -d_matrix, np.eye(4), -np.eye(4)])
    h = np.concatenate([force_d + tolerance, -(force_d - tolerance), np.full(8, limit)])
    slack = h - g_matrix @ tau
    active = slack < 1e-7 * _scale(h, g_matrix @ tau)
    basis = np.vstack([a_matrix, g_matrix[active]]).T
    multipliers, *_ = np.linalg.lstsq(basis, -tau, rcond=None)
    assert np.linalg.norm(basis @ multipliers + tau) < 1e-8 * np.linalg.norm(tau)
    assert np.all(multipliers[2:] >= -1e-8 * np.linalg.norm(tau)), multipliers


def test_qp_satisfies_active_constraints_and_is_optimal():
    """Limits and band that bind: constraints hold to 1e-9 and the KKT conditions hold.

    Gravity alone needs ~50-100 N m, so limits of 30-50 N m bind; half-widths
    of 5-80 N about F_d bind where the minimum-norm F_I (up to ~170 N off) lies outside.
    """
    counts = {"band": 0, "limit": 0, "solved": 0}
    for tolerance, limit in ((5.0, 60.0), (30.0, 40.0), (50.0, 50.0), (80.0, 30.0)):
        tolerance = np.array([tolerance, tolerance])
        for t, x in NEAR_PATH:
            controller = OptimalLoadController(
                MODEL, CIRCLE, torque_limit=limit, force_tolerance=tuple(tolerance)
            )
            a_matrix, d_matrix, rhs = _qp_data(controller, t, x)
            tau = controller.evaluate(t, x).torque
            if controller.stats.relaxed:
                continue  # demand beyond the limits
            counts["solved"] += 1
            scale = _scale(rhs, a_matrix @ np.abs(tau))
            np.testing.assert_allclose(a_matrix @ tau, rhs, rtol=0, atol=1e-9 * scale)
            assert np.all(np.abs(tau) <= limit + 1e-9)
            force_error = d_matrix @ tau - FORCE_D
            assert np.all(np.abs(force_error) <= tolerance + 1e-9)
            counts["band"] += bool(np.any(np.abs(force_error) > tolerance - 1e-6))
            counts["limit"] += bool(np.any(np.abs(tau) > limit - 1e-6))
            _assert_kkt(tau, a_matrix, d_matrix, rhs, FORCE_D, tolerance, limit)
    # The test exercises what it claims: both kinds of constraint bind somewhere.
    assert counts["band"] >= 4 and counts["limit"] >= 3 and counts["solved"] >= 12, counts


def test_qp_minimax_matches_a_linear_program():
    """The "max_abs" QP reaches the LP optimum (HiGHS) and beats the sum-of-squares largest torque.

    A 50 N band leaves the torques room (a tight band pins them to a vertex).
    Measured agreement ~1e-11 N m; bound 1e-6 N m, above the eps = 1e-8
    regularisation's < eps |tau|^2 / (2 s) ~ 1e-5 estimate only in the worst case.
    """
    limit, tolerance = 150.0, np.array([50.0, 50.0])
    solved = improved = 0
    for t, x in NEAR_PATH:
        controller = OptimalLoadController(
            MODEL, CIRCLE, objective="max_abs", force_tolerance=tuple(tolerance)
        )
        a_matrix, d_matrix, rhs = _qp_data(controller, t, x)
        tau = controller.evaluate(t, x).torque
        if controller.stats.relaxed:
            continue
        solved += 1
        # LP in (tau, s): min s, A tau = r, |tau_i| <= s, band; solved by HiGHS.
        eye, col = np.eye(4), -np.ones((4, 1))
        a_ub = np.vstack(
            [
                np.hstack([eye, col]),
                np.hstack([-eye, col]),
                np.hstack([d_matrix, np.zeros((2, 1))]),
                np.hstack([-d_matrix, np.zeros((2, 1))]),
            ]
        )
        b_ub = np.concatenate([np.zeros(8), FORCE_D + tolerance, -(FORCE_D - tolerance)])
        lp = linprog(
            np.r_[0, 0, 0, 0, 1.0],
            A_ub=a_ub,
            b_ub=b_ub,
            A_eq=np.hstack([a_matrix, np.zeros((2, 1))]),
            b_eq=rhs,
            bounds=[(-limit, limit)] * 4 + [(0, limit)],
            method="highs",
        )
        assert lp.status == 0, lp.message
        assert np.max(np.abs(tau)) == pytest.approx(lp.x[4], abs=1e-6)
        np.testing.assert_allclose(a_matrix @ tau, rhs, atol=1e-9 * _scale(rhs, a_matrix @ np.abs(tau)))
        sum_squares = OptimalLoadController(MODEL, CIRCLE, force_tolerance=tuple(tolerance))
        largest = np.max(np.abs(sum_squares.evaluate(t, x).torque))
        assert np.max(np.abs(tau)) <= largest + 1e-6
        improved += np.max(np.abs(tau)) < largest - 1.0
    assert solved >= 6 and improved >= 4


def test_qp_relaxes_an_infeasible_demand_within_limits_and_band():
    t, x = NEAR_PATH[2]
    x = full_state(np.concatenate([theta_of(x) + [0.1, 0.0], rates_of(x), x[2 * N_Q :]]))
    # 0.1 rad off in theta1 (the closure redone): Kp e ~ 87 rad/s^2
    controller = OptimalLoadController(MODEL, CIRCLE, torque_limit=50.0)
    tau = controller.evaluate(t, x).torque
    assert controller.stats.relaxed == 1
    assert np.all(np.abs(tau) <= 50.0 + 1e-9)
    assert np.all(np.abs(MODEL.interaction_force(theta_of(x), tau) - FORCE_D) <= 5.0 + 1e-6)
    # Closer to the demanded acceleration than clipping the minimum-norm torques.
    a_matrix, _, rhs = _qp_data(controller, t, x)
    clipped = np.clip(MinimumNormController(MODEL, CIRCLE).evaluate(t, x).torque, -50, 50)
    assert np.linalg.norm(a_matrix @ tau - rhs) < np.linalg.norm(a_matrix @ clipped - rhs)
    assert controller.stats.summary()["solves"] == 2 and controller.stats.solve_time[0] > 0


# ------------------------------------------------------------------ 6. LQR
def test_lqr_linearization_and_closed_loop():
    controller = LQRController(MODEL, CIRCLE)
    theta0, tau0 = controller.y0, controller.tau0  # the left arm's joints
    np.testing.assert_allclose(controller.q0, np.r_[theta0, MODEL.right_angles(theta0)], atol=1e-12)
    np.testing.assert_allclose(
        MODEL.object_position(theta0), CIRCLE.sample(1.0).position, atol=1e-12
    )  # half the period
    # The operating point is an equilibrium with the force set-point.
    np.testing.assert_allclose(MODEL.joint_acceleration(theta0, np.zeros(2), tau0), 0, atol=1e-9)
    np.testing.assert_allclose(MODEL.interaction_force(theta0, tau0), FORCE_D, atol=1e-9)
    # The linearisation agrees with central differences of the model (error ~ h^2 ~ 1e-10).
    h = 1e-5

    def rate(s, tau):
        return np.concatenate([s[2:4], MODEL.joint_acceleration(s[0:2], s[2:4], tau)])

    s0 = np.concatenate([theta0, np.zeros(2)])
    a_fd = np.column_stack([(rate(s0 + h * e, tau0) - rate(s0 - h * e, tau0)) / (2 * h) for e in np.eye(4)])
    b_fd = np.column_stack([(rate(s0, tau0 + h * e) - rate(s0, tau0 - h * e)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(controller.a_lin, a_fd, atol=1e-6 * np.max(np.abs(a_fd)))
    np.testing.assert_allclose(controller.b_lin, b_fd, atol=1e-6 * np.max(np.abs(b_fd)))
    # The gain stabilises the linearisation it was designed on ...
    eigenvalues = np.linalg.eigvals(controller.a_lin - controller.b_lin @ controller.gain)
    assert np.max(eigenvalues.real) < 0
    np.testing.assert_allclose(
        np.sort_complex(eigenvalues), np.sort_complex(controller.closed_loop_poles), rtol=1e-8
    )
    # ... with poles near the PD law's -10, -86.67 (the gravity stiffness moves them; 2 %).
    np.testing.assert_allclose(np.sort(eigenvalues.real), [-86.67, -86.67, -10, -10], rtol=0.02)
    # Without the gravity stiffness the weights give exactly s^2 + Kd s + Kp on each joint.
    import control

    a_free = controller.a_lin.copy()
    a_free[2:4, 0:2] = 0
    gain, _, poles = control.lqr(a_free, controller.b_lin, controller.q_matrix, controller.r_matrix)
    np.testing.assert_allclose(np.sort(poles.real), [-86.67, -86.67, -10, -10], rtol=1e-6)


def test_lqr_feedforward_is_exact_at_the_operating_point():
    """On the reference at theta0 at rest, the torques are the static ones: tau = tau0."""
    point = np.array([0.35, 1.4])
    stay = CallableTrajectory(lambda t: (point, np.zeros(2), np.zeros(2), np.zeros(2)))
    controller = LQRController(MODEL, stay, operating_point=point)
    x = full_state(np.concatenate([controller.y0, np.zeros(6)]))
    np.testing.assert_allclose(controller.evaluate(0.3, x).torque, controller.tau0, atol=1e-9)
    # Off the point, the linear model's torques differ from the true static ones (its premise).
    other = np.array([0.6, 1.5])
    moved = CallableTrajectory(lambda t: (other, np.zeros(2), np.zeros(2), np.zeros(2)))
    controller = LQRController(MODEL, moved, operating_point=point)
    theta = MODEL.left_arm.inverse_kinematics(other)
    x = full_state(np.concatenate([theta, np.zeros(6)]))
    static = MODEL.equilibrium_torques(theta, FORCE_D)
    difference = np.abs(controller.evaluate(0.0, x).torque - static)
    assert 0.1 < difference.max() < 0.5 * np.abs(static).max()


# ------------------------------------------------------- singular configurations
def _stretched(arm):
    """A state (12,) at rest with the left or the right arm nearly stretched (cond > 1e6)."""
    if arm == "left":  # theta2 = -1e-5 rad: cond(A) ~ 8e10
        theta = np.array([np.pi / 3, -1e-5])
    else:  # object 4e-12 m inside the right arm's reach:
        phi = 2 * np.pi / 3  # theta4 = 4e-6 rad, cond(Gamma2) ~ 1.2e6
        point = np.array([1.0, 0.0]) + (2.0 - 4e-12) * np.array([np.cos(phi), np.sin(phi)])
        theta = MODEL.left_arm.inverse_kinematics(point)
    return full_state(np.concatenate([theta, np.zeros(6)]))


@pytest.mark.parametrize(
    "name, arm, matrix",
    [
        ("minimum_norm", "left", "A"),
        ("algebraic_force", "left", "Phi"),
        ("optimal_load", "left", "A"),
        ("leader_follower", "right", "J_right"),
    ],
)
def test_singular_configuration_raises_naming_t_and_cond(name, arm, matrix):
    controller = make_controller(name, MODEL, CIRCLE)
    with pytest.raises(
        SingularConfigurationError,
        match=rf"t = 0\.25 s: {matrix} is singular.*"
        rf"cond\({matrix}\) = .* > limit 1e\+06",
    ):
        controller.evaluate(0.25, _stretched(arm))


def test_lqr_refuses_a_singular_operating_point():
    with pytest.raises(SingularConfigurationError):
        LQRController(MODEL, CIRCLE, operating_point=MODEL.object_position(theta_of(_stretched("left"))))


def test_make_controller_passes_the_torque_limit_where_used():
    assert make_controller("optimal_load", MODEL, CIRCLE, torque_limit=80.0).torque_limit == 80.0
    assert make_controller("leader_follower", MODEL, CIRCLE, torque_limit=80.0).torque_limit == 80.0
    # ignored where the law has no use for it (the plant clips): accepted, right class
    from closedchain import TrajectoryForceController

    assert type(make_controller("minimum_norm", MODEL, CIRCLE, torque_limit=80.0)) is MinimumNormController
    assert type(make_controller("paper", MODEL, CIRCLE, torque_limit=80.0)) is TrajectoryForceController


def test_bad_options_raise():
    with pytest.raises(ParameterError):
        OptimalLoadController(MODEL, CIRCLE, objective="median")
    with pytest.raises(ParameterError):
        MinimumNormController(MODEL, CIRCLE, torque_weights=(1, 1, 0, 1))
    with pytest.raises(ParameterError):
        MinimumNormController(MODEL, CIRCLE, torque_weights=(1, 1, 1))  # one per joint
    with pytest.raises(ParameterError):
        AlgebraicForceController(MODEL, CIRCLE, force_setpoint=lambda t: (np.ones(3), np.zeros(3)))
    with pytest.raises(ParameterError):
        LQRController(MODEL, CIRCLE, position_poles=(-10 + 30j, -10 - 30j))  # zeta 0.32
    with pytest.raises(ParameterError):
        make_controller("pid", MODEL, CIRCLE)


# -------------------------------------------------------- closed loop, easy case
_RUNS: dict = {}
_PLANT = ReducedPlant(FiveBar(), torque_limit=150.0)  # one plant: its compiled step is shared


def _run(name):
    if name not in _RUNS:
        controller = make_controller(name, MODEL, CIRCLE, torque_limit=150.0)
        result = simulate(_PLANT, controller, initial_position=START, duration=1.0)
        _RUNS[name] = (controller, result)
    return _RUNS[name]


@pytest.mark.parametrize("name", list(BASELINES))
def test_each_controller_tracks_the_easy_circle(name):
    """From rest on the circle (desired speed 0.47 m/s at once), 150 N m limit, 1 s, h = 1 ms.

    Bounds. The velocity step alone gives, under error poles -10 and -86.67,
    a peak error v0 (e^-10t - e^-86.67t) / 76.67 <= 4.1 mm at t = 28 ms; the
    paper's loop and the saturating start add up to ~6.5 mm: bound 8 mm. From
    0.5 s on the transient has decayed by e^-5 (< 0.03 mm); what remains is the
    model error of the LQR's linearisation (~0.3 mm): bound 0.5 mm.
    """
    controller, result = _run(name)
    # ran to its end; the tolerances are this test's own bounds below (a law that does
    # not hold F_d, or not from the start, misses the default run limits' 1 N by design)
    assert result.completed, result.message
    error = np.linalg.norm(result.position - result.position_desired, axis=1)
    late = result.time >= 0.5
    assert error.max() < 8e-3
    assert error[late].max() < 5e-4
    force_error = np.abs(result.interaction_force - result.interaction_force_desired)
    assert np.all(np.abs(result.torque) <= 150.0 + 1e-9)
    if name in ("paper", "algebraic_force", "leader_follower"):
        assert force_error[late].max() < 0.1  # on the path: F_I = F_d
    if name.startswith("optimal_load"):
        # The band holds where the QP imposes it, D(theta_k) tau_k; the record pairs tau_k
        # with theta_(k+1), one held period later: drift |dD/dt tau| h ~ 0.02 N measured.
        assert force_error.max() <= 5.0 + 0.05
        assert controller.stats.summary()["solves"] >= 1001


def test_minimum_norm_leaves_the_internal_force_uncontrolled():
    """The claim it illustrates: with no force control F_I is far from F_d on the path."""
    _, result = _run("minimum_norm")
    late = result.time >= 0.5
    force_error = np.abs(result.interaction_force - result.interaction_force_desired)[late]
    assert force_error.max() > 10.0


# ========================================================= any chain: a box held by two arms
from _kkt_reference import KKTReference  # noqa: E402
from _mechanisms import CASES  # noqa: E402

from closedchain import ConstantForce, Hold, Line, Turning  # noqa: E402
from closedchain.model.closure import Chart  # noqa: E402

BOX = CASES["dual_arm_box"][0]()  # 3-R arms of 1 kg links, rigid grasps, 2 kg box
BOX_START = CASES["dual_arm_box"][1]  # (x, y, angle) = (0, 0.55 m, 0.1 rad)
BOX_PATH = Turning(Line((0.0, 0.55), (0.04, 0.58), 0.5, "minimum_jerk"), 0.1, 0.15, 0.5)
BOX_FORCE = np.array([10.0, 0.0, 0.0])  # (FIx, FIy, MI) = w1 - w2: a 5 N squeeze
BOX_KKT = KKTReference(BOX)
BOX_CHART = Chart(BOX)
GENERAL = (
    "minimum_norm",
    "algebraic_force",
    "leader_follower",
    "optimal_load",
    "optimal_load_minimax",
    "lqr",
)


def _box(name, **options):
    return make_controller(name, BOX, BOX_PATH, force_setpoint=ConstantForce(tuple(BOX_FORCE)), **options)


def _box_states():
    """(t, x, pose, pose_dot) near the box's reference (1 mm, 10 mrad; 1 cm/s, 0.1 rad/s off):
    consistent states made by the chart, checked by the KKT model's own closure below."""
    rng = np.random.default_rng(11)
    probe = _box("minimum_norm")
    states = []
    for t in np.linspace(0.0, 0.5, 6):
        ref = probe.reference.sample(t).third
        s = ref[0] + rng.normal(0, [1e-3, 1e-3, 1e-2])
        s_dot = ref[1] + rng.normal(0, [1e-2, 1e-2, 1e-1])
        q, pose = BOX_CHART.configuration(s)
        q_dot, pose_dot = BOX_CHART.rates(q, pose, s_dot)
        q, q_dot, pose, pose_dot = (np.asarray(v, float) for v in (q, q_dot, pose, pose_dot))
        assert max(BOX_KKT.closure_residuals(q, q_dot, pose, pose_dot)) < 1e-12
        states.append((float(t), np.concatenate([q, q_dot, rng.uniform(-10, 10, 6)]), pose, pose_dot))
    return states


BOX_STATES = _box_states()


def _box_response(x, pose, pose_dot, tau):
    """(pose'' (3,), t = w1 - w2 (3,)) of the torques tau by the independent KKT model."""
    _, pose_ddot, wrenches, _ = BOX_KKT.solve(x[0:6], x[6:12], pose, pose_dot, tau)
    return pose_ddot, wrenches[0] - wrenches[1]


def _box_command(controller, t, pose, pose_dot):
    """a_cmd (3,) recomputed from the PD law on (x, y, angle), the angle error wrapped."""
    ref = controller.reference.sample(t).third
    error = ref[0] - pose
    error[2] = (error[2] + np.pi) % (2 * np.pi) - np.pi
    return ref[2] + controller.kd * (ref[1] - pose_dot) + controller.kp * error


def _box_maps(x, pose, pose_dot):
    """A, B, D, d0 of the box by unit torques through the KKT model (the map is affine)."""
    zero = _box_response(x, pose, pose_dot, np.zeros(6))
    columns = [_box_response(x, pose, pose_dot, e) for e in np.eye(6)]
    a_matrix = np.column_stack([c[0] - zero[0] for c in columns])
    d_matrix = np.column_stack([c[1] - zero[1] for c in columns])
    return a_matrix, zero[0], d_matrix, zero[1]


def test_channels_of_a_box_against_the_kkt_model():
    controller = _box("minimum_norm")
    assert [c.name for c in controller.system.channels] == ["x", "y", "angle", "FIx", "FIy", "MI"]
    for _, x, pose, pose_dot in BOX_STATES[:3]:
        values = controller.channel_map.values(x)
        np.testing.assert_allclose(values.y, pose, atol=1e-12)
        np.testing.assert_allclose(values.y_dot, pose_dot, atol=1e-12)
        for got, expected in zip((values.A, values.B, values.D, values.offset), _box_maps(x, pose, pose_dot)):
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))


def test_minimum_norm_on_a_box_gives_the_acceleration_with_least_norm():
    controller = _box("minimum_norm")
    rng = np.random.default_rng(5)
    for t, x, pose, pose_dot in BOX_STATES:
        tau = controller.evaluate(t, x).torque
        a_cmd = _box_command(controller, t, pose, pose_dot)
        accel, _ = _box_response(x, pose, pose_dot, tau)
        np.testing.assert_allclose(accel, a_cmd, rtol=0, atol=1e-8 * _scale(a_cmd, accel))
        a_matrix, *_ = _box_maps(x, pose, pose_dot)
        null = null_space(a_matrix)  # (6, 3)
        assert null.shape == (6, 3)
        assert np.max(np.abs(null.T @ tau)) < 1e-8 * np.linalg.norm(tau)
        for z in rng.normal(size=(4, 3)):
            other = tau + null @ z * 0.1 * np.linalg.norm(tau)
            np.testing.assert_allclose(
                _box_response(x, pose, pose_dot, other)[0], accel, atol=1e-8 * _scale(a_cmd, accel)
            )
            assert other @ other > tau @ tau


def test_algebraic_distribution_on_a_box_holds_the_internal_force():
    controller = _box("algebraic_force")
    for t, x, pose, pose_dot in BOX_STATES:
        output = controller.evaluate(t, x)
        a_cmd = _box_command(controller, t, pose, pose_dot)
        accel, internal = _box_response(x, pose, pose_dot, output.torque)
        np.testing.assert_allclose(accel, a_cmd, rtol=0, atol=1e-8 * _scale(a_cmd, accel))
        np.testing.assert_allclose(internal, BOX_FORCE, rtol=0, atol=1e-8 * _scale(internal, 1.0))
        np.testing.assert_allclose(output.force_desired, BOX_FORCE)


@pytest.mark.parametrize("objective", ["sum_squares", "max_abs"])
def test_qp_on_a_box_keeps_limits_band_and_motion(objective):
    """Limits of 11 N m and a 1 N (N m) band bind (the algebraic distribution's torques reach
    ~17 N m, the minimum-norm ones leave t 25-37 N off): the torques stay within both, and,
    unless the demand had to be relaxed (2 of the 6 states here), give the commanded
    acceleration."""
    limit, band = 11.0, 1.0
    counts = {"limit": 0, "band": 0, "exact": 0}
    for t, x, pose, pose_dot in BOX_STATES:
        controller = _box("optimal_load", objective=objective, torque_limit=limit, force_tolerance=band)
        tau = controller.evaluate(t, x).torque
        accel, internal = _box_response(x, pose, pose_dot, tau)
        assert np.all(np.abs(tau) <= limit + 1e-9)
        assert np.all(np.abs(internal - BOX_FORCE) <= band + 1e-7)
        counts["limit"] += bool(np.any(np.abs(tau) > limit - 1e-6))
        counts["band"] += bool(np.any(np.abs(internal - BOX_FORCE) > band - 1e-6))
        if not controller.stats.relaxed:
            counts["exact"] += 1
            a_cmd = _box_command(controller, t, pose, pose_dot)
            np.testing.assert_allclose(accel, a_cmd, rtol=0, atol=1e-7 * _scale(a_cmd, accel))
    assert counts["band"] >= 3 and counts["limit"] >= 1 and counts["exact"] >= 3, counts


def test_leader_follower_on_a_box_keeps_the_motion():
    controller = _box("leader_follower", torque_limit=None)
    assert (controller.leader, controller.followers) == ("left", ("right",))
    for t, x, pose, pose_dot in BOX_STATES:
        tau = controller.evaluate(t, x).torque
        a_cmd = _box_command(controller, t, pose, pose_dot)
        accel, _ = _box_response(x, pose, pose_dot, tau)
        np.testing.assert_allclose(accel, a_cmd, rtol=0, atol=1e-8 * _scale(a_cmd, accel))


@pytest.mark.parametrize(
    "case, reason",
    [("three_finger_disc", "no arm whose joints alone"), ("redundant_box", "self-motion joints")],
)
def test_leader_follower_refuses_chains_without_a_leader(case, reason):
    factory, start = CASES[case]
    mechanism = factory()
    options = {"self_motion_setpoint": tuple(start[3:])} if mechanism.self_motion else {}
    force = ConstantForce((0.0,) * mechanism.internal_count)
    with pytest.raises(ParameterError, match=rf"mechanism '{mechanism.name}'.*{reason}"):
        make_controller("leader_follower", mechanism, Hold(tuple(start[:2])), force_setpoint=force, **options)


def test_lqr_on_a_box_is_exact_at_its_operating_point():
    """At rest at the operating point (the path's pose at 0.25 s) with its reference, tau =
    tau0, which (KKT) holds the box at rest with t = t_d; the design's closed loop is stable."""
    controller = _box_run("lqr")[0]
    np.testing.assert_allclose(controller.pose0, BOX_PATH.sample(0.25).pose_jet(3)[0], atol=1e-12)
    assert np.max(controller.closed_loop_poles.real) < 0
    q0, pose0 = controller.q0, controller.pose0
    x = np.concatenate([q0, np.zeros(6), np.zeros(6)])
    desired = np.zeros((4, 3))
    desired[0] = pose0
    np.testing.assert_allclose(controller.feedforward(0.0, desired), controller.tau0, atol=1e-9)
    # Elsewhere on the path: the feedforward plus K times the (pose, rate) error of x.
    reference = controller.reference.sample(0.0).third
    np.testing.assert_allclose(
        controller.evaluate(0.0, x).torque,
        controller.feedforward(0.0, reference)
        + controller.gain @ np.concatenate([reference[0] - pose0, reference[1]]),
        atol=1e-9,
    )
    accel, internal = _box_response(x, pose0, np.zeros(3), controller.tau0)
    np.testing.assert_allclose(accel, 0.0, atol=1e-9)
    np.testing.assert_allclose(internal, BOX_FORCE, atol=1e-9)


_BOX_RUNS: dict = {}
_BOX_PLANT = ReducedPlant(BOX, torque_limit=100.0)  # one plant: its compiled step is shared


def _box_run(name):
    if name not in _BOX_RUNS:
        controller = _box(name, torque_limit=100.0)
        result = simulate(_BOX_PLANT, controller, initial_position=tuple(BOX_START), duration=0.3)
        _BOX_RUNS[name] = (controller, result)
    return _BOX_RUNS[name]


@pytest.mark.parametrize("name", GENERAL)
def test_each_general_baseline_drives_the_box(name):
    """0.3 s of the turning path from rest on its start: every law tracks (the motion is
    slow, errors stay at um and urad) and each does what it claims with the internal force."""
    controller, result = _box_run(name)
    assert result.completed, result.message  # the tolerances: the bounds below
    assert result.position_error.max() < 1e-4 and result.angle_error.max() < 1e-3
    assert result.layout.internal == ("FIx", "FIy", "MI")
    force_error = np.abs(result.internal - result.internal_desired)
    late = result.time >= 0.05
    if name == "algebraic_force":
        assert force_error[late].max() < 0.05  # t = t_d at every sample (less drift)
    if name == "minimum_norm":
        assert force_error[late].max() > 5.0  # no force control
    if name.startswith("optimal_load"):
        # the band (5 per coordinate) at each sample; the record pairs tau_k with the state
        # one held period later (drift ~ |dD/dt tau| h)
        assert force_error.max() <= 5.0 + 0.05
        assert controller.stats.summary()["solves"] >= 301


def test_qp_without_a_band_reports_an_infeasible_solve(monkeypatch):
    """force_tolerance=None and a solver that finds nothing (the motion softened too): the
    controller's own error, naming the limits and that there was no band (not a TypeError
    from the band's bounds, None without a band)."""
    from closedchain.control.baselines.optimal import InfeasibleLoadDistributionError

    t, x = NEAR_PATH[0]
    controller = OptimalLoadController(MODEL, CIRCLE, force_tolerance=None, torque_limit=50.0)
    a_matrix, d_matrix, rhs = _qp_data(controller, t, x)
    monkeypatch.setattr(OptimalLoadController, "_solve_once", lambda self, *args, **options: None)
    with pytest.raises(InfeasibleLoadDistributionError, match=r"t = 0 s: .*50.* N m.*no internal-force band"):
        controller.solve(t, a_matrix, rhs, d_matrix)


def test_uses_torque_limit_refuses_an_unknown_name_in_one_line():
    from closedchain.control.baselines import uses_torque_limit

    with pytest.raises(ParameterError, match=r"^controller = 'pid': expected one of paper, .*lqr$"):
        uses_torque_limit("pid")


@pytest.mark.parametrize("reported", [None, float("nan")])
def test_qp_times_the_solver_itself_when_it_reports_no_time(monkeypatch, reported):
    """A back-end that reports no solve time (None) or NaN: the recorded solver time is the
    wall time around its call, finite, positive and within the whole call's time (never a
    NaN median in a results file)."""
    import qpsolvers

    solve_problem = qpsolvers.solve_problem

    def silent(problem, solver, **options):
        solution = solve_problem(problem, solver=solver, **options)
        solution.solve_time = reported
        return solution

    monkeypatch.setattr(qpsolvers, "solve_problem", silent)
    t, x = NEAR_PATH[0]
    controller = OptimalLoadController(MODEL, CIRCLE)
    controller.evaluate(t, x)
    solve, call = np.array(controller.stats.solve_time), np.array(controller.stats.call_time)
    assert solve.size == 1 and np.all(np.isfinite(solve)) and np.all(solve > 0) and np.all(solve <= call)
    assert all(np.isfinite(v) for v in controller.stats.summary().values())


@pytest.mark.parametrize("part, name", [("D", "D"), ("offset", "d0")])
def test_qp_names_a_non_finite_internal_force_map_not_the_condition_number(monkeypatch, part, name):
    """A well-conditioned A (cond(A W^-1/2) = 4.1 here) but D or d0 not finite: the error says
    which, not "cond(A) = ... > limit" (false here)."""
    t, x = NEAR_PATH[0]
    controller = OptimalLoadController(MODEL, CIRCLE)
    values = controller.channel_map.values(x)
    spoiled = values._replace(**{part: np.full_like(getattr(values, part), np.nan)})
    monkeypatch.setattr(type(controller.channel_map), "values", lambda self, state: spoiled)
    with pytest.raises(
        SingularConfigurationError, match=rf"t = 0 s: {name} is not finite at theta = "
    ) as error:
        controller.evaluate(t, x)
    assert "cond(" not in str(error.value)
