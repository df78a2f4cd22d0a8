"""Closed-loop behaviour of the sampled controller on the reduced plant, for every chain.

Yun & Kumar (1991), Sections III-IV, generalized: after exact linearization every
third-order output (object pose or arm joints, self-motion joints) has the error
dynamics e''' + k2 e'' + k1 e' + k0 e = 0 with the placed poles (the paper's -10,
-86.67 +/- 50j) and every internal coordinate e_F' = -k_F e_F (k_F = 300 1/s). The
controller runs every h (1e-4 s for the paper's five-bar, as in the old tests; 2e-4 s
for the short runs of every shipped scenario and the redundant box) with a zero-order
hold on u = tau_dot; the torque state is not saturated (torque_limit = 1e9 N m) and,
except in the mass-mismatch tests, the controller's model is the plant's.

Zero-order-hold budget. Holding u over a period has two effects.

1. v is held: the loop is the sampled-data loop of a triple integrator driven by
   v_k = y_d'''(t_k) + k2 e''_k + k1 e'_k + k0 e_k, held over [t_k, t_k + h] (exactly
   computable: the "sampled design" below; for an internal channel e_{k+1} = (1 - k_F h)
   e_k). Against the continuous design exp(A_cl t) this delays the feedback by about
   h/2, which perturbs each mode of rate |lambda| by a relative O(|lambda| h): the
   fastest poles have |lambda| = |-86.67 +/- 50j| ~ 100 1/s, so the tolerance is
   |lambda| h of the largest error (1e-2 at 1e-4 s, 2e-2 at 2e-4 s). Measured: <= 4.3e-3
   (five-bar, 1e-4 s), <= 1.1e-2 (the paper's circle at 2e-4 s; a first-order effect).
2. Within a period the state moves, so y''' = b(x) + Phi(x) u_k drifts away from v_k
   (the linearization is exact only at the samples). That drift acts like an input
   disturbance of mean (h/2) d/dt(b + Phi u); it is first order in h (doubling h doubles
   it: measured ratios 1.99). Against the sampled design the runs measure <= 6.8e-4 of
   the largest error at 2e-4 s, i.e. <= 0.034 |lambda| h (the three-finger disc's angle
   rate; its light fingers have the largest relative drift): tolerance 0.2 |lambda| h.
   For an internal channel the drift over period k is Delta_k = t'(t_k+1^-) - t'(t_k^+)
   = (b_F + Phi_F u_k)(x_k+1) - (b_F + Phi_F u_k)(x_k) (from the controller's model,
   whose Lie derivatives test_linearization checks on the plant), so e_{k+1} =
   (1 - k_F h) e_k + r_k with r_k = integral of the drift ~ h Delta_k / 2 (trapezoid;
   measured to <= 1.6e-2 of max |h Delta / 2|, the curvature of t' within a period being
   O(|lambda| h)), and the error stays within max |Delta| / k_F of e_0 (1 - k_F h)^k
   (the geometric sum of |r_k| <= h max|Delta|, a margin of 2 over the trapezoid
   estimate; measured <= 0.48 of it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest
from scipy.linalg import expm

from _mechanisms import CASES
from _plant_flow import PlantFlow, length_scale
from closedchain import Circle, FiveBar, Line, OuterLoop, ReducedPlant, TrajectoryForceController, simulate
from closedchain.analysis.config import load_scenario
from closedchain.analysis.scenario import Scenario
from closedchain.model.statics import assemble, static_torques
from closedchain.trajectories import Turning

H = 1e-4  # s, control period of the five-bar runs (the old tests')
SCENARIO_H = 2e-4  # s, control period of the scenario runs (runtime)
NO_LIMIT = 1e9  # N m: no saturation
FORCE_SETPOINT = np.array([1.0, 1.5])  # N, the ConstantForce default (paper)
K_F = 300.0  # 1/s, the paper's force gain (OuterLoop default)
CIRCLE = Circle((0.5, 1.4), 0.15, 2.0)  # starts at (0.65, 1.4); elbows near 80 deg
CIRCLE_START = (0.62, 1.38)  # m, slightly off the circle's first point
FASTEST_POLE = abs(-86.67 + 50j)  # 1/s, |lambda| of the paper's fastest poles


def continuous_rtol(h):
    """|lambda| h: 1e-2 at h = 1e-4 s (module docstring, effect 1)."""
    return FASTEST_POLE * h


def sampled_rtol(h):
    """0.2 |lambda| h: 2e-3 at h = 1e-4 s (module docstring, effect 2)."""
    return 0.2 * FASTEST_POLE * h


_RUNS: dict = {}


# ------------------------------------------------------------------- the designs
def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _column(mechanism, name, pose, joints):
    """The samples (n,) of output ``name`` from pose-like and joint-like arrays."""
    if name in ("x", "y", "angle"):
        return pose[:, ("x", "y", "angle").index(name)]
    return joints[:, mechanism.joint_index(name)]


_REFERENCES: dict = {}


def references(controller, result):
    """(n, 4, n_third): y_d and its three derivatives at the run's samples (cached)."""
    key = (id(controller), id(result))
    if key not in _REFERENCES:
        _REFERENCES[key] = (result, np.array([controller.reference.sample(t).third for t in result.time]))
    return _REFERENCES[key][1]


def simulated_errors(controller, result):
    """(e, e') (n, n_third) of the third-order channels: y_d - y from the logged run."""
    system = controller.system
    mech = system.mechanism
    names = [system.channels[i].name for i in system.third_order]
    angular = np.array([system.channels[i].angular for i in system.third_order])
    y = np.column_stack([_column(mech, n, result.pose, result.theta) for n in names])
    y_dot = np.column_stack([_column(mech, n, result.pose_rate, result.theta_dot) for n in names])
    reference = references(controller, result)
    error = reference[:, 0] - y
    return np.where(angular, _wrap(error), error), reference[:, 1] - y_dot


def start_acceleration(controller, plant_mechanism, result):
    """y''(0) (n_third,) of the third-order outputs on the plant, at the logged start."""
    flow = PlantFlow(controller.system, plant_mechanism)
    chart = np.array(flow.plant.chart.from_configuration(list(result.theta[0]), list(result.pose[0])))
    state = np.concatenate(
        [chart, flow.plant.chart.from_configuration(list(result.theta_dot[0]), list(result.pose_rate[0]))]
    )
    return flow.derivative(state, result.torque[0])[len(chart) :]


def designed_errors(controller, plant_mechanism, result, *, sampled: bool):
    """(e, e') (n, n_third) of the designed error system from the run's initial errors.

    e0 = y_d(0) - y(0), e0' = y_d'(0) - y'(0), e0'' = y_d''(0) - y''(0) with y''(0) the
    plant's at the start torques. ``sampled=False``: (e, e', e'')(t_k) = expm(A_cl t_k)
    (e0, e0', e0'') with the companion matrix of the channel's placed gains.
    ``sampled=True``: the sampled-data loop, a triple integrator y''' = v_k held over
    each period, v_k = y_d'''(t_k) + k2 e''_k + k1 e'_k + k0 e_k (exact discretization:
    the exponential of the augmented [[A, B], [0, 0]] h)."""
    system, gains = controller.system, controller.gains
    angular = np.array([system.channels[i].angular for i in system.third_order])
    e, e_dot = simulated_errors(controller, result)
    reference = references(controller, result)
    y0 = reference[0, 0] - e[0]
    y0_dot = reference[0, 1] - e_dot[0]
    acc0 = start_acceleration(controller, plant_mechanism, result)
    integrator = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    out = np.empty((len(result.time), 2, len(angular)))
    for i in range(len(angular)):
        k0, k1, k2 = gains.k0[i], gains.k1[i], gains.k2[i]
        if not sampled:
            a_cl = integrator + np.array([[0, 0, 0], [0, 0, 0], [-k0, -k1, -k2]])
            step = expm(a_cl * result.control_period)
            state = np.array([e[0, i], reference[0, 1, i] - y0_dot[i], reference[0, 2, i] - acc0[i]])
            for k in range(len(result.time)):
                out[k, :, i] = state[0:2]
                state = step @ state
            continue
        augmented = np.zeros((4, 4))
        augmented[0:3, 0:3], augmented[2, 3] = integrator, 1.0
        block = expm(augmented * result.control_period)
        transition, input_column = block[0:3, 0:3], block[0:3, 3]
        y = np.array([y0[i], y0_dot[i], acc0[i]])
        for k in range(len(result.time)):
            error = reference[k, 0:3, i] - y
            if angular[i]:
                error[0] = _wrap(error[0])
            out[k, :, i] = error[0:2]
            v = reference[k, 3, i] + k2 * error[2] + k1 * error[1] + k0 * error[0]
            y = transition @ y + input_column * v
    return out[:, 0, :], out[:, 1, :]


def relative_misfit(simulated, designed):
    """max_t |sim - design| / max_t |design| per channel."""
    return np.abs(simulated - designed).max(axis=0) / np.abs(designed).max(axis=0)


def force_drift(controller, result):
    """Delta_k (n - 1, n_int): the change of t' over period k at the held u_k (module
    docstring, effect 2), from the controller's model at the logged samples."""
    lin, internal = controller.linearization, controller.system.internal
    rates = []
    for k in range(len(result.time)):
        x = np.concatenate([result.theta[k], result.theta_dot[k], result.torque[k]])
        phi, drift, _ = lin.evaluate(x)
        rates.append((drift[internal], phi[internal]))
    u = result.torque_rate
    return np.array(
        [
            (rates[k + 1][0] + rates[k + 1][1] @ u[k]) - (rates[k][0] + rates[k][1] @ u[k])
            for k in range(len(result.time) - 1)
        ]
    )


# ------------------------------------------------------------ every scenario
SHIPPED = [
    "paper_line",
    "paper_circle",
    "heavy_five_bar",
    "dual_arm_box",
    "three_finger_disc",
    "biped_stance",
]


def _redundant_box() -> Scenario:
    """The 4-R box (self-motion joints left.1, right.1): the box moves 5 cm up and right
    and turns 0.1 rad, the self-motion joints go to (1.93, 1.22) rad from (1.9, 1.25)."""
    mechanism = CASES["redundant_box"][0]()
    return Scenario(
        name="redundant_box",
        mechanism=mechanism,
        trajectory=Turning(Line((0.0, 0.55), (0.05, 0.6), 1.0, "minimum_jerk"), 0.1, 0.2, 1.0),
        initial_position=(-0.005, 0.545, 0.08),
        duration=1.0,
        force_setpoint=(-10.0, 0.0, 0.0),
        initial_self_motion=(1.9, 1.25),
        self_motion_setpoint=(1.93, 1.22),
    )


SCENARIO_DURATION = 0.08  # s: the fast modes decay by exp(-87 t) ~ 1e-3, the slow one by 0.45


def _short(scenario: Scenario, duration=SCENARIO_DURATION) -> Scenario:
    """The scenario over ``duration`` s at h = SCENARIO_H, unsaturated, one RK4 step per
    period (RK4's error at 2e-4 s is ~1e-12 relative: nothing next to the hold's), started off
    the path in every pose coordinate where the file starts on it (0.02 L, 0.03 rad), so
    every channel has an initial error to follow."""
    mech = scenario.mechanism
    start = np.array(scenario.initial_position, float)
    path = scenario.trajectory.sample(0.0).pose_jet(mech.object.pose_size)[0]
    offset = (
        np.array([0.02, -0.02, 0.03])[: len(start)]
        * np.array([length_scale(mech), length_scale(mech), 1.0])[: len(start)]
    )
    start = np.where(np.abs(start - path) < 1e-3, start + offset, start)
    return dataclasses.replace(
        scenario,
        duration=duration,
        control_period=SCENARIO_H,
        torque_limit=NO_LIMIT,
        rk4_substeps=1,
        initial_position=tuple(start),
    )


def _scenario_run(name, period=SCENARIO_H, duration=SCENARIO_DURATION):
    """(scenario, plant, controller, result) of a short unsaturated run (cached).

    Start at rest with the static torques of an internal set-point off by delta = 0.2 of
    the typical grasp load (the weight shared by the grasps; times L for a moment), so
    that every internal channel, too, starts with an error (e_F(0) = delta)."""
    key = (name, period, duration)
    if key not in _RUNS:
        scenario = (
            _redundant_box()
            if name == "redundant_box"
            else load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
        )
        scenario = dataclasses.replace(_short(scenario, duration), control_period=period)
        plant, controller = scenario.build()
        assert controller.system.mechanism == plant.model  # the exact model
        mech, system = plant.model, controller.system
        q0, pose0 = assemble(mech, scenario.initial_position, scenario.initial_self_motion)
        total = mech.object.mass + sum(link.mass for a in mech.arms for link in a.links)
        load = mech.gravity * total / len(mech.grasps)
        delta = np.array(
            [
                0.2 * load * (length_scale(mech) if system.channels[i].unit == "N m" else 1.0)
                for i in system.internal
            ]
        )
        tau0 = static_torques(
            mech, q0, pose0, np.array(scenario.force_setpoint) + delta, system.internal_forces
        )
        result = simulate(
            plant,
            controller,
            initial_position=scenario.initial_position,
            duration=scenario.duration,
            control_period=period,
            initial_torques=tau0,
            self_motion=scenario.initial_self_motion,
        )
        assert result.success, result.message
        np.testing.assert_allclose(
            result.internal[0] - result.internal_desired[0], delta, rtol=1e-9, atol=1e-9 * load
        )
        _RUNS[key] = (scenario, plant, controller, result)
    return _RUNS[key]


@pytest.mark.parametrize("name", SHIPPED + ["redundant_box"])
def test_third_order_errors_follow_the_design(name):
    """Every motion and self-motion channel's error (and its rate) follows the sampled
    design within sampled_rtol(h) = 4e-3 and the continuous design within
    continuous_rtol(h) = 2e-2 of its largest value (module docstring; h = 2e-4 s)."""
    _, plant, controller, result = _scenario_run(name)
    e_sim, e_dot_sim = simulated_errors(controller, result)
    # every channel starts with an error (~1e-2 of its natural scale or more)
    assert np.all(np.abs(e_sim[0]) > 1e-3), e_sim[0]
    h = result.control_period
    for sampled, tolerance in ((True, sampled_rtol(h)), (False, continuous_rtol(h))):
        e_design, e_dot_design = designed_errors(controller, plant.model, result, sampled=sampled)
        for sim, design in ((e_sim, e_design), (e_dot_sim, e_dot_design)):
            misfit = relative_misfit(sim, design)
            assert np.all(misfit <= tolerance), (sampled, misfit)
    if name == "redundant_box":
        kinds = [controller.system.channels[i].kind.value for i in controller.system.third_order]
        assert kinds.count("self_motion") == 2


@pytest.mark.parametrize("name", SHIPPED + ["redundant_box"])
def test_internal_errors_shrink_by_one_minus_kF_h(name):
    """e_F(t_k) = t - t_d follows e_F(0) (1 - k_F h)^k within max|Delta| / k_F, and each
    step's remainder r_k = e_{k+1} - (1 - k_F h) e_k is the trapezoid h Delta_k / 2 of
    the drift within the period to 0.1 of max_k h |Delta_k| / 2 (module docstring; the
    curvature of t' within a period is O(|lambda| h) ~ 2e-2 of its slope)."""
    _, _, controller, result = _scenario_run(name)
    error = result.internal - result.internal_desired
    k_f, h = controller.gains.force, result.control_period
    steps = np.arange(len(result.time))[:, None]
    expected = error[0] * (1.0 - k_f * h) ** steps
    delta = force_drift(controller, result)
    bound = np.abs(delta).max(axis=0) / k_f
    assert np.all(np.abs(error - expected).max(axis=0) <= bound), (
        np.abs(error - expected).max(axis=0),
        bound,
    )
    remainder = error[1:] - (1.0 - k_f * h) * error[:-1]
    trapezoid = 0.5 * h * delta
    scale = np.abs(trapezoid).max(axis=0)
    assert np.all(np.abs(remainder - trapezoid).max(axis=0) <= 0.1 * scale), (
        np.abs(remainder - trapezoid).max(axis=0) / scale
    )
    # the error decays for real: from 0.2 of the load to < 1e-2 of it by the end (k_F t = 24)
    assert np.all(np.abs(error[-1]) < 1e-2 * np.abs(error[0]))


def test_hold_effect_is_first_order_in_h():
    """Effect 2 of the module docstring: the misfit against the sampled design doubles
    with the period (ratio 1.6-2.4 for h = 4e-4 vs 2e-4; the second-order rest is
    O(|lambda| h) ~ 4e-2 of it), on a rigid object, every channel (the five-bar's
    internal channel: test_force_held_from_equilibrium)."""
    for name in ("dual_arm_box",):
        ratios = []
        for period in (SCENARIO_H, 2 * SCENARIO_H):
            _, plant, controller, result = _scenario_run(name, period=period)
            e_sim, _ = simulated_errors(controller, result)
            e_design, _ = designed_errors(controller, plant.model, result, sampled=True)
            ratios.append(np.abs(e_sim - e_design).max(axis=0))
        ratio = ratios[1] / ratios[0]
        assert np.all((1.6 < ratio) & (ratio < 2.4)), (name, ratio)


# ------------------------------------------------------------ the paper's five-bar
def _circle_run(initial_torques, plant_mass=10.0, duration=0.1, period=H):
    """Run (cached) of the exact-mass (or mismatched-mass) loop on CIRCLE."""
    key = (initial_torques, plant_mass, duration, period)
    if key not in _RUNS:
        model = FiveBar()
        controller = TrajectoryForceController(model, CIRCLE)
        plant = ReducedPlant(replace(model, object_mass=plant_mass), torque_limit=NO_LIMIT, substeps=1)
        result = simulate(
            plant,
            controller,
            initial_position=CIRCLE_START,
            duration=duration,
            control_period=period,
            initial_torques=initial_torques,
        )
        assert result.success, result.message
        _RUNS[key] = (plant, controller, result)
    return _RUNS[key]


def test_joint_error_follows_designed_poles_from_zero_torques():
    """From zero torques the object starts falling (e0'' = theta_d''(0) - theta''(0) with
    the plant's gravity acceleration): the joint errors still follow the design within
    the hold's budget (module docstring). The designed poles are the paper's: the
    companion matrix of the built gains has them (1e-9)."""
    plant, controller, result = _circle_run("zero")
    k0, k1, k2 = OuterLoop().position_gains
    a_cl = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k0, -k1, -k2]])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(a_cl)),
        np.sort_complex(np.array([-86.67 - 50j, -86.67 + 50j, -10.0])),
        rtol=1e-9,
    )
    np.testing.assert_array_equal(controller.gains.k0, [k0, k0])
    e_sim, e_dot_sim = simulated_errors(controller, result)
    # The error is not trivially small: it starts at ~0.04-0.05 rad, and the slow
    # pole leaves exp(-10 * 0.1) ~ 37 % of it at the end.
    assert np.all(np.abs(e_sim[0]) > 0.03)
    for sampled, tolerance in ((True, sampled_rtol(H)), (False, continuous_rtol(H))):
        e_design, e_dot_design = designed_errors(controller, plant.model, result, sampled=sampled)
        for sim, design in ((e_sim, e_design), (e_dot_sim, e_dot_design)):
            assert np.all(relative_misfit(sim, design) <= tolerance), (sampled, relative_misfit(sim, design))


def test_force_error_decays_with_k_F():
    # initial_torques = "zero": F_I(0) = D tau(0) = 0, so F_I - F_d starts at -F_d
    # and ideally follows -F_d exp(-k_F t). Under the zero-order hold the sampled error
    # decays per period like (1 - k_F h) instead of exp(-k_F h); the difference at
    # s = k_F t is about F_d s exp(-s) k_F h / 2 <= F_d k_F h / (2 e) = 0.0055 F_d.
    # Tolerance k_F h / 2 = 0.015 of F_d per component (margin ~e); measured 0.0056.
    _, _, result = _circle_run("zero")
    error = result.interaction_force - result.interaction_force_desired
    expected = -FORCE_SETPOINT * np.exp(-K_F * result.time)[:, None]
    np.testing.assert_allclose(result.interaction_force_desired[0], FORCE_SETPOINT)
    np.testing.assert_allclose(error[0], -FORCE_SETPOINT, atol=1e-12)
    assert np.all(np.abs(error - expected) <= 0.5 * K_F * H * FORCE_SETPOINT), (
        np.abs(error - expected).max(axis=0) / FORCE_SETPOINT
    )


def test_force_held_from_equilibrium():
    # Starting with the equilibrium torques (F_I(0) = F_d) the force error starts at 0
    # and the decoupled force channel would keep it there; the zero-order hold leaks
    # the motion into it. Over one period F_I' = -k_F e_F + s w with
    # w = d/dt (D' theta_dot tau + D u) at held u, so e_F <- (1 - k_F h) e_F + w h^2 / 2,
    # a first-order offset |e_F| <~ h |w| / (2 k_F). |w| is dominated by D' u with
    # |dD/dtheta| |theta_dot| <~ 1 1/(m s) here, so the bound is h max|u| / (2 k_F)
    # (~7e-3 N for max|u| ~ 4e4 N m/s); measured 6.8e-4 N. The offset must also be
    # first order in h: doubling h doubles it (measured ratio 2.01).
    _, controller, result = _circle_run("equilibrium", duration=0.05)
    error = np.abs(result.interaction_force - result.interaction_force_desired).max(axis=1)
    assert error[0] < 1e-10
    bound = H * np.abs(result.torque_rate).max() / (2.0 * K_F)
    assert error.max() <= bound, (error.max(), bound)
    _, _, coarse = _circle_run("equilibrium", duration=0.05, period=2 * H)
    coarse_error = np.abs(coarse.interaction_force - coarse.interaction_force_desired).max()
    assert 1.7 < coarse_error / error.max() < 2.3, coarse_error / error.max()


def test_force_channel_exact_with_wrong_plant_mass():
    # Plant 20 kg, controller 10 kg. F_I = D(theta) tau and its derivative
    # D' theta_dot tau + D u do not involve the mass, and the force rows of the
    # feedback solve D u = v_F - D' theta_dot tau exactly: the force error still decays
    # as exp(-k_F t), with the same zero-order-hold tolerance as above.
    _, _, result = _circle_run("zero", plant_mass=20.0, duration=0.05)
    error = result.interaction_force - result.interaction_force_desired
    expected = -FORCE_SETPOINT * np.exp(-K_F * result.time)[:, None]
    assert np.all(np.abs(error - expected) <= 0.5 * K_F * H * FORCE_SETPOINT), (
        np.abs(error - expected).max(axis=0) / FORCE_SETPOINT
    )


def test_position_channel_feels_the_wrong_plant_mass():
    # Contrast to the test above (and proof that the pole test can fail): A scales
    # as 1/m, so with twice the mass theta''' = (A_true / A_nominal) v + ... and the
    # joint error leaves the designed response by far more than the 1 % tolerance
    # (measured > 20 % of the largest error), against either design.
    plant, controller, result = _circle_run("zero", plant_mass=20.0, duration=0.05)
    e_sim, _ = simulated_errors(controller, result)
    for sampled in (True, False):
        e_design, _ = designed_errors(controller, plant.model, result, sampled=sampled)
        assert np.all(relative_misfit(e_sim, e_design) > 0.05)


@pytest.mark.parametrize(
    "torque_limit, tolerance",
    [
        # No saturation: smooth right-hand side, RK4 global error O(h_s^4) with
        # h_s = 1e-3 / 4 s. Measured 4.5e-12 m against solve_ivp (DOP853, rtol 1e-10),
        # falling ~16x per doubling of the substeps; tolerance 1e-10 m (margin ~20).
        (NO_LIMIT, 1e-10),
        # The paper's 150 N m: joint 1 saturates at the start, tau(t) has kinks inside
        # the periods and RK4 drops to low order across them. Measured 6.4e-8 m;
        # tolerance 1e-6 m (margin ~15).
        (150.0, 1e-6),
    ],
    ids=["unsaturated", "saturated-150Nm"],
)
def test_rk4_matches_solve_ivp_on_paper_line(torque_limit, tolerance):
    """The first 0.05 s of the paper's line (the worst differences arise in the first
    periods, where the object starts off the path and the torque rates are largest: the
    old test's 0.3 s measured the same)."""
    model = FiveBar()
    controller = TrajectoryForceController(model, Line((0.1, 0.1), (0.9, 0.1), 1.0))
    runs = {}
    for method, substeps in (("solve_ivp", 4), ("rk4", 4), ("rk4", 2)):
        plant = ReducedPlant(model, torque_limit=torque_limit, substeps=substeps, method=method)
        runs[method, substeps] = simulate(
            plant,
            controller,
            initial_position=(0.05, 0.05),
            duration=0.05,
            control_period=1e-3,
            initial_torques="equilibrium",
        )
        assert runs[method, substeps].success, runs[method, substeps].message
    reference = runs["solve_ivp", 4].position
    error_4 = np.abs(runs["rk4", 4].position - reference).max()
    error_2 = np.abs(runs["rk4", 2].position - reference).max()
    assert error_4 <= tolerance, error_4
    # RK4 converges: halving the substep reduces the error (by ~16 unsaturated).
    assert error_4 < error_2
    if torque_limit == NO_LIMIT:
        assert 8.0 < error_2 / error_4 < 32.0, error_2 / error_4
    else:
        assert np.abs(runs["rk4", 4].torque).max() == pytest.approx(150.0)  # saturation was hit


def test_controller_settings_of_a_scenario_file_take_effect(tmp_path):
    """A file's [controller] values reach the controller the scenario builds: the poles
    (the companion matrix of the built gains has them, to 1e-9), the nominal mass, and
    k_F and F_d: from zero torques the force error follows -F_d exp(-k_F t) within
    the zero-order-hold budget k_F h / 2 of F_d (see test_force_error_decays_with_k_F),
    with k_F = 100 1/s and F_d = (2, -1) N instead of the paper's 300 and (1, 1.5), the
    torque limit lifted (saturation, not the law, would shape the transient)."""
    text = (resources.files("closedchain") / "scenarios" / "paper_circle.toml").read_text()
    for old, new in (
        ("nominal_mass = 10.0", "nominal_mass = 9.0"),
        (
            "position_poles = [[-10.0, 0.0], [-86.67, 50.0], [-86.67, -50.0]]",
            "position_poles = [[-5.0, 0.0], [-40.0, 30.0], [-40.0, -30.0]]",
        ),
        ("force_gain = 300.0", "force_gain = 100.0"),
        ("force_setpoint = [1.0, 1.5]", "force_setpoint = [2.0, -1.0]"),
        ("duration = 2.0\ncontrol", "duration = 0.1\ncontrol"),
        ('initial_torques = "equilibrium"', 'initial_torques = "zero"'),
        ("object_mass = 10.0", "object_mass = 9.0"),
        ("torque_limit = 150.0", "torque_limit = 1e9"),
    ):  # no saturation
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "custom.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    plant, controller = scenario.build()
    assert controller.model.object.mass == 9.0 and plant.model.object.mass == 9.0
    k0, k1, k2 = controller.outer_loop.position_gains
    companion = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k0, -k1, -k2]])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(companion)),
        np.sort_complex(np.array([-40 - 30j, -40 + 30j, -5.0])),
        rtol=1e-9,
    )
    np.testing.assert_array_equal(controller.gains.force, [100.0, 100.0])
    result = simulate(
        plant,
        controller,
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=scenario.control_period,
        initial_torques="zero",
    )
    assert result.success, result.message
    setpoint, gain, h = np.array([2.0, -1.0]), 100.0, scenario.control_period
    np.testing.assert_allclose(result.interaction_force_desired, np.tile(setpoint, (101, 1)))
    error = result.interaction_force - setpoint
    expected = -setpoint * np.exp(-gain * result.time)[:, None]
    assert np.all(np.abs(error - expected) <= 0.5 * gain * h * np.abs(setpoint)), np.abs(
        error - expected
    ).max(axis=0)


def test_per_channel_gains_of_a_scenario_reach_the_channels():
    """Per-channel poles and force gains (a set per motion channel, one k_F per internal
    channel, separate self-motion poles) land on their channels in output order: each
    channel's companion matrix has its own poles (1e-9)."""
    scenario = _redundant_box()
    poles = [(-5.0, -20.0 + 10j, -20.0 - 10j), (-6.0, -30.0, -31.0), (-7.0, -8.0, -9.0)]
    motion_poles = [(-11.0, -12.0, -13.0), (-14.0, -15.0, -16.0)]
    loop = OuterLoop(position_poles=poles, force_gain=(100.0, 200.0, 300.0), self_motion_poles=motion_poles)
    controller = dataclasses.replace(scenario, outer_loop=loop).controller()
    gains = controller.gains
    for i, wanted in enumerate(poles + motion_poles):
        companion = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-gains.k0[i], -gains.k1[i], -gains.k2[i]]])
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(companion)),
            np.sort_complex(np.array(wanted, dtype=complex)),
            rtol=1e-9,
        )
    np.testing.assert_array_equal(gains.force, [100.0, 200.0, 300.0])


@pytest.mark.parametrize("spread", [0.0, 1e-8, 1e-6, 1e-3])
def test_repeated_and_nearly_repeated_poles_are_placed(spread):
    """(s + 10)^3 = s^3 + 30 s^2 + 300 s + 1000: k = (1000, 300, 30) for a triple pole at
    -10, and within spread^2-sized terms for poles spread apart (scipy's robust place
    refuses the first and, unchecked, returned k0 = -400 for a 1e-8 spread)."""
    gains = OuterLoop(position_poles=(-10.0, -10.0 - spread, -10.0 + spread)).position_gains
    np.testing.assert_allclose(gains, [1000.0 - 10.0 * spread**2, 300.0 - spread**2, 30.0], rtol=1e-9)
