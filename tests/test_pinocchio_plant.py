"""The Pinocchio plant of any planar chain: its model, its start, the sign and frame of its
contact forces, its dynamics against the reduced model and against MuJoCo, the quaternion
conventions of the two engines, and the paper's loop.

Pinocchio closes every grasp with a RIGID constraint (proximal algorithm, converged to
1e-10 N) and integrates by RK4 at 0.25 ms with a Baumgarte correction, so it follows the
reduced plant of the same mechanism (link masses included) to RK4's truncation error; the
MuJoCo comparisons carry MuJoCo's soft constraint (see test_mujoco_plant.py).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from _mechanisms import CASES  # noqa: E402
from _engine_cases import LIMIT, run, start_at, torque_rate, wrap  # noqa: E402

from closedchain import FiveBar, Line, ReducedPlant, TrajectoryForceController, simulate  # noqa: E402
from closedchain.errors import ParameterError  # noqa: E402
from closedchain.model.closure import Chart  # noqa: E402
from closedchain.model.dynamics import constrained_dynamics  # noqa: E402
from closedchain.model.internal import grasp_matrix  # noqa: E402
from closedchain.model.mechanism import GraspKind, RigidObject  # noqa: E402
from closedchain.model.planar import ArmState, object_terms  # noqa: E402
from closedchain.simulation._engine_common import quaternion_z  # noqa: E402
from closedchain.simulation.pinocchio_plant import (  # noqa: E402
    PinocchioPlant,
    mechanism_pinocchio_model,
)
from closedchain.simulation.plant import saturated_torque  # noqa: E402
from closedchain.simulation.plants import make_plant  # noqa: E402


@functools.lru_cache(maxsize=None)
def plant_of(name: str, kind: str = "pinocchio"):
    if kind == "mujoco":
        from closedchain.simulation.mujoco_plant import MujocoPlant

        return MujocoPlant(CASES[name][0](), torque_limit=LIMIT)
    return PinocchioPlant(CASES[name][0](), torque_limit=LIMIT)


def start(name: str):
    """:func:`_engine_cases.start_at` on this file's plant of the case."""
    return start_at(plant_of(name).model, name)


@functools.lru_cache(maxsize=None)
def open_loop(name: str, kind: str):
    """Observations of the case's 100 ms open-loop run on ``kind``."""
    mech, q, pose, tau = start(name)
    plant = ReducedPlant(mech, torque_limit=LIMIT, substeps=10) if kind == "reduced" else plant_of(name, kind)
    return run(plant, q, pose, tau, torque_rate(name, mech))


def worst(a, b, get, wrapped=False) -> float:
    return max(
        float(np.max(np.abs(wrap(get(x) - get(y)) if wrapped else get(x) - get(y)))) for x, y in zip(a, b)
    )


def moving_states(name, count=3, seed=3):
    """(q, q_dot, pose, pose_dot, tau) consistent moving states at the case's start."""
    mech, q, pose, _ = start(name)
    chart, rng = Chart(mech), np.random.default_rng(seed)
    for _ in range(count):
        q_dot, pose_dot = (
            np.array(v, dtype=float) for v in chart.rates(q, pose, rng.standard_normal(chart.size))
        )
        yield q, q_dot, pose, pose_dot, 5.0 * rng.standard_normal(mech.joint_count)


# ----------------------------------------------------------------------------- model
@pytest.mark.parametrize("name", list(CASES))
def test_model_layout_and_masses(name):
    """Joints arm.k in the model's order, then the object's (x, y[, angle]); q = v = (q,
    pose) in size; frames for every tip and grasp point; the bodies carry exactly the plant
    mechanism's masses; gravity along -y."""
    plant = plant_of(name)
    mech, robot = plant.model, plant.pinocchio_model
    size = mech.object.pose_size
    names = list(mech.joint_names) + ["object.x", "object.y", "object.angle"][:size]
    assert [robot.names[i] for i in range(1, robot.njoints)] == names
    assert robot.nq == robot.nv == mech.joint_count + size
    assert list(robot.idx_qs[1:]) == list(range(robot.nq))
    for grasp in mech.grasps:
        assert robot.existFrame(f"{grasp.arm}.tip") and robot.existFrame(f"object@{grasp.arm}")
    links = sum(link.mass for arm in mech.arms for link in arm.links)
    assert sum(i.mass for i in robot.inertias) == pytest.approx(links + mech.object.mass, rel=1e-14)
    np.testing.assert_array_equal(robot.gravity.linear, [0.0, -mech.gravity, 0.0])
    kinds = [
        pin.ContactType.CONTACT_6D if g.kind is GraspKind.RIGID else pin.ContactType.CONTACT_3D
        for g in mech.grasps
    ]
    assert [c.type for c in plant.constraint_models] == kinds


@pytest.mark.parametrize("name", list(CASES))
def test_reset_is_the_given_configuration_at_rest(name):
    """q = (q, pose) exactly, v = 0; Pinocchio's tip frames are the model's forward
    kinematics (rounding of lengths <= 1 m: 1e-12 m), so the closure holds to rounding."""
    plant = plant_of(name)
    mech, q, pose, tau = start(name)
    data = plant.reset(q, pose, tau)
    np.testing.assert_array_equal(data.q, np.r_[q, pose])
    assert not np.any(data.v)
    seen = plant.observe(data)
    np.testing.assert_array_equal(seen.theta, q)
    np.testing.assert_array_equal(seen.pose, pose)
    assert seen.closure_error < 1e-12
    robot = plant.pinocchio_model
    check = robot.createData()
    pin.framesForwardKinematics(robot, check, data.q)
    for arm in mech.arms:
        st = ArmState(arm, q[mech.joint_slice(arm.name)])
        frame = check.oMf[robot.getFrameId(f"{arm.name}.tip")]
        np.testing.assert_allclose(frame.translation, [*st.tip, 0.0], atol=1e-12)
        rotation = frame.rotation
        assert math.atan2(rotation[1, 0], rotation[0, 0]) == pytest.approx(
            float(wrap(st.tip_angle)), abs=1e-12
        )


def test_reset_rejects_an_open_configuration_and_a_missing_pinocchio(monkeypatch):
    mech, q, pose, tau = start("three_finger_disc")
    with pytest.raises(ParameterError, match="does not close the chain"):
        plant_of("three_finger_disc").reset(q, pose + 1e-4, tau)
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # `import pinocchio` fails
    with pytest.raises(
        ImportError,
        match=r"Pinocchio is not installed: pip install "
        r"'closedchain\[pinocchio\]'",
    ):
        PinocchioPlant(FiveBar())
    with pytest.raises(ImportError, match="Pinocchio is not installed"):
        make_plant("pinocchio", FiveBar())


# -------------------------------------------------------------- contact forces
@pytest.mark.parametrize("name", list(CASES))
def test_contact_forces_are_the_arms_wrenches_on_the_object(name):
    """Sign and frame of the readout, by Pinocchio's own equations of motion:
    M a + nle - tau = sum_c (J_obj,c - J_tip,c)^T f_c with J the LOCAL_WORLD_ALIGNED 6-D
    frame Jacobians of the grasp frame (object) and the tip frame, f_c the stacked contact
    force (3-D pin: linear; 6-D rigid: linear and angular): f_c acts ON THE OBJECT at the
    grasp point, world axes, and -f_c on the tip. And through the model's grasp matrix:
    sum_i G_i w_i = M_o x_o'' + h_o. Moving states, arbitrary torques; rounding and the
    proximal tolerance (1e-10 N) on terms <= ~100: 1e-8."""
    plant = plant_of(name)
    mech, robot = plant.model, plant.pinocchio_model
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    n = mech.joint_count
    for q, q_dot, pose, pose_dot, tau in moving_states(name):
        data = plant.reset(q, pose, tau)
        data.v = np.r_[q_dot, pose_dot]
        seen = plant.observe(data)
        a = np.concatenate(plant.accelerations(data))
        check = robot.createData()
        mass_matrix = pin.crba(robot, check, data.q)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        residual = mass_matrix @ a + pin.nonLinearEffects(robot, check, data.q, data.v)
        residual -= np.r_[tau, np.zeros(robot.nv - n)]
        pin.computeJointJacobians(robot, check, data.q)
        pin.updateFramePlacements(robot, check)
        for grasp, constraint in zip(mech.grasps, data.constraint_datas):
            rows = slice(0, 6) if grasp.kind is GraspKind.RIGID else slice(0, 3)
            force = constraint.contact_force.vector[rows]
            j_obj = pin.getFrameJacobian(robot, check, robot.getFrameId(f"object@{grasp.arm}"), lwa)
            j_tip = pin.getFrameJacobian(robot, check, robot.getFrameId(f"{grasp.arm}.tip"), lwa)
            residual -= (j_obj[rows] - j_tip[rows]).T @ force
        np.testing.assert_allclose(residual, 0.0, atol=1e-8)
        m_o, h_o = object_terms(mech.object, pose, pose_dot, mech.gravity)
        newton = np.asarray(m_o) @ a[n:] + np.asarray(h_o)
        np.testing.assert_allclose(
            np.asarray(grasp_matrix(mech, pose)) @ seen.wrenches,
            newton,
            atol=1e-8 * (1 + np.abs(newton).max()),
        )


@pytest.mark.parametrize("name", list(CASES))
def test_static_hold(name):
    """At the static torques the wrenches are the model's constrained_dynamics wrenches
    (1e-10 of the largest: the proximal tolerance and rounding, measured <= 2.6e-13) and
    the accelerations vanish (< 1e-9 g / shortest link; measured <= 3.2e-12 of it); after
    20 ms at u = 0 nothing has moved by more than 1e-12 (m, rad)."""
    plant = plant_of(name)
    mech, q, pose, tau = start(name)
    _, expected = constrained_dynamics(mech, q, np.zeros_like(q), tau)
    expected = np.concatenate(expected)
    shortest = min(link.length for arm in mech.arms for link in arm.links)
    data = plant.reset(q, pose, tau)
    assert np.abs(plant.observe(data).wrenches - expected).max() < 1e-10 * np.abs(expected).max()
    for accel in plant.accelerations(data):
        assert np.abs(accel).max() < 1e-9 * mech.gravity / shortest
    for _ in range(20):
        plant.step(data, np.zeros_like(tau), 1e-3)
    assert np.abs(data.q - np.r_[q, pose]).max() < 1e-12


@pytest.mark.parametrize("name", list(CASES))
def test_open_loop_matches_the_reduced_plant(name):
    """100 ms of a fixed torque rate from rest (the runs of test_mujoco_plant.py): Pinocchio
    (RK4 0.25 ms, rigid constraints) follows the reduced plant (RK4 0.1 ms) to the RK4
    truncation error. Measured: wrenches <= 8e-9 of the largest (the redundant box at
    6 rad/s; <= 3.1e-10 elsewhere), pose <= 9e-13 m, joints <= 9e-12 rad, closure
    <= 4.3e-12 m (Baumgarte). Tolerances: 1e-7 relative, 1e-10 m, 1e-9 rad, 1e-10 m:
    between 12x and 100x the measured, still 6 orders below the motion."""
    engine, reduced = open_loop(name, "pinocchio"), open_loop(name, "reduced")
    scale = max(np.abs(o.wrenches).max() for o in reduced)
    assert worst(engine, reduced, lambda o: o.wrenches) < 1e-7 * scale
    assert worst(engine, reduced, lambda o: o.pose) < 1e-10
    assert worst(engine, reduced, lambda o: o.theta, wrapped=True) < 1e-9
    assert max(o.closure_error for o in engine) < 1e-10
    assert max(np.abs(o.pose - reduced[0].pose).max() for o in reduced) > 5e-4


@pytest.mark.parametrize("name", list(CASES))
def test_mujoco_and_pinocchio_agree(name):
    """The two engines report the same wrenches (same sign, same frame, moment about the
    grasp point): on the open-loop runs after 5 ms within 1e-4 of the largest (MuJoCo's
    soft constraint, test_mujoco_plant.py; measured <= 2.7e-5), and at rest after 10 ms
    within 1e-6 (measured <= 1.1e-7)."""
    pytest.importorskip("mujoco")
    engine, reference = open_loop(name, "mujoco"), open_loop(name, "pinocchio")
    scale = max(np.abs(o.wrenches).max() for o in reference)
    assert worst(engine[5:], reference[5:], lambda o: o.wrenches) < 1e-4 * scale
    mech, q, pose, tau = start(name)
    held = []
    for kind in ("mujoco", "pinocchio"):
        plant = plant_of(name, kind)
        data = plant.reset(q, pose, tau)
        for _ in range(10):
            plant.step(data, np.zeros_like(tau), 1e-3)
        held.append(plant.observe(data).wrenches)
    assert np.abs(held[0] - held[1]).max() < 1e-6 * np.abs(held[1]).max()


def _rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_quaternion_order_mujoco_wxyz_pinocchio_xyzw():
    """A body turned by 0.7 rad about z through the quaternion the MJCF writer uses: MuJoCo
    reads it (w, x, y, z) and reports that rotation; Pinocchio's XYZQUAT and coefficient
    vectors are (x, y, z, w): the reordered quaternion gives the same matrix, the one
    passed unchanged another rotation. And in the plants: the box's right grasp frame
    (grasp angle pi, object turned 0.1 rad) is the same rotation in both engines."""
    mujoco = pytest.importorskip("mujoco")
    angle = 0.7
    w, x, y, z = quaternion_z(angle)
    m = mujoco.MjModel.from_xml_string(
        f'<mujoco><worldbody><body name="b" quat="{w!r} {x!r} {y!r} {z!r}">'
        '<geom type="sphere" size="0.1"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.xquat[1], [w, x, y, z], atol=1e-15)
    np.testing.assert_allclose(d.xmat[1].reshape(3, 3), _rz(angle), atol=1e-15)
    wxyz = d.xquat[1]
    xyzw = np.r_[wxyz[1:], wxyz[0]]
    np.testing.assert_allclose(pin.XYZQUATToSE3(np.r_[0.0, 0.0, 0.0, xyzw]).rotation, _rz(angle), atol=1e-15)
    np.testing.assert_allclose(pin.Quaternion(*wxyz).toRotationMatrix(), _rz(angle), atol=1e-15)
    np.testing.assert_allclose(pin.Quaternion(wxyz).coeffs(), wxyz)  # a vector is (x,y,z,w)
    wrong = pin.XYZQUATToSE3(np.r_[0.0, 0.0, 0.0, wxyz]).rotation
    assert np.abs(wrong - _rz(angle)).max() > 0.5

    mech, q, pose, tau = start("dual_arm_box")
    assert pose[2] == pytest.approx(0.1)
    mj_plant, pin_plant = plant_of("dual_arm_box", "mujoco"), plant_of("dual_arm_box")
    mj_data = mj_plant.reset(q, pose, tau)
    robot = pin_plant.pinocchio_model
    check = robot.createData()
    pin.framesForwardKinematics(robot, check, pin_plant.reset(q, pose, tau).q)
    for grasp in mech.grasps:
        expected = _rz(pose[2] + grasp.angle)
        site = mj_plant.mj_model.site(f"object@{grasp.arm}").id
        np.testing.assert_allclose(mj_data.mjdata.site_xmat[site].reshape(3, 3), expected, atol=1e-12)
        np.testing.assert_allclose(
            check.oMf[robot.getFrameId(f"object@{grasp.arm}")].rotation, expected, atol=1e-12
        )
    assert mech.grasps[1].angle == pytest.approx(math.pi)


def test_step_integrates_and_saturates_the_torque_state():
    """The torque state is the saturating integrator exactly; a period that is not a
    multiple of the timestep is split into equal steps (0.6 ms: three of 0.2 ms)."""
    mech, q, pose, tau = start("biped_stance")
    plant = PinocchioPlant(mech, torque_limit=80.0)
    data = plant.reset(q, pose, tau)
    u = np.array([1e6, -1e6, 0.0, 2e3, -2e3, 0.0])
    plant.step(data, u, 6e-4)
    np.testing.assert_array_equal(data.tau, saturated_torque(tau, u, 6e-4, 80.0))
    assert data.tau[0] == 80.0 and data.tau[1] == -80.0
    assert plant.observe(data).closure_error < 1e-10


def test_mechanism_pinocchio_model_gives_massless_links_the_floor():
    robot = mechanism_pinocchio_model(FiveBar(), link_mass=2e-3)
    assert [robot.inertias[i].mass for i in range(1, 5)] == [2e-3] * 4
    assert robot.inertias[6].mass == 10.0  # object on object.y
    assert isinstance(CASES["three_finger_disc"][0]().object, RigidObject)


# ------------------------------------------------------------------------ closed loop
@functools.lru_cache(maxsize=None)
def paper_line(kind: str, link_mass: float = 1e-3):
    plant = make_plant(kind, FiveBar(), torque_limit=150.0, link_mass=link_mass)
    controller = TrajectoryForceController(FiveBar(), Line((0.1, 0.1), (0.9, 0.1), 1.0))
    return simulate(plant, controller, initial_position=(0.05, 0.05), duration=0.2, control_period=1e-3)


def test_closed_loop_follows_the_reduced_plant():
    """The paper's controller (massless links) on Pinocchio (1 g links): after 0.1 s within
    2e-4 m and 0.1 N of F_I of the reduced plant (measured 7e-5 m, 0.047 N: the links'
    unmodelled mass), ten times closer at 0.1 g (measured 10.0x; 8x-12x allowed: the rigid
    closure adds nothing), closure < 1e-10 m (measured 5e-12 m). MuJoCo, when installed,
    runs the same loop within 1e-5 m and 1e-3 N of Pinocchio (its soft closure; measured
    6.3e-7 m, 2.7e-6 N)."""
    engine, reduced = paper_line("pinocchio"), paper_line("reduced")
    assert engine.success, engine.message
    late = engine.time >= 0.1

    def gaps(run_, other):
        return (
            np.linalg.norm(run_.position - other.position, axis=1)[late].max(),
            np.linalg.norm(run_.interaction_force - other.interaction_force, axis=1)[late].max(),
        )

    heavy, light = gaps(engine, reduced), gaps(paper_line("pinocchio", 1e-4), reduced)
    assert heavy[0] < 2e-4 and heavy[1] < 0.1
    ratio = np.array(heavy) / np.array(light)
    assert np.all((ratio > 8.0) & (ratio < 12.0)), ratio
    assert engine.closure_error.max() < 1e-10
    if importlib.util.find_spec("mujoco") is not None:
        position, force = gaps(paper_line("mujoco"), engine)
        assert position < 1e-5 and force < 1e-3
