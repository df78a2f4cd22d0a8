"""Closed-loop behaviour of the sampled controller on the reduced plant.

Yun & Kumar (1991), Sections III-IV: after exact linearization the joint
errors obey e''' + k2 e'' + k1 e' + k0 e = 0 (poles -10, -86.67 +/- 50j) and
the force errors e_F' = -k_F e_F (k_F = 300 1/s). Here the controller runs
every h = 1e-4 s with a zero-order hold on u = tau_dot; the torque rate is
not saturated (torque_limit = 1e9 N m) and, except in the mass-mismatch
test, the controller's model is the plant's.

Zero-order-hold budget. Holding u over a period delays the feedback by about
h/2, which perturbs each mode of rate |lambda| by a relative O(|lambda| h).
The fastest position poles have |lambda| = |-86.67 +/- 50j| ~ 100 1/s, so
|lambda| h ~ 1e-2; the force loop has k_F h = 0.03. Both discrepancies were
checked to scale linearly with h (x10 at h = 1e-3).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from closedchain import (Circle, FiveBar, Line, OuterLoop, ReducedPlant,
                         TrajectoryForceController, simulate)

H = 1e-4                       # s, control period
NO_LIMIT = 1e9                 # N m: no saturation
FORCE_SETPOINT = np.array([1.0, 1.5])   # N, the ConstantForce default (paper)
K_F = 300.0                    # 1/s, the paper's force gain (OuterLoop default)
CIRCLE = Circle((0.5, 1.4), 0.15, 2.0)   # starts at (0.65, 1.4); elbows near 80 deg
CIRCLE_START = (0.62, 1.38)    # m, slightly off the circle's first point

_RUNS: dict = {}


def _circle_run(initial_torques, plant_mass=10.0, duration=0.5):
    """Run (cached) of the exact-mass (or mismatched-mass) loop on CIRCLE."""
    key = (initial_torques, plant_mass, duration)
    if key not in _RUNS:
        model = FiveBar()
        controller = TrajectoryForceController(model, CIRCLE)
        plant = ReducedPlant(replace(model, object_mass=plant_mass), torque_limit=NO_LIMIT,
                             substeps=1)
        result = simulate(plant, controller, initial_position=CIRCLE_START, duration=duration,
                          control_period=H, initial_torques=initial_torques)
        assert result.success, result.message
        _RUNS[key] = (plant, controller, result)
    return _RUNS[key]


def _designed_joint_error(plant, controller, result):
    """e(t_k) and e'(t_k) (n, 2) of e''' + k2 e'' + k1 e' + k0 e = 0 from the actual start.

    e0 = theta_d(0) - theta(0), e0' = theta_d'(0) - 0 (at rest), e0'' = theta_d''(0) - theta''(0)
    with theta''(0) = A tau(0) + B of the plant. The samples are
    (e, e', e'')(t_k) = expm(A_cl t_k) (e0, e0', e0''), computed as powers of expm(A_cl h).
    """
    k0, k1, k2 = OuterLoop().position_gains
    a_cl = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k0, -k1, -k2]])
    # Independent check of the gains: the companion matrix has the paper's poles.
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(a_cl)),
                               np.sort_complex(np.array([-86.67 - 50j, -86.67 + 50j, -10.0])),
                               rtol=1e-9)
    theta0, tau0 = result.theta[0, 0:2], result.torque[0]
    reference0, _ = controller.joint_reference(0.0)
    acc0 = plant.model.joint_acceleration(theta0, np.zeros(2), tau0)
    state = np.array([reference0[0] - theta0, reference0[1], reference0[2] - acc0])  # (3, 2)
    step = expm(a_cl * result.control_period)
    samples = []
    for _ in result.time:
        samples.append(state.copy())
        state = step @ state
    samples = np.array(samples)          # (n, 3, 2)
    return samples[:, 0, :], samples[:, 1, :]


def _simulated_joint_error(controller, result):
    rows = np.array([controller.joint_reference(t)[0] for t in result.time])   # (n, 4, 2)
    return rows[:, 0, :] - result.theta[:, 0:2], rows[:, 1, :] - result.theta_dot[:, 0:2]


@pytest.mark.parametrize("initial_torques", ["zero", "equilibrium"])
def test_joint_error_follows_designed_poles(initial_torques):
    plant, controller, result = _circle_run(initial_torques)
    e_design, e_dot_design = _designed_joint_error(plant, controller, result)
    e_sim, e_dot_sim = _simulated_joint_error(controller, result)
    # The error is not trivially small: it starts at ~0.04-0.05 rad, and the slow
    # pole leaves exp(-10 * 0.5) ~ 0.7 % of it at the end.
    assert np.all(np.abs(e_design[0]) > 0.03)
    # Tolerance: |lambda| h ~ 1e-2 of the largest error (module docstring);
    # measured 1.2e-3 (e) and 4.3e-3 (e', carried more by the fast modes).
    for sim, design in ((e_sim, e_design), (e_dot_sim, e_dot_design)):
        scale = np.abs(design).max(axis=0)
        assert np.all(np.abs(sim - design).max(axis=0) <= 1e-2 * scale), (
            np.abs(sim - design).max(axis=0) / scale)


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
        np.abs(error - expected).max(axis=0) / FORCE_SETPOINT)


def test_force_held_from_equilibrium():
    # Starting with the equilibrium torques (F_I(0) = F_d) the force error starts at 0
    # and the decoupled force channel would keep it there; the zero-order hold leaks
    # the motion into it. Over one period F_I' = -k_F e_F + s w with
    # w = d/dt (D' theta_dot tau + D u) at held u, so e_F <- (1 - k_F h) e_F + w h^2 / 2,
    # a first-order offset |e_F| <~ h |w| / (2 k_F). |w| is dominated by D' u with
    # |dD/dtheta| |theta_dot| <~ 1 1/(m s) here, so the bound is h max|u| / (2 k_F)
    # (~7e-3 N for max|u| ~ 4e4 N m/s); measured 6.8e-4 N. The offset must also be
    # first order in h: doubling h doubles it (measured ratio 2.01).
    _, controller, result = _circle_run("equilibrium")
    error = np.abs(result.interaction_force - result.interaction_force_desired).max(axis=1)
    assert error[0] < 1e-10
    bound = H * np.abs(result.torque_rate).max() / (2.0 * K_F)
    assert error.max() <= bound, (error.max(), bound)
    early = result.time <= 0.1
    coarse = simulate(ReducedPlant(FiveBar(), torque_limit=NO_LIMIT, substeps=1), controller,
                      initial_position=CIRCLE_START, duration=0.1, control_period=2 * H,
                      initial_torques="equilibrium")
    assert coarse.success, coarse.message
    coarse_error = np.abs(coarse.interaction_force - coarse.interaction_force_desired).max()
    assert 1.7 < coarse_error / error[early].max() < 2.3, coarse_error / error[early].max()


def test_force_channel_exact_with_wrong_plant_mass():
    # Plant 20 kg, controller 10 kg. F_I = D(theta) tau and its derivative
    # D' theta_dot tau + D u do not involve the mass, and the force rows of the
    # feedback solve D u = v_F - D' theta_dot tau exactly: the force error still decays
    # as exp(-k_F t), with the same zero-order-hold tolerance as above.
    _, _, result = _circle_run("zero", plant_mass=20.0, duration=0.1)
    error = result.interaction_force - result.interaction_force_desired
    expected = -FORCE_SETPOINT * np.exp(-K_F * result.time)[:, None]
    assert np.all(np.abs(error - expected) <= 0.5 * K_F * H * FORCE_SETPOINT), (
        np.abs(error - expected).max(axis=0) / FORCE_SETPOINT)


def test_position_channel_feels_the_wrong_plant_mass():
    # Contrast to the test above (and proof that the pole test can fail): A scales
    # as 1/m, so with twice the mass theta''' = (A_true / A_nominal) v + ... and the
    # joint error leaves the designed response by far more than the 1 % tolerance
    # (measured > 20 % of the largest error).
    plant, controller, result = _circle_run("zero", plant_mass=20.0, duration=0.1)
    e_design, _ = _designed_joint_error(plant, controller, result)
    e_sim, _ = _simulated_joint_error(controller, result)
    scale = np.abs(e_design).max(axis=0)
    assert np.all(np.abs(e_sim - e_design).max(axis=0) > 0.05 * scale)


@pytest.mark.parametrize("torque_limit, tolerance", [
    # No saturation: smooth right-hand side, RK4 global error O(h_s^4) with
    # h_s = 1e-3 / 4 s. Measured 4.7e-12 m against solve_ivp (DOP853, rtol 1e-10),
    # falling ~16x per doubling of the substeps; tolerance 1e-10 m (margin ~20).
    (NO_LIMIT, 1e-10),
    # The paper's 150 N m: joint 1 saturates at the start, tau(t) has kinks inside
    # the periods and RK4 drops to low order across them. Measured 6.4e-8 m;
    # tolerance 1e-6 m (margin ~15).
    (150.0, 1e-6),
], ids=["unsaturated", "saturated-150Nm"])
def test_rk4_matches_solve_ivp_on_paper_line(torque_limit, tolerance):
    model = FiveBar()
    controller = TrajectoryForceController(model, Line((0.1, 0.1), (0.9, 0.1), 1.0))
    runs = {}
    for method, substeps in (("solve_ivp", 4), ("rk4", 4), ("rk4", 2)):
        plant = ReducedPlant(model, torque_limit=torque_limit, substeps=substeps, method=method)
        runs[method, substeps] = simulate(
            plant, controller, initial_position=(0.05, 0.05), duration=0.3,
            control_period=1e-3, initial_torques="equilibrium")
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
    from importlib import resources

    from closedchain.analysis.config import load_scenario
    text = (resources.files("closedchain") / "scenarios" / "paper_circle.toml").read_text()
    for old, new in (("nominal_mass = 10.0", "nominal_mass = 9.0"),
                     ("position_poles = [[-10.0, 0.0], [-86.67, 50.0], [-86.67, -50.0]]",
                      "position_poles = [[-5.0, 0.0], [-40.0, 30.0], [-40.0, -30.0]]"),
                     ("force_gain = 300.0", "force_gain = 100.0"),
                     ("force_setpoint = [1.0, 1.5]", "force_setpoint = [2.0, -1.0]"),
                     ("duration = 2.0\ncontrol", "duration = 0.1\ncontrol"),
                     ('initial_torques = "equilibrium"', 'initial_torques = "zero"'),
                     ("object_mass = 10.0", "object_mass = 9.0"),
                     ("torque_limit = 150.0", "torque_limit = 1e9")):   # no saturation
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "custom.toml"
    path.write_text(text)
    scenario = load_scenario(path)
    plant, controller = scenario.build()
    assert controller.model.object_mass == 9.0 and plant.model.object_mass == 9.0
    k0, k1, k2 = controller.outer_loop.position_gains
    companion = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-k0, -k1, -k2]])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(companion)),
                               np.sort_complex(np.array([-40 - 30j, -40 + 30j, -5.0])),
                               rtol=1e-9)
    result = simulate(plant, controller, initial_position=scenario.initial_position,
                      duration=scenario.duration, control_period=scenario.control_period,
                      initial_torques="zero")
    assert result.success, result.message
    setpoint, gain, h = np.array([2.0, -1.0]), 100.0, scenario.control_period
    np.testing.assert_allclose(result.interaction_force_desired, np.tile(setpoint, (101, 1)))
    error = result.interaction_force - setpoint
    expected = -setpoint * np.exp(-gain * result.time)[:, None]
    assert np.all(np.abs(error - expected) <= 0.5 * gain * h * np.abs(setpoint)), (
        np.abs(error - expected).max(axis=0))


@pytest.mark.parametrize("spread", [0.0, 1e-8, 1e-6, 1e-3])
def test_repeated_and_nearly_repeated_poles_are_placed(spread):
    """(s + 10)^3 = s^3 + 30 s^2 + 300 s + 1000: k = (1000, 300, 30) for a triple pole at
    -10, and within spread^2-sized terms for poles spread apart (scipy's robust place
    refuses the first and, unchecked, returned k0 = -400 for a 1e-8 spread)."""
    gains = OuterLoop(position_poles=(-10.0, -10.0 - spread, -10.0 + spread)).position_gains
    np.testing.assert_allclose(gains, [1000.0 - 10.0 * spread**2, 300.0 - spread**2, 30.0],
                               rtol=1e-9)
