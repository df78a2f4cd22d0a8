"""The MuJoCo plant of 3-D chains (:mod:`closedchain.simulation.mujoco3d`) against the
URDF files, the model (``constrained_dynamics_3d``), Pinocchio (``constraintDynamics``)
and the reduced plant in closed loop.

Tolerances, and why:

* inertias, masses, centres of mass: 1e-12 (both sides read the same decimal numbers;
  MuJoCo diagonalizes each full inertia and turns it back here: measured 4e-15 on
  0.7 kg m^2); mass matrix 1e-10, bias 1e-9 N m (measured 2e-15 and 2e-14: same tree,
  two exact algorithms); frames 1e-9 (measured 1e-15).
* Engine dynamics: MuJoCo's equalities are soft. At a fresh state (residual r = 0, its
  rate J v = 0) the constraint delivers ``(A + R)^-1 A`` of the rigid force (R = (1 - d) /
  d diagApprox, d = 0.9999): measured 0.2 N of 24 N (1 %) on the UR5 pair, because R of
  the weld's rotation rows (2e-2) is not small against the smallest eigenvalue of
  A = J M^-1 J^T (0.08); MuJoCo's reference acceleration carries the velocity-product
  term (moving and resting states show the same deficit). It is taken up by the
  residual's spring within a few time constants (5e-4 s, critically damped: the transient
  decays as (1 + t/tc) exp(-t/tc), 5e-4 of it after 10 tc), after which r ~ R f / k ~
  1e-7 and the engine is the rigid model to the lag of that spring. So
  the engines are compared at MuJoCo's own state 10 time constants (5 ms, held torques)
  after a closed-chain state of tests/_closed3d_states.py: accelerations and wrenches
  within 1e-4 of their largest magnitude (measured at most 1.4e-5); the fresh state is
  shown to miss that bound (the test sees the softness).
* Closed loop (UR5 pair, the controller of tests/test_control3d.py on the model, 1 ms
  samples for 60 ms): the plants' centre of mass within 1e-7 m and rotation 1e-7
  (measured 1.6e-9 and 3.4e-9: the soft-constraint force error integrated twice); internal
  wrench within 2e-2 N at t = 0 (the fresh-state deficit above: measured 1.1e-2 N, the
  squeeze rows) and within 5e-4 N from 5 samples on (measured 3.3e-5 N of 20 N); MuJoCo's
  closure below 1 um (measured 1.3e-8 m).
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pin = pytest.importorskip("pinocchio")

import _closed3d_states as cs  # noqa: E402
from closedchain.errors import ClosedChainError, MissingDependencyError  # noqa: E402
from closedchain.model import urdf as u  # noqa: E402
from closedchain.model._urdf_parse import _read_inertial  # noqa: E402
from closedchain.model.closure3d import object_state_3d  # noqa: E402
from closedchain.model.dynamics3d import constrained_dynamics_3d  # noqa: E402
from closedchain.simulation import pinocchio3d as p3  # noqa: E402
from closedchain.simulation.mujoco3d import MujocoPlant3D  # noqa: E402

SETTLE = 5e-3  # s: 10 time constants of the default solref (5 timestep, 1)
ENGINE_RTOL = 1e-4


@pytest.fixture(scope="module", autouse=True)
def _robots():
    try:
        u.example_robot_urdf("panda")
    except MissingDependencyError as error:
        pytest.skip(str(error))


def _body(m, name):
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)


def _subtree_links(path, base):
    """The links of the URDF at ``path`` from ``base`` down (their XML elements)."""
    root = ElementTree.parse(path).getroot()
    links = {link.get("name"): link for link in root.findall("link")}
    children = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint.find("child").get("link"))
    out, stack = [], [base]
    while stack:
        name = stack.pop()
        out.append(links[name])
        stack += children.get(name, [])
    return out


def test_bodies_carry_the_urdf_inertias_and_the_dynamics_match():
    """Every arm body: mass, com, inertia tensor (link frame) as the URDF's <inertial>
    (the project's reader); moving mass per arm = UrdfArm.mass; total = the URDF subtrees
    plus the object; the object's inertial = the RigidBody's. The Panda's fingers are
    locked open (0.035 and 0.01 m: slides; unequal, so a sign error cannot hide in the
    symmetry) and the UR5's wrist 3 at 0.7 rad (a hinge on the chain): M, h and the tip
    pose of each arm equal the model's (its own parser folds them, independently of
    MuJoCo's spec); the opening changes M by more than the bound."""
    base = cs.pair("panda", "ur5", ("rigid", "point"))
    panda = dataclasses.replace(
        base.arms[0], locked=(("panda_finger_joint1", 0.035), ("panda_finger_joint2", 0.01))
    )
    ur5 = dataclasses.replace(base.arms[1], locked=(("wrist_3_joint", 0.7),))  # a hinge
    mechanism = dataclasses.replace(base, arms=(panda, ur5))
    plant = MujocoPlant3D(mechanism)
    m = plant.mj_model
    total = mechanism.object.mass
    for arm in mechanism.arms:
        for link in _subtree_links(arm.urdf, arm.base_link):
            body = _body(m, f"{arm.name}.{link.get('name')}")
            assert body > 0, link.get("name")
            inertial = _read_inertial(link, Path(arm.urdf))
            mass, com, tensor = inertial if inertial else (0.0, np.zeros(3), np.zeros((3, 3)))
            rotation = np.zeros(9)
            mujoco.mju_quat2Mat(rotation, m.body_iquat[body])
            rotation = rotation.reshape(3, 3)
            assert abs(m.body_mass[body] - mass) <= 1e-12
            if mass > 0:
                assert np.abs(m.body_ipos[body] - com).max() <= 1e-12
            inertia = rotation @ np.diag(m.body_inertia[body]) @ rotation.T
            assert np.abs(inertia - tensor).max() <= 1e-12
            total += mass
        first = m.jnt_bodyid[
            mujoco.mj_name2id(
                m, mujoco.mjtObj.mjOBJ_JOINT, mechanism.joint_names[mechanism.joint_slice(arm.name).start]
            )
        ]
        assert abs(m.body_subtreemass[first] - arm.mass) <= 1e-12
    assert abs(m.body_subtreemass[0] - total) <= 1e-12
    obj = _body(m, "object")
    body = mechanism.object
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, m.body_iquat[obj])
    rotation = rotation.reshape(3, 3)
    assert abs(m.body_mass[obj] - body.mass) <= 1e-12
    assert np.abs(m.body_ipos[obj] - body.com).max() <= 1e-12
    assert (
        np.abs(rotation @ np.diag(m.body_inertia[obj]) @ rotation.T - np.array(body.inertia)).max() <= 1e-12
    )
    # dynamics and tip frames of the arms, locked joints folded
    rng = np.random.default_rng(5)
    data = mujoco.MjData(m)
    q, q_dot = rng.uniform(-1.5, 1.5, 12), rng.uniform(-1, 1, 12)
    qpos, dof = plant.qpos_addresses[0], plant.dof_addresses[0]
    data.qpos[qpos], data.qvel[dof] = q, q_dot
    mujoco.mj_forward(m, data)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, full)
    for arm in mechanism.arms:
        sl = mechanism.joint_slice(arm.name)
        ours = u.mass_matrix(arm, q[sl])
        assert np.abs(full[np.ix_(dof[sl], dof[sl])] - ours).max() <= 1e-10
        bias = u.bias_forces(arm, q[sl], q_dot[sl], gravity=mechanism.gravity)
        assert np.abs(data.qfrc_bias[dof[sl]] - bias).max() <= 1e-9
        pose = u.tip_pose(arm, q[sl])
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{arm.name}.tip")
        assert np.abs(data.site_xpos[site] - pose.position).max() <= 1e-9
        assert np.abs(data.site_xmat[site].reshape(3, 3) - pose.rotation).max() <= 1e-9
    shut = dataclasses.replace(panda, locked=(("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)))
    assert np.abs(u.mass_matrix(shut, q[:7]) - u.mass_matrix(panda, q[:7])).max() > 1e-6


def test_quaternions_xyzw_land_where_the_model_says():
    """A base orientation (x, y, z, w) with every entry non-zero: MuJoCo's tip sites are
    at urdf.tip_pose; the object, placed by reset from the chart, is at object_state_3d's
    pose with its grasp sites on the tips (closure). Read as (w, x, y, z) the same four
    numbers are another rotation, so a swapped order would fail."""
    quaternion = np.array([0.3, -0.5, 0.2, 0.7])
    quaternion /= np.linalg.norm(quaternion)
    base = cs.pair("ur5", "ur5")
    turned = dataclasses.replace(
        base.arms[0], base_orientation=tuple(quaternion), base_position=(0.1, -0.4, 0.2)
    )
    mechanism = dataclasses.replace(base, arms=(turned, base.arms[1]))
    plant = MujocoPlant3D(mechanism)
    m, data = plant.mj_model, mujoco.MjData(plant.mj_model)
    q = np.random.default_rng(2).uniform(-2.0, 2.0, 12)
    data.qpos[plant.qpos_addresses[0]] = q
    mujoco.mj_kinematics(m, data)
    for arm in mechanism.arms:
        pose = u.tip_pose(arm, q[mechanism.joint_slice(arm.name)])
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{arm.name}.tip")
        assert np.abs(data.site_xpos[site] - pose.position).max() < 1e-9
        assert np.abs(data.site_xmat[site].reshape(3, 3) - pose.rotation).max() < 1e-9
    swapped = u.quaternion_matrix(np.roll(quaternion, -1))
    assert np.abs(swapped - u.quaternion_matrix(quaternion)).max() > 0.1
    # the object and its grasp frames at a closed state (grasp orientations (x, y, z, w))
    pair = cs.pair("ur5", "ur5")
    state = cs.states(pair, (cs.SEEDS["ur5"],) * 2, 1, np.random.default_rng(4))[0]
    plant = MujocoPlant3D(pair)
    seen = plant.observe(plant.reset(state.q, state.tau, q_dot=state.q_dot))
    chart = object_state_3d(pair, state.q, state.q_dot)
    assert np.abs(seen.rotation - state.rotation).max() < 1e-9
    assert np.abs(seen.com - chart.com).max() < 1e-9
    assert np.abs(seen.velocity - chart.velocity).max() < 1e-9
    assert np.abs(seen.angular_velocity - state.twist[3:]).max() < 1e-9
    assert seen.closure_error < 1e-9
    assert np.abs(seen.rotation - np.eye(3)).max() > 0.01  # a turned object


CASES = {
    "ur5_pair": ("ur5", "ur5", ("rigid", "rigid")),
    "panda_rigid_ur5_point": ("panda", "ur5", ("rigid", "point")),
}


@pytest.mark.parametrize("case", CASES)
def test_engine_dynamics_agree_with_the_model_and_pinocchio(case):
    """Accelerations (joints, object) and grasp wrenches (on the object, world axes at the
    grasp point) of MuJoCo 10 time constants after a closed-chain state, against
    constrained_dynamics_3d and Pinocchio's constraintDynamics at MuJoCo's own state
    (module docstring: 1e-4 of the largest magnitude)."""
    left, right, kinds = CASES[case]
    mechanism = cs.pair(left, right, kinds)
    plant = MujocoPlant3D(mechanism)
    robot = p3.pinocchio_model_3d(mechanism)
    constraints = p3.grasp_constraints_3d(robot, mechanism)
    states = cs.states(mechanism, (cs.SEEDS[left], cs.SEEDS[right]), 2, np.random.default_rng(21))
    n = mechanism.joint_count
    for state in states:
        data = plant.reset(state.q, state.tau, q_dot=state.q_dot)
        fresh = plant.observe(data).wrenches
        plant.step(data, np.zeros(n), SETTLE)
        seen = plant.observe(data)
        q_ddot, acceleration = plant.accelerations(data)
        for reference in (
            constrained_dynamics_3d(mechanism, seen.theta, seen.theta_dot, seen.torque),
            p3.constraint_dynamics_3d(mechanism, robot, constraints, seen.theta, seen.theta_dot, seen.torque),
        ):
            wrenches = np.concatenate(reference.wrenches)
            scale = np.abs(wrenches).max()
            assert np.abs(q_ddot - reference.q_ddot).max() <= ENGINE_RTOL * np.abs(reference.q_ddot).max()
            assert (
                np.abs(acceleration - reference.object_acceleration).max()
                <= ENGINE_RTOL * np.abs(reference.object_acceleration).max()
            )
            assert np.abs(seen.wrenches - wrenches).max() <= ENGINE_RTOL * scale
        start = np.concatenate(constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau).wrenches)
        assert np.abs(fresh - start).max() > ENGINE_RTOL * np.abs(start).max()  # soft
        assert seen.closure_error < 1e-6
        assert np.abs(q_ddot).max() > 1.0  # not at rest


def test_closed_loop_agrees_with_the_reduced_plant():
    """The UR5 pair's controller (on the model) closing the loop around MujocoPlant3D
    through simulate_3d, against the same run on ReducedPlant3D (module docstring)."""
    from closedchain.control.controller3d import TrajectoryForceController3D
    from closedchain.control.reference import ConstantForce
    from closedchain.model.assembly3d import assemble_3d
    from closedchain.model.internal3d import internal_matrix_3d
    from closedchain.model.statics3d import static_torques_3d
    from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d
    from closedchain.trajectories3d import LineTurn3D

    mechanism = cs.pair("ur5", "ur5")
    q0 = assemble_3d(mechanism, cs.NOMINAL, np.eye(3), [cs.SEEDS["ur5"]] * 2)
    com = np.asarray(object_state_3d(mechanism, q0).com)
    setpoint = np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # squeeze 20 N
    delta = np.array([5.0, 0.5, -0.5, 0.3, -0.3, 0.4])  # start off it
    path = LineTurn3D(com + [0.005, -0.005, 0.005], com + [0.03, 0.0, 0.03], 0.5, (0.0, 0.0, 1.0), 0.1)
    controller = TrajectoryForceController3D(mechanism, path, force_setpoint=ConstantForce(tuple(setpoint)))
    tau0 = static_torques_3d(mechanism, q0, setpoint + delta)
    runs = [
        simulate_3d(plant, controller, q0=q0, tau0=tau0, duration=0.06, control_period=1e-3)
        for plant in (ReducedPlant3D(mechanism), MujocoPlant3D(mechanism))
    ]
    reduced, engine = runs
    assert np.abs(reduced.com - reduced.com_desired).max() > 4e-3  # a real transient
    assert np.abs(engine.com - reduced.com).max() < 1e-7
    assert np.abs(engine.rotation - reduced.rotation).max() < 1e-7
    internal = np.abs(engine.internal - reduced.internal).max(axis=1)
    assert internal[0] < 2e-2 and internal[5:].max() < 5e-4
    assert engine.closure_error.max() < 1e-6
    # the internal coordinates are E w of the plant's own wrenches, and they settle
    np.testing.assert_allclose(
        engine.internal[-1],
        internal_matrix_3d(mechanism, engine.rotation[-1]) @ engine.wrenches[-1],
        atol=1e-12,
    )
    assert np.abs(engine.internal[-1] - setpoint).max() < 0.05 * np.abs(delta).max()


def test_the_torque_state_saturates_as_in_the_reduced_plant():
    """Per-joint limits: after one period of a held rate u the torque state is
    clip(tau0 + u T, -limit, limit) (exact for a ramp that crosses the limit once), and
    the torque MuJoCo applied last (the midpoint of the last step) is within the limit."""
    mechanism = cs.pair("ur5", "ur5")
    from closedchain.model.assembly3d import assemble_3d

    q0 = assemble_3d(mechanism, cs.NOMINAL, np.eye(3), [cs.SEEDS["ur5"]] * 2)
    limit = np.linspace(5.0, 16.0, 12)
    plant = MujocoPlant3D(mechanism, torque_limit=tuple(limit))
    tau0 = 0.5 * limit * np.where(np.arange(12) % 2, 1.0, -1.0)
    u = 5e3 * np.where(np.arange(12) % 3, 1.0, -1.0)  # N m/s: 5 N m per ms
    data = plant.reset(q0, tau0)
    plant.step(data, u, 1e-3)
    np.testing.assert_allclose(data.tau, np.clip(tau0 + u * 1e-3, -limit, limit), atol=1e-12)
    assert np.any(np.abs(data.tau) == limit) and np.any(np.abs(data.tau) < limit)
    applied = data.mjdata.ctrl[:12]
    assert np.all(np.abs(applied) <= limit)


@pytest.mark.parametrize(
    "build,pattern",
    [
        (lambda m: MujocoPlant3D("two arms"), r"model = str: expected a Mechanism3D"),
        (
            lambda m: MujocoPlant3D(m, solref=(1e-5, 1.0)),
            r"solref = \(1e-05, 1.0\): expected "
            r"\(timeconst s, dampratio\)",
        ),
        (lambda m: MujocoPlant3D(m, solref=(0.01,)), r"solref = \(0.01,\): expected 2"),
        (lambda m: MujocoPlant3D(m, solimp=(0.9, 1.5, 0.001, 0.5, 2)), r"solimp = .*dmin, dmax"),
        (lambda m: MujocoPlant3D(m, integrator="leapfrog"), r"integrator = 'leapfrog': expected"),
        (
            lambda m: MujocoPlant3D(m, torque_limit=-1.0),
            r"torque_limit = -1.0: expected a "
            r"positive number",
        ),
        (lambda m: MujocoPlant3D(m, timestep=0.0), r"timestep = 0.0: expected a positive"),
        (
            lambda m: MujocoPlant3D(m).reset(np.zeros(12), np.zeros(12)),
            r"reset: q does not close the chain \(largest grasp mismatch",
        ),
        (lambda m: MujocoPlant3D(m).reset(np.zeros(11), np.zeros(12)), r"q: expected shape \(12,\)"),
    ],
)
def test_bad_input_is_one_line(build, pattern):
    mechanism = cs.pair("ur5", "ur5")
    with pytest.raises(ClosedChainError, match=pattern) as info:
        build(mechanism)
    assert "\n" not in str(info.value)
