"""Power balance: actuator power = d/dt (kinetic + potential energy) of links and object.

The joints are frictionless and the grasps workless, so the torques' power tau . q_dot
(all joints) must equal dE/dt with E the kinetic plus potential energy of every link and
of the object, at any state and for any torques. For the paper's five-bar (massless
links) the only store is the object, E = 1/2 m |p'|^2 + m g p_y; the arms transmit power
without loss, tau_L . w_L = F1 . p' and tau_R . w_R = F2 . p' (statics tau = Gamma^T F
and p' = Gamma w), and Newton gives (F1 + F2) . p' = (m p'' + m g e_y) . p' = dE/dt.
For any chain (heavy links, rigid objects, redundant arms, three fingers, legs) E is
written here from the mechanism's data alone (``_plant_flow.mechanical_energy``, no
closedchain kinematics or energy). The checks test the constrained dynamics, the closure
rates and the simulator together.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from _mechanisms import CASES as MECHANISMS
from _plant_flow import ChartFlow, chart_states, closure_residual, energy_parts, mechanical_energy
from _random_states import ELBOW_SETS, LINK_SETS, make_model, sample_state
from closedchain import Circle, FiveBar, ReducedPlant, TrajectoryForceController, simulate
from closedchain.analysis.config import load_scenario
from closedchain.model.dynamics import constrained_dynamics


# ------------------------------------------------------------- pointwise
def _pointwise_cases():
    rng = np.random.default_rng(77)
    for lengths in LINK_SETS:
        for signs in ELBOW_SETS:
            model = make_model(lengths, signs)
            for _ in range(5):
                theta_L, _, w_L, _ = sample_state(model, rng)
                yield model, theta_L, w_L, rng.uniform(-60.0, 60.0, 4)


CASES = list(_pointwise_cases())


def _power_terms(model, theta_L, w_L, tau):
    """Actuator power, dE/dt via p'' = Gamma1 theta'' + Gamma1' theta', and a size scale (W)."""
    w_R = model.right_rates(theta_L, w_L)
    acc_L = model.joint_acceleration(theta_L, w_L, tau)
    gamma1 = model.Gamma1(theta_L)
    v = gamma1 @ w_L
    a = gamma1 @ acc_L + model.Gamma1_dot(theta_L, w_L) @ w_L
    m, g = model.object_mass, model.gravity
    power = tau[:2] @ w_L + tau[2:] @ w_R
    energy_rate = m * (v @ a) + m * g * v[1]
    scale = (
        np.abs(tau[:2] * w_L).sum()
        + np.abs(tau[2:] * w_R).sum()
        + m * np.abs(v * a).sum()
        + m * g * abs(v[1])
    )
    return power, energy_rate, scale, acc_L


def test_power_balance_pointwise():
    """tau . w = m p' . p'' + m g p'_y at 60 random states, torques, lengths, modes.

    Tolerance 1e-10 of the sum of the magnitudes of the terms: each side is a
    few products computed from 2x2 solves with cond <~ 1e2 (|sin theta2|,
    |sin theta4| > 0.2), so the rounding is ~1e2 * eps ~ 2e-14 of that scale.
    Measured worst ~4e-15. Dropping the Coriolis term, using a wrong Gamma2 or
    a wrong coupling block of A breaks the balance at O(1e-2) or more.
    """
    worst = 0.0
    for model, theta_L, w_L, tau in CASES:
        power, energy_rate, scale, _ = _power_terms(model, theta_L, w_L, tau)
        assert abs(power - energy_rate) <= 1e-10 * scale, (model, theta_L, w_L, tau)
        worst = max(worst, abs(power - energy_rate) / scale)
    assert worst < 1e-10


def test_power_balance_pointwise_against_energy_finite_difference():
    """Same balance with dE/dt from a central difference of FiveBar.mechanical_energy.

    Along (theta_L + s w_L, w_L + s theta_L''), h = 1e-6 s. E ~ 150 J (potential),
    so rounding is ~eps * 150 / 1e-6 ~ 3e-8 W; truncation h^2/6 |E'''| < 1e-8 W.
    atol 1e-6 W + rtol 1e-8 of the scale: > 10x the expected error.
    """
    h = 1e-6
    for model, theta_L, w_L, tau in CASES:
        power, _, scale, acc_L = _power_terms(model, theta_L, w_L, tau)
        e_plus = model.mechanical_energy(theta_L + h * w_L, w_L + h * acc_L)
        e_minus = model.mechanical_energy(theta_L - h * w_L, w_L - h * acc_L)
        assert (e_plus - e_minus) / (2 * h) == pytest.approx(power, rel=0, abs=1e-6 + 1e-8 * scale)


def test_energy_is_kinetic_plus_potential():
    # at rest the energy is m g y; 1e-12 J: a product of O(1..100) numbers.
    model = FiveBar()
    theta_L = np.array([1.0, -1.2])
    y = np.sin(1.0) + np.sin(-0.2)
    assert model.mechanical_energy(theta_L, np.zeros(2)) == pytest.approx(10.0 * 9.81 * y, abs=1e-12)


# ----------------------------------------------------- every mechanism, pointwise
GENERAL_STATES = 12
ENERGY_STEP = 2.5e-5  # s, along the plant's flow


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_power_balance_pointwise_every_mechanism(name):
    """tau . q_dot = dE/dt at 12 random states and torques of every mechanism of
    ``_mechanisms.CASES`` (heavy links, rigid objects, rigid grasps, a redundant arm pair
    with self-motion, three fingers, a legged stance), E written from scratch.

    dE/dt is measured along the plant's flow: E (kinetic T and potential V apart) at the
    configurations the plant's chart gives at s +- dt s' (Richardson-extrapolated
    central differences, dt = 2.5e-5 s): truncation O(dt^4), measured falling 16x per
    halving of dt to ~1e-11 of the scale for the stiffest chain (the redundant box: 2.6e-9
    at dt = 1e-4), rounding ~3 eps |E| / dt ~ 3e-11 |E| W. Tolerance 1e-9 of the scale
    sum |tau_i q_dot_i| + |T'| + |V'| plus 1e-10 |E| W (measured worst 7e-11 of the
    scale, the five-bar whose |E| ~ 150 J is mostly potential). It can fail: the energy
    of an object 1e-5 heavier misses it (by ~1e-5 of the object's share of dE/dt) at
    three quarters of the states or more.
    """
    factory, s0 = MECHANISMS[name]
    mech = factory()
    flow = ChartFlow(ReducedPlant(mech, torque_limit=1e9))
    rng = np.random.default_rng(300 + list(MECHANISMS).index(name))

    heavier = dataclasses.replace(
        mech, object=dataclasses.replace(mech.object, mass=mech.object.mass * (1.0 + 1e-5))
    )

    def parts(state, tau, model=mech):
        q, q_dot, pose, pose_dot, _ = flow.outputs(state, tau)
        return np.array(energy_parts(model, q, q_dot, pose, pose_dot))

    worst, misses = 0.0, 0
    for state, tau in chart_states(mech, flow.plant.chart, [s0], rng, GENERAL_STATES):
        q, q_dot, *_ = flow.outputs(state, tau)
        power = tau @ q_dot
        direction = flow.derivative(state, tau)

        def rates_of(model):
            def central(h):
                return (
                    parts(state + h * direction, tau, model) - parts(state - h * direction, tau, model)
                ) / (2 * h)

            return (4.0 * central(ENERGY_STEP / 2) - central(ENERGY_STEP)) / 3.0

        rates = rates_of(mech)
        energy = parts(state, tau)
        scale = np.abs(tau * q_dot).sum() + np.abs(rates).sum()
        tolerance = 1e-9 * scale + 1e-10 * np.abs(energy).sum()
        assert abs(power - rates.sum()) <= tolerance, (name, power, rates, tolerance)
        misses += abs(power - rates_of(heavier).sum()) > tolerance
        worst = max(worst, abs(power - rates.sum()) / scale)
    assert worst > 0.0
    assert misses >= 0.75 * GENERAL_STATES, misses


# -------------------------------------------------------- closed-loop run
PERIOD = 1e-3
FIVE_BAR_DURATION = 0.5  # s of the paper's circle (runtime; the old test ran 1 s)
BOX_DURATION = 0.3  # s of the dual-arm box scenario (runtime)


def _five_bar_run():
    """The paper's circle scenario (Section IV, simulation 2), first half second: the rates
    and accelerations of all four joints from FiveBar's closed forms (eq. (4) and the
    tip closure), the energy of the object from FiveBar.mechanical_energy."""
    model = FiveBar()
    result = simulate(
        ReducedPlant(FiveBar(), torque_limit=150.0),
        TrajectoryForceController(FiveBar(), Circle((0.5, 1.55), 0.25, 2.0)),
        initial_position=(0.8, 1.55),
        duration=FIVE_BAR_DURATION,
        control_period=PERIOD,
    )
    assert result.success, result.message
    theta_L, w_L = result.theta[:, :2], result.theta_dot[:, :2]
    w_R = np.array([model.right_rates(t, w) for t, w in zip(theta_L, w_L)])
    omega = np.hstack([w_L, w_R])
    energy = np.array([model.mechanical_energy(t, w) for t, w in zip(theta_L, w_L)])
    # joint accelerations at the samples (left from eq. (4), right from the tip closure)
    acc_L = np.array([model.joint_acceleration(t, w, tau) for t, w, tau in zip(theta_L, w_L, result.torque)])
    acc_R = []
    for theta, w, wr, al in zip(result.theta, w_L, w_R, acc_L):
        tip_acc = model.Gamma1(theta[:2]) @ al + model.Gamma1_dot(theta[:2], w) @ w
        right = model.right_arm
        acc_R.append(
            np.linalg.solve(right.jacobian(theta[2:]), tip_acc - right.jacobian_rate(theta[2:], wr) @ wr)
        )
    omega_dot = np.hstack([acc_L, np.array(acc_R)])
    # the general energy of the test agrees with the closed form (1e-12 J: same formula)
    general = [
        mechanical_energy(model.mechanism(), q, w, p, v)
        for q, w, p, v in zip(result.theta, omega, result.pose, result.pose_rate)
    ]
    np.testing.assert_allclose(general, energy, rtol=0, atol=1e-12 * np.abs(energy).max())
    # the logged right-arm rates are the closure's (1e-9 rad/s: 2x2 solves, cond < 1e2)
    np.testing.assert_allclose(result.theta_dot[:, 2:], w_R, rtol=0, atol=1e-9)
    return result, omega, omega_dot, energy


def _box_run():
    """The dual-arm box scenario (1 kg links, a rigid 2 kg box, rigid grasps, its 60 N m
    limit), first BOX_DURATION s: the energy of links and box written from scratch, the
    joint accelerations from the model's constrained dynamics (the plant's equations; the
    energy, not those, is the independent side)."""
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml")
    scenario = dataclasses.replace(scenario, duration=BOX_DURATION)
    plant, controller = scenario.build()
    result = simulate(
        plant,
        controller,
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=PERIOD,
    )
    assert result.success, result.message
    mech = plant.model
    omega = result.theta_dot
    energy = np.array(
        [
            mechanical_energy(mech, q, w, p, v)
            for q, w, p, v in zip(result.theta, omega, result.pose, result.pose_rate)
        ]
    )
    omega_dot = np.array(
        [
            np.asarray(constrained_dynamics(mech, q, w, tau)[0], float).ravel()
            for q, w, tau in zip(result.theta, omega, result.torque)
        ]
    )
    return result, omega, omega_dot, energy


@pytest.fixture(scope="module", params=["five_bar_circle", "dual_arm_box"])
def run(request):
    result, omega, omega_dot, energy = (_five_bar_run if request.param == "five_bar_circle" else _box_run)()
    power = np.einsum("ij,ij->i", result.torque, omega)
    return dict(
        name=request.param, result=result, omega=omega, omega_dot=omega_dot, power=power, energy=energy
    )


def test_run_arrays(run):
    result = run["result"]
    mech = ReducedPlant(FiveBar()).model if run["name"] == "five_bar_circle" else None
    n_q = result.theta.shape[1]
    duration = FIVE_BAR_DURATION if run["name"] == "five_bar_circle" else BOX_DURATION
    n = int(round(duration / PERIOD)) + 1
    assert result.time.shape == (n,)
    assert result.theta_dot.shape == (n, n_q) and result.torque.shape == (n, n_q)
    np.testing.assert_allclose(np.diff(result.time), PERIOD, rtol=1e-9)
    assert np.abs(result.torque).max() <= np.max(result.torque_limit)
    # the logged joints close the loop: every tip on its grasp point (and at its angle),
    # by forward kinematics written in the test (1e-12 m, rad: rounding of O(1) sums)
    if mech is None:
        mech = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml").mechanism
    for q, pose in zip(result.theta[::50], result.pose[::50]):
        assert closure_residual(mech, q, pose) < 1e-12


def _power_rates(run):
    """(h (n-1,), P'(t_k +), P'(t_k+1 -)): within a period tau is linear (held u), so
    P' = tau' . w + tau . w' with tau' the period's slope, at both ends."""
    result, omega, omega_dot = run["result"], run["omega"], run["omega_dot"]
    tau = result.torque
    h = np.diff(result.time)
    slope = np.diff(tau, axis=0) / h[:, None]
    dp_start = np.einsum("ij,ij->i", slope, omega[:-1]) + np.einsum("ij,ij->i", tau[:-1], omega_dot[:-1])
    dp_end = np.einsum("ij,ij->i", slope, omega[1:]) + np.einsum("ij,ij->i", tau[1:], omega_dot[1:])
    return h, dp_start, dp_end


def _work(time, power):
    return np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(time))])


def test_work_equals_energy_change_trapezoid(run):
    """W(t) = integral of tau . w by the trapezoid rule = E(t) - E(0), at every sample.

    The trapezoid error on one period is -(h^3/12) P''; P = tau . w is smooth
    inside a period (tau linear there, or clipped) but P'' is large in the first
    periods, where the torque rates reach ~8e4 N m/s (the five-bar: the object starts off
    the path and the integrators saturate at 150 N m). The leading Euler-Maclaurin term,
    h^2/12 sum_k |P'(t_k+1 -) - P'(t_k +)|, is an upper estimate of the error; evaluated
    on the run it is 3.2e-3 J for the five-bar (measured error 1.4e-3 J, total work
    27.6 J, |P| up to ~250 W) and 9.5e-5 J for the box (measured 4.5e-5 J, work 0.66 J).
    Tolerance: twice that estimate. A mistake in the dynamics at the 1e-3 level would
    change W by 1e-3 of the integral of |P| (2.8e-2 J, resp. 6.7e-4 J): above it.
    """
    result = run["result"]
    work = _work(result.time, run["power"])
    change = run["energy"] - run["energy"][0]
    _, dp_start, dp_end = _power_rates(run)
    tolerance = 2.0 * np.sum(np.diff(result.time) ** 2 / 12.0 * np.abs(dp_end - dp_start))
    assert tolerance < 1e-3 * np.sum(np.abs(run["power"])) * PERIOD
    error = np.abs(work - change)
    assert error.max() <= tolerance, (error.max(), tolerance)
    assert np.abs(work).max() > 100 * tolerance  # real work: the check is not vacuous


def test_work_equals_energy_change_with_end_corrections(run):
    """Per period, the Euler-Maclaurin-corrected trapezoid closes the balance to 1e-8 J.

    On [t_k, t_k+1] where no torque enters or leaves saturation, tau is linear
    with slope (tau_k+1 - tau_k)/h and P' = tau' . w + tau . w' is known at both
    ends (w' from eq. (4) and the closure), so
        int P = h/2 (P_k + P_k+1) - h^2/12 (P'(t_k+1 -) - P'(t_k +)) + O(h^5 P'''').
    The remaining terms (the next Euler-Maclaurin term h^4/720 [P'''], RK4's
    local error with 4 substeps of 0.25 ms) measure <= ~1e-9 J per period even
    in the first periods (u ~ 8e4 N m/s). Tolerance 1e-8 J per period: a
    relative inconsistency of ~1e-7 between the plant's accelerations and the
    energy (~0.05 J of work per period) would exceed it.
    Periods where a torque reaches or leaves the 150 N m limit have a kink of
    tau inside and are left out (4 such periods in this run; at most 10 allowed).
    The dual-arm box (w' from the model's constrained dynamics; its 60 N m limit is not
    reached in the first 0.3 s) measures ~1e-11 J per period.
    """
    result = run["result"]
    tau, power = result.torque, run["power"]
    h, dp_start, dp_end = _power_rates(run)
    integral = 0.5 * h * (power[1:] + power[:-1]) - h**2 / 12.0 * (dp_end - dp_start)
    residual = integral - np.diff(run["energy"])
    at_limit = np.abs(tau) >= result.torque_limit - 1e-9
    kink = np.any(at_limit[1:] != at_limit[:-1], axis=1)
    assert kink.sum() <= 10
    assert np.abs(residual[~kink]).max() <= 1e-8, np.abs(residual[~kink]).max()
    # the correction matters: without it, some periods miss by > 100x the tolerance
    plain = 0.5 * h * (power[1:] + power[:-1]) - np.diff(run["energy"])
    assert np.abs(plain[~kink]).max() > 1e-6
