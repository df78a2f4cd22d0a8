"""The linearizing feedback u = alpha + beta v really gives theta''' = v_pos, F_I' = v_F.

Yun & Kumar (1991), eqs. (14)-(16), (18)-(27). The check is independent of the
CasADi-derived Lie derivatives: on the *plant* side, the numpy model
equations theta'' = A tau + B (eq. (4)) and F_I = D tau (eq. (6)) are
differentiated in time by central finite differences along the flow of the
dynamically extended system, x' = (theta_dot, A tau + B, u), with the u that
the controller's alpha(x) and beta(x) produce for a random v.

Finite-difference error budget (x +/- eps x', eps = 5e-5 s, Richardson
extrapolation R = (4 D(eps/2) - D(eps)) / 3 of the central difference D):

* truncation: the central difference is O(eps^2) and R is O(eps^4). The
  outputs are affine in tau and smooth in theta, theta_dot; the largest
  measured truncation term (torque rates up to ~2e4 N m/s, accelerations up
  to ~2e3 rad/s^2) is ~1.5e-9 at eps = 1e-4 and falls 16x per halving of eps,
  i.e. ~1e-10 at 5e-5.
* rounding: ~ 2.2e-16 |theta''| / eps ~ 4e-12 |theta''| (x ~3 for R), i.e.
  ~2e-8 rad/s^3 absolute at the largest |theta''|.

Both are measured relative to the size of what the difference resolves,
|v_i| + |b_i| (b = drift, so |Phi u| <= |v| + |b|): the terms b and Phi u
can be far larger than v and cancel (up to |b|/|v| ~ 150 for the light
object with short links). Measured worst over the 240 states: 5.7e-10;
tolerance 1e-8 (margin ~17), still far below what an error of the feedback
produces (a wrong drift term or a wrong Phi shows up at order 1e-2 or more,
see test_wrong_mass_breaks_only_the_position_channels).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from closedchain import FiveBar, LinearizingFeedback

from _random_states import extended_states as random_states

#: (model, number of states); 4 x 60 = 240 random states in total.
CASES = [
    (FiveBar(base_separation=1.0, left_links=(1.0, 1.0), right_links=(1.0, 1.0),
             object_mass=10.0, elbow_signs=(-1, 1)), 60),
    (FiveBar(0.8, (0.9, 0.7), (1.1, 0.6), object_mass=3.0, elbow_signs=(1, -1)), 60),
    (FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=25.0, elbow_signs=(1, 1)), 60),
    (FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=10.0, elbow_signs=(-1, 1)), 60),
]
IDS = ["paper-10kg", "short-3kg-(1,-1)", "long-25kg-(1,1)", "long-10kg-(-1,1)"]

EPS = 5e-5            # s, finite-difference step along the flow
FD_RTOL = 1e-8        # relative to |v_i| + |b_i|, see the module docstring


def random_v(rng):
    # v_pos in rad/s^3 and v_F in N/s of the size the outer loop produces
    # (k0 ~ 1e5 1/s^3 times errors of ~1e-2 rad; k_F = 300 1/s times ~1 N).
    return np.concatenate([rng.uniform(-1000, 1000, 2), rng.uniform(-300, 300, 2)])


def plant_outputs(model, x):
    """(theta'' (2,), F_I (2,)) from the numpy plant equations, eqs. (4) and (6)."""
    theta, theta_dot, tau = x[0:2], x[2:4], x[4:8]
    return np.concatenate([model.joint_acceleration(theta, theta_dot, tau),
                           model.interaction_force(theta, tau)])


def plant_flow(model, x, u):
    """x' = f(x) + g u of the dynamically extended plant, eqs. (8)-(9), numpy only."""
    theta, theta_dot, tau = x[0:2], x[2:4], x[4:8]
    return np.concatenate([theta_dot, model.joint_acceleration(theta, theta_dot, tau), u])


def flow_derivative(model, x, u, eps=EPS):
    """d/dt (theta'', F_I) along x' = f + g u: Richardson-extrapolated central differences."""
    direction = plant_flow(model, x, u)

    def central(step):
        return (plant_outputs(model, x + step * direction)
                - plant_outputs(model, x - step * direction)) / (2.0 * step)

    return (4.0 * central(eps / 2.0) - central(eps)) / 3.0


@pytest.fixture(scope="module", params=range(len(CASES)), ids=IDS)
def case(request):
    model, n = CASES[request.param]
    rng = np.random.default_rng(1000 + request.param)
    return model, LinearizingFeedback(model), random_states(model, rng, n), rng


def test_closed_loop_derivatives_equal_v(case):
    """theta''' = v[0:2] and F_I' = v[2:4] under u = alpha(x) + beta(x) v (eqs. (18), (24))."""
    model, lin, states, rng = case
    worst = 0.0
    for x in states:
        v = random_v(rng)
        u = lin.alpha(x) + lin.beta(x) @ v
        measured = flow_derivative(model, x, u)
        scale = np.abs(v) + np.abs(lin.drift(x))
        err = np.abs(measured - v) / scale
        worst = max(worst, err.max())
        assert np.all(err <= FD_RTOL), (x, v, measured, err)
    assert worst > 0.0  # the check really compared something


def test_drift_is_output_derivative_with_u_zero(case):
    """With u = 0 the derivatives (theta''', F_I') are the drift b (eq. (15)): b_i = L_f^rho_i h_i."""
    model, lin, states, _ = case
    for x in states:
        b = lin.drift(x)
        measured = flow_derivative(model, x, np.zeros(4))
        # The same budget as above with v = 0: relative to |b_i| (plus 1e-6 for a
        # b_i that happens to be ~0; an absolute 1e-6 rad/s^3 or N/s is ~1e-10 of
        # the typical |b| ~ 1e3-1e4 here).
        assert np.all(np.abs(measured - b) <= FD_RTOL * np.abs(b) + 1e-6), (x, measured, b)


def test_each_input_column_moves_its_output(case):
    """(theta''', F_I')(u = beta e_j) - (.)(u = 0) = e_j: Phi beta = I, checked on the plant."""
    model, lin, states, _ = case
    for x in states[:15]:
        beta = lin.beta(x)
        b = lin.drift(x)
        base = flow_derivative(model, x, np.zeros(4))
        for j in range(4):
            measured = flow_derivative(model, x, beta[:, j]) - base
            # Differences of two FD results, each with error <= FD_RTOL |b|.
            assert np.all(np.abs(measured - np.eye(4)[j]) <= 2 * FD_RTOL * (1 + np.abs(b))), (
                x, j, measured)


def test_phi_alpha_and_phi_beta_identities(case):
    """Eqs. (15)-(16): Phi alpha = -b and Phi beta = I; control(x, v) = alpha + beta v."""
    _, lin, states, rng = case
    for x in states:
        phi, b = lin.Phi(x), lin.drift(x)
        alpha, beta = lin.alpha(x), lin.beta(x)
        # Backward-stable solve/inverse: residuals <= c n eps |Phi| |solution| with
        # c n eps ~ 1e-15; 1e-12 leaves a margin of ~1000.
        norm_phi = np.linalg.norm(phi, 2)
        assert np.linalg.norm(phi @ alpha + b) <= 1e-12 * (norm_phi * np.linalg.norm(alpha)
                                                           + np.linalg.norm(b))
        assert np.linalg.norm(phi @ beta - np.eye(4), 2) <= 1e-12 * norm_phi * np.linalg.norm(beta, 2)
        v = random_v(rng)
        u = lin.control(x, v)
        reference = alpha + beta @ v
        # Two backward-stable evaluations of Phi^-1 (v - b): forward errors
        # <= cond(Phi) * few eps * (|alpha| + |beta v|); cond < ~1e3 here.
        bound = 1e-13 * np.linalg.cond(phi) * (np.linalg.norm(alpha) + np.linalg.norm(beta @ v))
        assert np.linalg.norm(u - reference) <= bound


def test_beta_closed_form(case):
    """beta = Phi^-1 by hand. With A = (1/m) Gamma1^-1 [Gamma1^-T, Gamma2^-T] and
    D = [Gamma1^-T, -Gamma2^-T], Phi = diag(Gamma1^-1 / m, I) [[P, Q], [P, -Q]]
    (P = Gamma1^-T, Q = Gamma2^-T), whose inverse is
    beta = 1/2 [[m Gamma1^T Gamma1, Gamma1^T], [m Gamma2^T Gamma1, -Gamma2^T]]."""
    model, lin, states, _ = case
    m = model.object_mass
    for x in states:
        g1, g2 = model.Gamma1(x[0:2]), model.Gamma2(x[0:2])
        expected = 0.5 * np.block([[m * g1.T @ g1, g1.T], [m * g2.T @ g1, -g2.T]])
        # Forward error of a 4x4 inverse: <= cond(Phi) * few eps relative; cond < ~1e3.
        rel = np.abs(lin.beta(x) - expected).max() / np.abs(expected).max()
        assert rel <= 1e-13 * np.linalg.cond(lin.Phi(x)), rel


def test_wrong_mass_breaks_only_the_position_channels(case):
    """Feedback computed for twice the object mass, applied to the true plant.

    F_I = D(theta) tau and L_f F_I = D' theta_dot tau do not involve the mass,
    and the force rows of Phi u = v - b read D u = v_F - L_f F_I, so F_I' = v_F
    still holds exactly; theta''' = A_true tau' + ... does not (A scales as 1/m).
    This also shows that the finite-difference comparison can fail.
    """
    model, _, states, rng = case
    wrong = LinearizingFeedback(replace(model, object_mass=2.0 * model.object_mass))
    position_misses = 0
    for x in states[:20]:
        v = random_v(rng)
        u = wrong.control(x, v)
        measured = flow_derivative(model, x, u)
        # Same budget as the exact case; the scale uses the plant's true drift.
        true_drift = flow_derivative(model, x, np.zeros(4))
        scale = np.abs(v) + np.abs(true_drift)
        err = np.abs(measured - v) / scale
        assert np.all(err[2:4] <= FD_RTOL), err
        position_misses += bool(np.any(err[0:2] > 1e-3))
    assert position_misses == 20
