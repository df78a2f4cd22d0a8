"""The 3-D chain's controller (issue 10, step 3) on two UR5s holding a 2 kg box.

Yun & Kumar (1991), Sections III-IV, carried to 3-D (:mod:`closedchain.control.outputs3d`,
:mod:`closedchain.control.controller3d`, :mod:`closedchain.simulation.plant3d`). One
controller is built per module (the linearization's graph takes seconds).

* Relative degrees: derived 3 for the centre of mass and the chart, 1 for each internal
  coordinate; Phi of full rank at random closure-consistent states.
* Linearization (independent of the Lie derivatives): along the flow of the extended
  plant ``(q, q_dot, tau)' = (q_dot, q_ddot, u)`` (q_ddot from constrained_dynamics_3d,
  RK4 over +-eps), the third-order outputs' second derivatives - the centre of mass's
  acceleration from the dynamics and the chart's c'' from the rotation jet (R, [w]x R,
  ...) with w, w' from the dynamics - and the internal coordinates t = E(R) w of the
  dynamics' wrenches, differentiated by Richardson-extrapolated central differences,
  equal v. Budget as tests/test_linearization.py: truncation O(eps^4), rounding ~3
  eps_mach |y''| / eps; at eps = 1e-4 s both are below 1e-9 of |v| + |b| (measured
  worst 2.8e-10 at 3 states); tolerance 1e-7.
* Closed loop (exact model, no saturation, h = 5e-4 s): the pose channels' errors follow
  the sampled design of the placed poles within 0.2 |lambda| h of their largest value (the
  zero-order hold's drift, tests/test_closed_loop.py's budget), the continuous design
  within |lambda| h; the internal errors shrink by (1 - k_F h) per sample within
  max |Delta| / k_F; the closure error stays below 1e-9.
"""

from __future__ import annotations


import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

import _closed3d_states as cs
from closedchain.control.controller3d import (
    TrajectoryForceController3D,
    chart_jet_function,
    check_chart_path,
    rotation_jet,
)
from closedchain.control.outputs3d import ExtendedSystem3D, chart_angle, gibbs_chart
from closedchain.errors import ParameterError, SingularConfigurationError, UnreachableError
from closedchain.model import closure_errors_3d, constrained_dynamics_3d, internal_matrix_3d, object_state_3d
from closedchain.model.assembly3d import assemble_3d
from closedchain.model.statics3d import static_torques_3d
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d
from closedchain.trajectories3d import Hold3D, LineTurn3D, PoseSample3D, axis_rotation

H = 5e-4  # s, control period of the closed-loop run
DURATION = 0.08  # s: the fast modes decay by exp(-87 t) ~ 1e-3
FASTEST_POLE = abs(-86.67 + 50j)  # 1/s
EPS = 1e-4  # s, finite-difference step along the flow
FD_RTOL = 1e-7

MECH = cs.pair("ur5", "ur5")


def configuration(position, rotation):
    """Joints (12,) holding the object frame at (position, rotation), by each arm's IK."""
    return assemble_3d(MECH, position, rotation, [cs.SEEDS["ur5"]] * 2)


Q0 = configuration(cs.NOMINAL, np.eye(3))
COM0 = np.asarray(object_state_3d(MECH, Q0).com)
SETPOINT = np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # squeeze 20 N, no moments
DELTA = np.array([5.0, 0.5, -0.5, 0.3, -0.3, 0.4])  # start off the set-point
#: The desired path starts off the start pose in every coordinate (1 cm, 0.02-0.03 rad).
START_ROTATION = Rotation.from_rotvec([0.02, -0.02, 0.03]).as_matrix()
TRAJECTORY = LineTurn3D(
    COM0 + [0.01, -0.01, 0.01], COM0 + [0.03, 0.0, 0.03], 0.5, (0.0, 0.0, 1.0), 0.1, START_ROTATION
)


@pytest.fixture(scope="module")
def controller():
    from closedchain.control.reference import ConstantForce

    return TrajectoryForceController3D(MECH, TRAJECTORY, force_setpoint=ConstantForce(tuple(SETPOINT)))


@pytest.fixture(scope="module")
def states():
    return cs.states(MECH, [cs.SEEDS["ur5"]] * 2, 3, np.random.default_rng(7))


@pytest.fixture(scope="module")
def run(controller):
    tau0 = static_torques_3d(MECH, Q0, SETPOINT + DELTA)
    return simulate_3d(
        ReducedPlant3D(MECH, substeps=1), controller, q0=Q0, tau0=tau0, duration=DURATION, control_period=H
    )


# ---------------------------------------------------------------- pieces
def test_assembly_reaches_the_pose_and_refuses_an_unreachable_one():
    """assemble_3d: the chart gives back the chosen object pose, every closure error is 0;
    a pose 2 m away is one UnreachableError line naming the arm."""
    rotation = Rotation.from_rotvec([0.05, -0.1, 0.2]).as_matrix()
    q = configuration(cs.NOMINAL + [0.02, -0.01, 0.03], rotation)
    state = object_state_3d(MECH, q)
    np.testing.assert_allclose(state.position, cs.NOMINAL + [0.02, -0.01, 0.03], atol=1e-12)
    np.testing.assert_allclose(state.rotation, rotation, atol=1e-12)
    assert np.abs(closure_errors_3d(MECH, q)).max() < 1e-12
    with pytest.raises(UnreachableError, match="arm 'left': its grasp frame at .* not reached"):
        configuration(cs.NOMINAL + [0.0, 0.0, 2.0], np.eye(3))


def test_static_torques_hold_the_object_at_rest():
    """At the static torques the dynamics give zero accelerations and E w = t_d."""
    motion = constrained_dynamics_3d(MECH, Q0, np.zeros(12), static_torques_3d(MECH, Q0, SETPOINT + DELTA))
    assert np.abs(motion.q_ddot).max() < 1e-10
    assert np.abs(motion.object_acceleration).max() < 1e-10
    internal = internal_matrix_3d(MECH, np.eye(3)) @ np.concatenate(motion.wrenches)
    np.testing.assert_allclose(internal, SETPOINT + DELTA, atol=1e-9)


def test_gibbs_chart_is_tan_half_angle_times_axis():
    rng = np.random.default_rng(1)
    reference = Rotation.random(random_state=3).as_matrix()
    for _ in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, 3.0)
        rotation = reference @ axis_rotation(axis, angle)
        chart = np.array(gibbs_chart(rotation, reference)).ravel()
        np.testing.assert_allclose(chart, np.tan(angle / 2) * axis, rtol=1e-12, atol=1e-12)
        assert abs(chart_angle(rotation, reference) - angle) < 1e-7


def test_trajectory_and_chart_jet_by_finite_differences():
    """LineTurn3D's derivatives and the chart's jet (from w, w', w'') against central
    differences of the sampled position and chart (h = 1e-4 s: error ~ h^2 |y'''''|)."""
    jet = chart_jet_function(tuple(map(tuple, START_ROTATION)))

    def chart_rows(t):
        rows = rotation_jet(TRAJECTORY.sample(t))
        return np.array(jet(np.concatenate([m.ravel(order="F") for m in rows])))

    h = 1e-4
    for t in (0.1, 0.23, 0.4):
        rows = chart_rows(t)
        values = [
            np.array(gibbs_chart(TRAJECTORY.sample(t + k * h).rotation, START_ROTATION)).ravel()
            for k in (-2, -1, 0, 1, 2)
        ]
        np.testing.assert_allclose(rows[0], values[2], atol=1e-15)
        np.testing.assert_allclose(rows[1], (values[3] - values[1]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(rows[2], (values[3] - 2 * values[2] + values[1]) / h**2, atol=1e-5)
        third = (values[4] - 2 * values[3] + 2 * values[1] - values[0]) / (2 * h**3)
        np.testing.assert_allclose(rows[3], third, atol=1e-3 * np.abs(rows[3]).max() + 1e-6)
        position = [TRAJECTORY.sample(t + k * h).position for k in (-1, 0, 1)]
        np.testing.assert_allclose(
            TRAJECTORY.sample(t).velocity, (position[2] - position[0]) / (2 * h), atol=1e-9
        )
    # the jump convention: at t = 0 the jerk is already the profile's, at the end it is 0
    assert np.abs(TRAJECTORY.sample(0.0).jerk).max() > 0
    assert np.abs(TRAJECTORY.sample(0.5).jerk).max() == 0.0


def test_relative_degrees_and_full_rank_phi(controller, states):
    system = controller.system
    assert [c.name for c in system.channels][:6] == [
        "com.x",
        "com.y",
        "com.z",
        "chart.x",
        "chart.y",
        "chart.z",
    ]
    assert controller.linearization.relative_degrees == (3,) * 6 + (1,) * 6
    for state in states:
        phi = controller.linearization.Phi(np.concatenate([state.q, state.q_dot, state.tau]))
        assert np.all(np.isfinite(phi))
        singular = np.linalg.svd(phi, compute_uv=False)
        assert singular[-1] > 1e-6 * singular[0], singular


# ---------------------------------------------------------------- linearization
def _flow(x, u, step):
    """The extended plant's state after ``step`` s (RK4, one step) of held u."""

    def rate(x):
        q, q_dot, tau = x[:12], x[12:24], x[24:]
        return np.concatenate([q_dot, constrained_dynamics_3d(MECH, q, q_dot, tau).q_ddot, u])

    k1 = rate(x)
    k2 = rate(x + 0.5 * step * k1)
    k3 = rate(x + 0.5 * step * k2)
    k4 = rate(x + step * k3)
    return x + step / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _plant_outputs(x, reference):
    """(y'' of com and chart (6,), t (6,)) from the dynamics at the state x (plant side)."""
    q, q_dot, tau = x[:12], x[12:24], x[24:]
    motion = constrained_dynamics_3d(MECH, q, q_dot, tau)
    state = object_state_3d(MECH, q, q_dot)
    sample = PoseSample3D(
        state.com,
        state.velocity,
        motion.object_acceleration[:3],
        np.zeros(3),
        np.asarray(state.rotation),
        state.angular_velocity,
        motion.object_acceleration[3:],
        np.zeros(3),
    )
    jet = rotation_jet(sample)
    chart = np.array(chart_jet_function(reference)(np.concatenate([m.ravel(order="F") for m in jet])))
    internal = internal_matrix_3d(MECH, np.asarray(state.rotation)) @ np.concatenate(motion.wrenches)
    return np.concatenate([motion.object_acceleration[:3], chart[2]]), internal


def test_feedback_linearizes_on_the_plant(controller, states):
    """y''' = v (com, chart) and t' = v (internal) under u = Phi^-1 (v - b), by central
    differences on the plant's flow; with u = 0 the same differences give b, which is
    large (a wrong drift or Phi would show). Measured worst: see the assertion."""
    rng = np.random.default_rng(11)
    reference = controller.system.orientation_reference
    worst = 0.0
    for state in states:
        x = np.concatenate([state.q, state.q_dot, state.tau])
        v = np.concatenate([rng.uniform(-10.0, 10.0, 6), rng.uniform(-3e3, 3e3, 6)])
        _, drift, _ = controller.linearization.evaluate(x)
        for u, target in ((controller.linearization.control(x, v), v), (np.zeros(12), drift)):

            def derivative(step):
                plus = _plant_outputs(_flow(x, u, step), reference)
                minus = _plant_outputs(_flow(x, u, -step), reference)
                return np.concatenate([(p - m) / (2 * step) for p, m in zip(plus, minus)])

            measured = (4 * derivative(EPS / 2) - derivative(EPS)) / 3
            scale = np.abs(v) + np.abs(drift)
            misfit = np.abs(measured - target) / scale
            worst = max(worst, misfit.max())
            assert np.all(misfit < FD_RTOL), misfit
        assert np.abs(drift).max() > 1e-3 * np.abs(v).max()  # b is not negligible
    print(f"worst relative misfit {worst:.2e}")


# ---------------------------------------------------------------- closed loop
def _designed(controller, run, sampled):
    """(e, e') (k, 6) of the designed error system of the pose channels from the run's
    initial errors (tests/test_closed_loop.py's designed_errors)."""
    reference = np.array([controller.reference(t).third for t in run.time])
    jet0 = _plant_outputs(
        np.concatenate([run.theta[0], run.theta_dot[0], run.torque[0]]),
        controller.system.orientation_reference,
    )[0]
    y0 = np.concatenate([run.com[0], run.chart[0]])
    gains = controller.gains
    out = np.empty((len(run.time), 2, 6))
    integrator = np.diag([1.0, 1.0], 1)
    for i in range(6):
        k0, k1, k2 = gains.k0[i], gains.k1[i], gains.k2[i]
        if not sampled:
            a_cl = integrator + np.array([[0, 0, 0], [0, 0, 0], [-k0, -k1, -k2]])
            step = expm(a_cl * H)
            e = np.array([reference[0, 0, i] - y0[i], reference[0, 1, i], reference[0, 2, i] - jet0[i]])
            for k in range(len(run.time)):
                out[k, :, i] = e[:2]
                e = step @ e
            continue
        augmented = np.zeros((4, 4))
        augmented[0:3, 0:3], augmented[2, 3] = integrator, 1.0
        block = expm(augmented * H)
        y = np.array([y0[i], 0.0, jet0[i]])
        for k in range(len(run.time)):
            e = reference[k, 0:3, i] - y
            out[k, :, i] = e[:2]
            y = block[0:3, 0:3] @ y + block[0:3, 3] * (reference[k, 3, i] + k2 * e[2] + k1 * e[1] + k0 * e[0])
    return out[:, 0], out[:, 1]


def _simulated(controller, run):
    reference = controller.system.orientation_reference
    rates = []
    for rotation, omega in zip(run.rotation, run.angular_velocity):
        sample = PoseSample3D(*[np.zeros(3)] * 4, rotation, omega, np.zeros(3), np.zeros(3))
        jet = rotation_jet(sample)
        rates.append(
            np.array(chart_jet_function(reference)(np.concatenate([m.ravel(order="F") for m in jet])))[1]
        )
    e = np.hstack([run.com_desired - run.com, run.chart_desired - run.chart])
    desired_rate = np.array([controller.reference(t).third[1] for t in run.time])
    e_dot = desired_rate - np.hstack([run.com_rate, np.array(rates)])
    return e, e_dot


def test_pose_errors_follow_the_design(controller, run):
    e_sim, e_dot_sim = _simulated(controller, run)
    assert np.all(np.abs(e_sim[0]) > 5e-3), e_sim[0]  # every channel starts off
    for sampled, tolerance in ((True, 0.2 * FASTEST_POLE * H), (False, FASTEST_POLE * H)):
        e, e_dot = _designed(controller, run, sampled)
        for sim, design in ((e_sim, e), (e_dot_sim, e_dot)):
            misfit = np.abs(sim - design).max(axis=0) / np.abs(design).max(axis=0)
            assert np.all(misfit <= tolerance), (sampled, misfit)
    assert run.closure_error.max() < 1e-9


def test_result_arrays_have_their_documented_shapes(run):
    """The result's numpydoc Attributes shapes, read by the shape test's checker (every
    array field documented)."""
    from test_documented_shapes import check_attributes

    check_attributes(run, {"n": len(run.time), "n_q": 12, "n_self": 0, "n_int": 6, "n_c": 12})


def test_controller_methods_return_their_documented_shapes(controller, run):
    """The controller's numpydoc Returns shapes at the run's first state (its
    linearization is this module's; the cheap 3-D functions are checked in
    tests/test_documented_shapes3d.py)."""
    from test_documented_shapes import check_returns
    from test_documented_shapes3d import controller_cases

    x = np.concatenate([run.theta[0], run.theta_dot[0], run.torque[0]])
    cases, extra = controller_cases(controller, x)
    for function, arguments in cases:
        check_returns(function, function(*arguments), {"n_q": 12, "n_int": 6, **extra})


def test_internal_errors_shrink_by_one_minus_kF_h(controller, run):
    """e_F = t - t_d follows e_F(0) (1 - k_F h)^k within max|Delta| / k_F (Delta: the
    change of t' over a period at the held u, from the controller's model)."""
    error = run.internal - run.internal_desired
    np.testing.assert_allclose(error[0], DELTA, atol=1e-8)
    k_f = controller.gains.force
    expected = error[0] * (1.0 - k_f * H) ** np.arange(len(run.time))[:, None]
    lin, internal = controller.linearization, controller.system.internal
    rates = []
    for q, q_dot, tau in zip(run.theta, run.theta_dot, run.torque):
        phi, drift, _ = lin.evaluate(np.concatenate([q, q_dot, tau]))
        rates.append((drift[internal], phi[internal]))
    delta = np.array(
        [
            (rates[k + 1][0] + rates[k + 1][1] @ u) - (rates[k][0] + rates[k][1] @ u)
            for k, u in enumerate(run.torque_rate[:-1])
        ]
    )
    bound = np.abs(delta).max(axis=0) / k_f + 1e-9 * np.abs(DELTA).max()  # + rounding
    assert np.all(np.abs(error - expected).max(axis=0) <= bound)
    assert np.all(np.abs(error[-1]) < 1e-2 * np.abs(error[0]))


# ---------------------------------------------------------------- bad input
def test_rank_loss_is_one_line_naming_the_outputs(controller, states):
    """At a UR5 wrist singularity (wrist 2 at 0: wrist 1 and 3 aligned) Phi loses rank."""
    state = states[0]
    q = state.q.copy()
    q[6 + 4] = 0.0  # right.wrist_2_joint
    x = np.concatenate([q, state.q_dot, state.tau])
    with pytest.raises(SingularConfigurationError) as info:
        controller.evaluate(0.0, x)
    message = str(info.value)
    assert "\n" not in message and "outputs losing rank: " in message
    assert message.split("outputs losing rank: ")[1].rstrip(")")


def test_bad_output_sets_and_chart_singularity_are_one_line():
    with pytest.raises(
        ParameterError,
        match=r"self_motion = \['left.wrist_3_joint'\]: "
        "expected 0 joints",
    ):
        ExtendedSystem3D(MECH, ("left.wrist_3_joint",))
    with pytest.raises(ParameterError, match="expected distinct joints"):
        ExtendedSystem3D(MECH, ("left.nothing",))
    # two Pandas: both self-motion outputs on the left arm (1 redundant degree of freedom
    # there, 1 left uncontrolled on the right) make Phi singular at every state
    pandas = cs.pair("panda", "panda")
    with pytest.raises(
        ParameterError,
        match=r"rank-deficient output set \(per arm, outputs "
        r"for redundant degrees of freedom: left: 2 for 1, "
        r"right: 0 for 1\)",
    ):
        ExtendedSystem3D(pandas, ("left.panda_joint6", "left.panda_joint7"))
    assert len(ExtendedSystem3D(pandas, ("left.panda_joint6", "right.panda_joint7")).channels) == 14
    half_turn = LineTurn3D(COM0, COM0, 1.0, (0.0, 0.0, 1.0), np.radians(170.0))
    with pytest.raises(ParameterError) as info:
        check_chart_path(half_turn, np.eye(3), 1.0)
    assert "\n" not in str(info.value) and "singular at 180 deg" in str(info.value)
    assert check_chart_path(half_turn, axis_rotation((0, 0, 1), np.radians(85.0)), 1.0) < 1.6
    with pytest.raises(ParameterError, match="turned 180 deg"):  # before any graph is built
        TrajectoryForceController3D(
            MECH, Hold3D(COM0), orientation_reference=axis_rotation((1.0, 0.0, 0.0), np.pi)
        )
