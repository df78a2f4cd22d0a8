"""The 3-D Pinocchio plant (simulation/pinocchio_plant3d) against the model and the
reduced plant: Pinocchio integrates its own tree with a free-flyer object, so agreement
checks the engine, the conventions (wrench ON the object, world axes; the object's pose
and twist) and the Lie-group integrator at once.

Tolerances (SI) and why:

* one step (Richardson's (2 D(h/2) - D(h)) of the rates' forward difference D over h =
  1e-5 s): remainder h^2 |a''| / 12; a'' ~ |a| / T^2 with T >= 3 ms the shortest time
  scale at these states (joint rates ~ 3 rad/s, accelerations ~ 500 rad/s^2) gives
  ~1e-6 |a|: tolerance 1e-6 max|a| (measured <= 5.1e-10); rounding eps |v| / h ~ 1e-10.
  The wrenches at the state: the issue's engine bound 1e-8 (measured 1.6e-10).
* closed loop and open loop against ReducedPlant3D: the same equations (test_closed3d:
  1e-8, measured 1e-11) integrated by RK4 with the same steps in different coordinates;
  each plant's global error is below 1e-9 relative here (the energy test), and the loop
  is contracting, so the runs differ by accumulated per-step differences: bounds 1e-9 m
  (pose), 1e-9 (chart), 1e-7 N / N m (wrenches, internal: 20 N scale, 1e-8 relative);
  measured 7e-15 m, 1e-15, 1.5e-12 N (closed loop), 2e-12 rad, 1.3e-9 N (open loop).
* energy, zero gravity, held torques: the constraint forces do no work, so Delta KE =
  tau . Delta theta (exact for constant tau); RK4's global error ~ C h^4: measured
  4.0e-10 J and 2.5e-11 J at h = 1e-3 and 5e-4 s over 50 ms (Delta KE 2.5 J). Tolerance
  1e-8 J (4e-9 relative) at the fine step, and the residual must shrink by more than 8 when h halves
  (order > 3; 16 expected; the Lie-group RK4 without its Jexp6^-1 correction gives 4).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")
pytest.importorskip("scipy")

import _closed3d_states as cs  # noqa: E402
from closedchain.errors import MissingDependencyError, ParameterError  # noqa: E402
from closedchain.model import urdf as u  # noqa: E402
from closedchain.model.dynamics3d import constrained_dynamics_3d  # noqa: E402
from closedchain.model.internal3d import internal_matrix_3d  # noqa: E402
from closedchain.model.mechanism3d import Mechanism3D  # noqa: E402
from closedchain.simulation.pinocchio_plant3d import PinocchioPlant3D  # noqa: E402
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d  # noqa: E402

MIXED = ("panda", "ur5", ("rigid", "point"))
LOOP_DURATION = 0.04  # s: 80 samples of the controller of tests/test_control3d.py


@pytest.fixture(scope="module")
def cases():
    """ur5 pair (rigid, rigid) and panda (rigid) + ur5 (point): mechanism, two states."""
    try:
        u.example_robot_urdf("panda")
    except MissingDependencyError as error:
        pytest.skip(str(error))
    out = {}
    for k, (left, right, kinds) in enumerate((("ur5", "ur5", ("rigid", "rigid")), MIXED)):
        mechanism = cs.pair(left, right, kinds)
        out[kinds[1]] = (
            mechanism,
            cs.states(mechanism, (cs.SEEDS[left], cs.SEEDS[right]), 2, np.random.default_rng(3 + k)),
        )
    return out


def _rates(observation):
    return np.concatenate([observation.theta_dot, observation.velocity, observation.angular_velocity])


@pytest.mark.parametrize("case", ["rigid", "point"])
def test_one_step_gives_the_models_accelerations(cases, case):
    """From a closed-chain state with rates, the plant's step (u = 0) changes the joint
    rates, the centre of mass's velocity and the angular velocity at the rates of
    constrained_dynamics_3d (Richardson over h, h/2); its wrenches are the model's."""
    mechanism, states = cases[case]
    plant = PinocchioPlant3D(mechanism)
    zero = np.zeros(mechanism.joint_count)
    h = 1e-5
    for state in states:
        model = constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau)
        expected = np.concatenate([model.q_ddot, model.object_acceleration])
        start = plant.observe(plant.reset(state.q, state.tau, q_dot=state.q_dot))
        np.testing.assert_allclose(start.wrenches, np.concatenate(model.wrenches), atol=1e-8)
        np.testing.assert_allclose(start.velocity, state.twist[:3], atol=1e-12)
        differences = []
        for period in (h, h / 2):
            data = plant.reset(state.q, state.tau, q_dot=state.q_dot)
            plant.step(data, zero, period)
            differences.append((_rates(plant.observe(data)) - _rates(start)) / period)
        measured = 2 * differences[1] - differences[0]
        assert np.abs(measured - expected).max() < 1e-6 * np.abs(expected).max()
        assert np.abs(expected).max() > 10.0  # not vacuous


@pytest.fixture(scope="module")
def loop_runs(cases):
    """The UR5 pair's closed loop of tests/test_control3d.py on both plants."""
    import test_control3d as tc
    from closedchain.control.controller3d import TrajectoryForceController3D
    from closedchain.control.reference import ConstantForce
    from closedchain.model.statics3d import static_torques_3d

    controller = TrajectoryForceController3D(
        tc.MECH, tc.TRAJECTORY, force_setpoint=ConstantForce(tuple(tc.SETPOINT))
    )
    tau0 = static_torques_3d(tc.MECH, tc.Q0, tc.SETPOINT + tc.DELTA)
    return [
        simulate_3d(plant, controller, q0=tc.Q0, tau0=tau0, duration=LOOP_DURATION, control_period=tc.H)
        for plant in (ReducedPlant3D(tc.MECH), PinocchioPlant3D(tc.MECH))
    ]


def test_closed_loop_agrees_with_the_reduced_plant(loop_runs):
    reduced, engine = loop_runs
    for key, bound in (
        ("com", 1e-9),
        ("chart", 1e-9),
        ("theta", 1e-9),
        ("internal", 1e-7),
        ("wrenches", 1e-7),
    ):
        assert np.abs(getattr(reduced, key) - getattr(engine, key)).max() < bound, key
    assert engine.closure_error.max() < 1e-9 and reduced.closure_error.max() < 1e-9
    # not vacuous: the run moves, and the internal wrench converges from its offset
    assert np.abs(engine.com[-1] - engine.com[0]).max() > 1e-3
    error = engine.internal - engine.internal_desired
    assert np.abs(error[0]).max() > 1.0 and np.abs(error[-1]).max() < 0.2 * np.abs(error[0]).max()


def test_open_loop_point_grasp_agrees_with_the_reduced_plant(cases):
    """Panda (rigid) + UR5 (point), 40 ms of a held random torque rate from a state with
    rates: every observation of the two plants agrees."""
    mechanism, states = cases["point"]
    state, n = states[0], mechanism.joint_count
    rate = np.random.default_rng(2).uniform(-100.0, 100.0, n)
    reduced, engine = ReducedPlant3D(mechanism), PinocchioPlant3D(mechanism)
    data_r = reduced.reset(state.q, state.tau)
    data_r.state[n:] = state.q_dot
    data_e = engine.reset(state.q, state.tau, q_dot=state.q_dot)
    for _ in range(40):
        reduced.step(data_r, rate, 1e-3)
        engine.step(data_e, rate, 1e-3)
    a, b = reduced.observe(data_r), engine.observe(data_e)
    for key, bound in (
        ("theta", 1e-9),
        ("com", 1e-9),
        ("rotation", 1e-9),
        ("torque", 1e-12),
        ("wrenches", 1e-7),
    ):
        assert np.abs(getattr(a, key) - getattr(b, key)).max() < bound, key
    internal = [internal_matrix_3d(mechanism, o.rotation) @ o.wrenches for o in (a, b)]
    assert np.abs(internal[0] - internal[1]).max() < 1e-7
    assert a.closure_error < 1e-9 and b.closure_error < 1e-9
    assert np.abs(b.theta - state.q).max() > 0.1  # it moved


def test_kinetic_energy_change_is_the_torques_work(cases):
    """Zero gravity, torques held (u = 0), no Baumgarte terms: Delta KE = tau . Delta theta;
    the residual is RK4's and shrinks by more than 8 when the step halves."""
    mechanism, states = cases["point"]
    free = Mechanism3D(mechanism.arms, mechanism.object, mechanism.grasps, gravity=(0.0, 0.0, 0.0))
    state, n = states[0], mechanism.joint_count
    residuals = []
    for substeps in (1, 2):
        plant = PinocchioPlant3D(free, substeps=substeps, stabilization=(0.0, 0.0))
        data = plant.reset(state.q, state.tau, q_dot=state.q_dot)
        energy, theta = plant.kinetic_energy(data), data.q[:n].copy()
        for _ in range(50):
            plant.step(data, np.zeros(n), 1e-3)
        work = state.tau @ (data.q[:n] - theta)
        assert abs(work) > 1.0  # not vacuous (J)
        residuals.append(plant.kinetic_energy(data) - energy - work)
    assert abs(residuals[1]) < 1e-8
    assert abs(residuals[0]) > 8.0 * abs(residuals[1])


def test_bad_input_is_one_line(cases):
    mechanism, states = cases["rigid"]
    with pytest.raises(ParameterError, match="model = str: expected a Mechanism3D"):
        PinocchioPlant3D("ur5")
    with pytest.raises(ParameterError, match=r"torque_limit = -1.0: expected a positive"):
        PinocchioPlant3D(mechanism, torque_limit=-1.0)
    plant = PinocchioPlant3D(mechanism)
    q = states[0].q.copy()
    q[3] += 0.1
    with pytest.raises(ParameterError) as info:
        plant.reset(q, np.zeros(12))
    assert "\n" not in str(info.value) and "expected joints that close the chain" in str(info.value)
    with pytest.raises(ParameterError, match="period"):
        plant.step(plant.reset(states[0].q, np.zeros(12)), np.zeros(12), 0.0)
