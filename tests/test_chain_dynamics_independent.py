"""The general chain dynamics (``constrained_dynamics``) against two independent models.

1. A full-coordinate Lagrange/KKT formulation written from scratch with CasADi automatic
   differentiation (``_kkt_reference.KKTReference``; its docstring derives the sign and
   frame of the multipliers): coordinates (all joints, object pose), closure constraints
   tip = grasp point (and tip angle = object angle + grasp angle), one KKT solve.
2. Pinocchio's constrained forward dynamics (``_kkt_reference.PinocchioChain``): arms as
   revolute-z trees, the object a free planar body, every grasp a rigid 3-D / 6-D
   constraint solved by the proximal algorithm; its contact forces are read as the arm's
   wrench on the object (sign and frame checked here against Pinocchio's own equations
   of motion).

Neither reference calls closedchain's kinematics or dynamics; closedchain's Chart is used
only to produce states, whose closure (positions and velocities) is verified with the
reference's own forward kinematics before any comparison. Every case of
``_mechanisms.CASES``: massless and heavy links, pins and rigid grasps, point and rigid
objects, redundant arms, three fingers, a legged stance.

Errors are measured norm-wise: ``max |got - expected| / max |expected|`` over the joint
accelerations (rad/s^2) and over all grasp wrenches stacked (N, N m; lengths are O(0.1-1)
m, so forces and moments have comparable size).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from _kkt_reference import KKTReference, arm_slices, random_states  # noqa: E402
from _mechanisms import CASES  # noqa: E402

from closedchain.model.closure import Chart  # noqa: E402
from closedchain.model.dynamics import constrained_dynamics  # noqa: E402

KKT_STATES, PIN_STATES = 5, 3

#: KKT reference vs model. Both are direct (backward-stable) linear solves of
#: well-conditioned systems on the same exactly consistent state: the KKT matrix has
#: cond <= MAX_KKT_COND (asserted; measured <= 7e3, the three-finger disc), the model's
#: eliminated systems are smaller, so each answer carries a relative error ~ cond * eps
#: ~ 1e-12; 1e-9 leaves a factor ~1e3 for the unequal paths (measured <= 6e-15).
RTOL_KKT = 1e-9
MAX_KKT_COND = 1e6
#: Chart-generated states close the loop up to rounding of O(1) m, rad and m/s sums.
CLOSURE_TOL = 1e-12

#: Pinocchio with real link masses: same physics, a different algorithm (sparse
#: Cholesky of the proximally regularised KKT matrix, converged to 1e-14 N); rounding as
#: above, measured <= 1.3e-14 (accelerations) and <= 1e-14 (wrenches).
RTOL_PIN_QDD, RTOL_PIN_WRENCH = 1e-8, 1e-6
#: The massless five-bar needs a mass floor eps in Pinocchio. Its answers are smooth in
#: eps with a first-order error c eps (measured c ~ 0.4 /kg); Richardson extrapolation
#: 2 a(eps) - a(2 eps) cancels it, leaving O((c eps)^2) ~ 2e-11 plus rounding ~ cond(M)
#: eps_mach ~ (m_obj / eps) 1e-16 ~ 1e-10 (measured 7e-10 on q'', 4e-11 on wrenches at
#: eps = 1e-5: inside RTOL_PIN_QDD, RTOL_PIN_WRENCH).
MASS_FLOOR = 1e-5
#: Proximal solver: stop when the iterate moves < 1e-14 N; mu small against the
#: Delassus matrix's non-zero eigenvalues (~0.1-1e5) so 2-7 iterations converge.
ACCURACY, MAX_ITER = 1e-14, 200

_STATES: dict = {}


def _case(name):
    """(mechanism, KKT reference, states) of a case; states are seeded and cached."""
    if name not in _STATES:
        factory, s0 = CASES[name]
        mech = factory()
        ref = KKTReference(mech)
        rng = np.random.default_rng(list(CASES).index(name) + 100)
        states = random_states(mech, Chart(mech), s0, rng, max(KKT_STATES, PIN_STATES))
        for q, q_dot, pose, pose_dot, _ in states:
            position, velocity = ref.closure_residuals(q, q_dot, pose, pose_dot)
            assert position < CLOSURE_TOL and velocity < CLOSURE_TOL, (name, position, velocity)
        _STATES[name] = (mech, ref, states)
    return _STATES[name]


def _model(mech, q, q_dot, tau):
    """The model under test: (q_ddot, stacked wrenches) as float arrays."""
    q_ddot, wrenches = constrained_dynamics(mech, q, q_dot, tau)
    return (
        np.asarray(q_ddot, dtype=float).ravel(),
        np.concatenate([np.asarray(w, dtype=float).ravel() for w in wrenches]),
    )


def _rel(got, expected) -> float:
    return float(np.max(np.abs(np.asarray(got) - expected)) / np.max(np.abs(expected)))


def _is_massless(mech) -> bool:
    return any(link.mass == 0.0 for arm in mech.arms for link in arm.links)


# ------------------------------------------------------------------ KKT reference
def test_joint_layout_matches_joint_names():
    """The reference's q layout (arms in order, base to tip) is ``joint_names``' order."""
    for factory, _ in CASES.values():
        mech = factory()
        names = [None] * len(mech.joint_names)
        for arm in mech.arms:
            for k, index in enumerate(range(*arm_slices(mech)[arm.name].indices(len(names)))):
                names[index] = f"{arm.name}.{k + 1}"
        assert tuple(names) == mech.joint_names


@pytest.mark.parametrize("name", list(CASES))
def test_kkt_reference_matches_constrained_dynamics(name):
    """q'' and the arm-on-object wrenches agree with the KKT solution at 5 random states."""
    mech, ref, states = _case(name)
    for q, q_dot, pose, pose_dot, tau in states[:KKT_STATES]:
        q_ddot, _, wrenches, cond = ref.solve(q, q_dot, pose, pose_dot, tau)
        assert cond < MAX_KKT_COND, (name, cond)
        got_q_ddot, got_wrenches = _model(mech, q, q_dot, tau)
        state = dict(q=q, q_dot=q_dot, tau=tau)
        assert _rel(got_q_ddot, q_ddot) < RTOL_KKT, (name, state, q_ddot, got_q_ddot)
        assert _rel(got_wrenches, np.concatenate(wrenches)) < RTOL_KKT, (name, state, wrenches, got_wrenches)


def test_massless_five_bar_has_singular_mass_matrix_but_regular_kkt():
    """Massless links: M has rank 2 (the object's x, y only), yet [[M, J^T], [J, 0]] is
    well conditioned because M is positive definite on the closure's tangent space."""
    mech, ref, states = _case("five_bar")
    q, q_dot, pose, pose_dot, _ = states[0]
    mass_matrix, _, jac, _, _ = ref.terms(q, q_dot, pose, pose_dot)
    assert np.linalg.matrix_rank(mass_matrix) == 2
    kkt = np.block([[mass_matrix, jac.T], [jac, np.zeros((ref.n_c, ref.n_c))]])
    assert np.linalg.cond(kkt) < 1e3  # measured ~17
    tangent = np.linalg.svd(jac)[2][ref.n_c :].T  # null space of J (2 columns)
    assert np.linalg.eigvalsh(tangent.T @ mass_matrix @ tangent).min() > 0.1


def test_kkt_reference_sees_a_wrong_model():
    """The comparison is not vacuous: 1 % more object mass in the reference moves q''
    and the wrenches by far more than RTOL_KKT (measured 3e-3)."""
    from dataclasses import replace

    mech, _, states = _case("biped_stance")
    heavy_object = replace(mech.object, mass=1.01 * mech.object.mass)
    heavier = KKTReference(replace(mech, object=heavy_object))
    q, q_dot, pose, pose_dot, tau = states[0]
    q_ddot, _, wrenches, _ = heavier.solve(q, q_dot, pose, pose_dot, tau)
    got_q_ddot, got_wrenches = _model(mech, q, q_dot, tau)
    assert _rel(got_q_ddot, q_ddot) > 1e3 * RTOL_KKT
    assert _rel(got_wrenches, np.concatenate(wrenches)) > 1e3 * RTOL_KKT


# ---------------------------------------------------------------------- Pinocchio
def _pinocchio(name, mass_floor=MASS_FLOOR):
    pytest.importorskip("pinocchio")
    from _kkt_reference import PinocchioChain

    return PinocchioChain(_case(name)[0], mass_floor)


def _pin_solve(chain, state, mu):
    """Pinocchio's (q'', stacked wrenches, acceleration, forces), checked converged."""
    q_ddot, wrenches, a, forces, iters = chain.solve(*state, mu=mu, accuracy=ACCURACY, max_iter=MAX_ITER)
    assert iters < MAX_ITER, iters
    return q_ddot, np.concatenate(wrenches), a, forces


@pytest.mark.parametrize("name", list(CASES))
def test_pinocchio_matches_constrained_dynamics(name):
    """Pinocchio's joint accelerations and constraint wrenches agree with the model at 3
    random states (the massless five-bar: Richardson-extrapolated to zero link mass)."""
    mech, _, states = _case(name)
    massless = _is_massless(mech)
    chain = _pinocchio(name)
    doubled = _pinocchio(name, 2.0 * MASS_FLOOR) if massless else None
    for state in states[:PIN_STATES]:
        q_ddot, wrenches, a, forces = _pin_solve(chain, state, 1e-9)
        # Pinocchio's own closure errors: our (q, v) mapping (planar joint: body-frame
        # velocity) gives a consistent state in Pinocchio's kinematics too.
        for data in chain.datas:
            assert np.max(np.abs(data.contact_placement_error.vector)) < CLOSURE_TOL
            assert np.max(np.abs(data.contact_velocity_error.vector)) < CLOSURE_TOL
        # Sign and frame: Pinocchio's equations of motion hold with each contact force
        # acting on the object at the grasp point and its opposite on the tip (rounding
        # of terms ~ |tau|, |M a|: 1e-10 relative; measured <= 2e-15).
        scale = max(np.max(np.abs(state[4])), max(np.max(np.abs(f)) for f in forces))
        assert chain.equation_residual(*state, a, forces) < 1e-10 * scale
        for f in forces:  # the redundant rows stay 0
            assert np.all(np.abs(f[[2, 3, 4]] if len(f) == 6 else f[2]) < 1e-12 * scale)
        if massless:
            q_ddot2, wrenches2, _, _ = _pin_solve(doubled, state, 1e-9)
            q_ddot, wrenches = 2.0 * q_ddot - q_ddot2, 2.0 * wrenches - wrenches2
        got_q_ddot, got_wrenches = _model(mech, state[0], state[1], state[4])
        assert _rel(got_q_ddot, q_ddot) < RTOL_PIN_QDD, (name, state, q_ddot, got_q_ddot)
        assert _rel(got_wrenches, wrenches) < RTOL_PIN_WRENCH, (name, state, wrenches, got_wrenches)


@pytest.mark.parametrize("name", list(CASES))
def test_pinocchio_forces_are_not_a_regularization_artefact(name):
    """Converged proximal solutions do not depend on mu: the same wrenches and q'' with
    mu = 1e-8, 1e-10 and even 1e-2 (the fixed point is the exact rigid solution; tolerance
    1e-10 relative: stopping criterion 1e-14 N and rounding, measured <= 1e-14). A single
    iteration at mu = 1e-2 is visibly biased, by ~mu / (mu + sigma) with sigma the
    smallest non-zero Delassus eigenvalue (measured 1e-7 for the five-bar's stiff
    Delassus matrix, 4e-4 .. 2e-2 otherwise): the agreement is the solver's convergence."""
    mech, _, states = _case(name)
    chain = _pinocchio(name)
    # The five-bar's mass floor makes M ill-conditioned (cond ~ m_obj / eps = 1e6): its
    # q'' carry rounding ~1e-10 whatever mu (measured 4e-10); its wrenches do not.
    rtol_q_ddot = 1e-8 if _is_massless(mech) else 1e-10
    for state in states[:PIN_STATES]:
        q_ddot, wrenches, _, _ = _pin_solve(chain, state, 1e-8)
        for mu in (1e-10, 1e-2):
            other_q_ddot, other_wrenches, _, _ = _pin_solve(chain, state, mu)
            assert _rel(other_wrenches, wrenches) < 1e-10, (name, mu)
            assert _rel(other_q_ddot, q_ddot) < rtol_q_ddot, (name, mu)
        _, biased, _, _, iters = chain.solve(*state, mu=1e-2, accuracy=ACCURACY, max_iter=1)
        assert iters == 1 and _rel(np.concatenate(biased), wrenches) > 1e-9, name
