"""Serial arms from URDF (closedchain.model.urdf): the parsed chain's dynamics against
Pinocchio on the same file (Panda with locked fingers, UR5, a small chain with prismatic
and oblique joints), adam-robotics as a second independent implementation, analytic
identities (symmetry and definiteness of M, q_dot^T (M_dot - 2 C) q_dot = 0, RNEA =
M q_ddot + h, AD of the pose = the geometric Jacobian), finite differences of J_dot
q_dot, the base-pose and quaternion conventions, and one-line errors for bad files.

Tolerances: agreement with Pinocchio and adam is absolute, in SI units (kg m^2, N m, m,
rad/s^2, ...), 1e-10 (measured ~1e-14: both sides are exact algorithms in float64).
"""

from __future__ import annotations

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")

from closedchain.errors import ClosedChainError, MissingDependencyError, UrdfError  # noqa: E402
from closedchain.model import urdf as u  # noqa: E402

TOL = 1e-10
PANDA_FINGERS = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}
BASE = dict(
    base_position=(0.3, -0.2, 0.5),
    base_orientation=tuple(np.array([0.2, -0.4, 0.5, 0.7]) / np.linalg.norm([0.2, -0.4, 0.5, 0.7])),
)


def _robot(name):
    try:
        return str(u.example_robot_urdf(name))
    except MissingDependencyError as error:
        pytest.skip(str(error))


def panda(**options):
    return u.UrdfArm(
        _robot("panda"), "panda_link0", "panda_hand", locked=PANDA_FINGERS, name="panda", **options
    )


def ur5(**options):
    return u.UrdfArm(_robot("ur5"), "base_link", "tool0", name="ur5", **options)


SMALL = """<robot name="small">
  <link name="world"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.1 0 0.2" rpy="0.1 0.2 0.3"/></joint>
  <link name="base"><inertial><mass value="2"/><inertia ixx="1" iyy="1" izz="1" ixy="0"
    ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0.4 0"/><axis xyz="0.3 0.5 0.8"/>
    <limit lower="-2" upper="2" velocity="3" effort="40"/></joint>
  <link name="l1"><inertial><origin xyz="0.05 0.02 0.1" rpy="0.3 0 0.2"/><mass value="1.5"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.015" ixy="0.001" ixz="-0.002" iyz="0.003"/>
    </inertial></link>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0.1" rpy="-0.5 0 0.1"/><axis xyz="1 1 0"/>
    <limit lower="-0.5" upper="0.5" velocity="1" effort="100"/></joint>
  <link name="l2"><inertial><origin xyz="0.1 -0.03 0"/><mass value="0.8"/>
    <inertia ixx="0.01" iyy="0.012" izz="0.008" ixy="0" ixz="0.001" iyz="0"/></inertial></link>
  <joint name="wrist" type="fixed"><parent link="l2"/><child link="l2b"/>
    <origin xyz="0.05 0.05 0" rpy="0 0 1.0"/></joint>
  <link name="l2b"><inertial><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="0.001"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="held" type="revolute"><parent link="l2b"/><child link="l3"/>
    <origin xyz="0 0.1 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1" upper="1" velocity="1" effort="10"/></joint>
  <link name="l3"><inertial><origin xyz="0 0.05 0"/><mass value="0.4"/>
    <inertia ixx="0.002" iyy="0.001" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j3" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0.15 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="2" effort="20"/></joint>
  <link name="l4"><inertial><origin xyz="0.02 0.04 0.06"/><mass value="0.6"/>
    <inertia ixx="0.003" iyy="0.004" izz="0.002" ixy="0.0005" ixz="0" iyz="0"/></inertial>
    </link>
  <joint name="grip" type="prismatic"><parent link="l4"/><child link="finger"/>
    <origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.04" velocity="0.1" effort="20"/></joint>
  <link name="finger"><inertial><origin xyz="0 0 0.02"/><mass value="0.2"/>
    <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tool_joint" type="fixed"><parent link="l4"/><child link="tool"/>
    <origin xyz="0 0 0.1" rpy="0 0.5 0"/></joint>
  <link name="tool"/>
</robot>"""
SMALL_LOCKED = {"held": 0.4, "grip": 0.03}


@pytest.fixture(scope="module")
def small_urdf(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "small.urdf"
    path.write_text(SMALL)
    return str(path)


def small(path, **options):
    return u.UrdfArm(path, "base", "tool", locked=SMALL_LOCKED, name="small", **options)


def pinocchio_model(arm):
    """Pinocchio's model of the same file (kinematics and inertias only, no meshes), the
    locked joints removed by buildReducedModel at their values, the base placed at the
    arm's base pose (the first joint's placement, from the root's pose of base_link)."""
    from closedchain.simulation.pinocchio3d import reduced_arm_model

    model = reduced_arm_model(arm)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    root_to_base = data.oMf[model.getFrameId(arm.base_link)]
    base = pin.XYZQUATToSE3(np.array([*arm.base_position, *arm.base_orientation]))
    model.jointPlacements[1] = base * root_to_base.inverse() * model.jointPlacements[1]
    model.gravity.linear[:] = u.GRAVITY
    assert [model.names[i] for i in range(1, model.njoints)] == list(arm.joint_names)
    return model


def pinocchio_values(model, frame, q, v):
    data = model.createData()
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.nle(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros_like(v))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    classical = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    spatial = pin.getFrameAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    jacobian_dot = pin.getFrameJacobianTimeVariation(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return dict(
        mass=mass,
        bias=bias,
        jacobian=jacobian,
        drift=classical.vector,
        spatial=spatial.vector,
        jacobian_dot_v=jacobian_dot @ v,
        pose=data.oMf[frame],
    )


def states(arm, count, seed):
    """Seeded random states within the joint limits (at most +-2.5 rad), rates +-2."""
    rng = np.random.default_rng(seed)
    limits = arm.limits
    low, high = np.maximum(limits.lower, -2.5), np.minimum(limits.upper, 2.5)
    return [(rng.uniform(low, high), rng.uniform(-2.0, 2.0, arm.n_joints)) for _ in range(count)]


def _assert_agrees(arm, model, frame, count, seed):
    for q, v in states(arm, count, seed):
        ref = pinocchio_values(model, frame, q, v)
        assert np.abs(u.mass_matrix(arm, q) - ref["mass"]).max() < TOL
        assert np.abs(u.bias_forces(arm, q, v) - ref["bias"]).max() < TOL
        assert np.abs(u.tip_jacobian(arm, q) - ref["jacobian"]).max() < TOL
        assert np.abs(u.tip_drift(arm, q, v) - ref["drift"]).max() < TOL
        pose = u.tip_pose(arm, q)
        assert np.abs(pose.position - ref["pose"].translation).max() < TOL
        assert np.abs(pose.rotation - ref["pose"].rotation).max() < TOL


@pytest.mark.parametrize("make", [panda, ur5], ids=["panda", "ur5"])
@pytest.mark.parametrize("placed", [False, True], ids=["origin", "base_pose"])
def test_dynamics_agree_with_pinocchio(make, placed):
    arm = make(**(BASE if placed else {}))
    model = pinocchio_model(arm)
    _assert_agrees(arm, model, model.getFrameId(arm.tip_link), 4, seed=len(arm.name) + placed)


def test_prismatic_oblique_and_locked_chain_joints_agree_with_pinocchio(small_urdf):
    """Prismatic joints, axes off the coordinate axes, rpy placements, a fixed joint inside a
    body, a chain joint locked mid-chain and a locked branch (the 'gripper')."""
    arm = small(small_urdf, **BASE)
    assert arm.joint_names == ("j1", "slide", "j3")
    assert arm.joint_kinds == ("revolute", "prismatic", "revolute")
    model = pinocchio_model(arm)
    _assert_agrees(arm, model, model.getFrameId("tool"), 4, seed=3)


def test_tip_offset_is_a_frame_on_the_tip_link():
    arm = ur5(tip_position=(0.01, -0.02, 0.15), tip_orientation=(0.0, 0.6, 0.0, 0.8))
    model = pinocchio_model(arm)
    link = model.frames[model.getFrameId("tool0")]
    offset = pin.XYZQUATToSE3(np.array([*arm.tip_position, *arm.tip_orientation]))
    frame = model.addFrame(
        pin.Frame("offset_tip", link.parentJoint, link.placement * offset, pin.FrameType.OP_FRAME)
    )
    _assert_agrees(arm, model, frame, 2, seed=5)


def test_drift_is_pinocchio_jacobian_time_variation_not_spatial_acceleration():
    """J_dot q_dot is the classical acceleration: Pinocchio's getFrameJacobianTimeVariation
    (LOCAL_WORLD_ALIGNED) times v, and not its spatial acceleration (whose linear part
    lacks w x v)."""
    arm = ur5()
    model = pinocchio_model(arm)
    q, v = states(arm, 1, seed=7)[0]
    ref = pinocchio_values(model, model.getFrameId("tool0"), q, v)
    drift = u.tip_drift(arm, q, v)
    assert np.abs(drift - ref["jacobian_dot_v"]).max() < TOL
    twist = u.tip_jacobian(arm, q) @ v
    assert np.abs(ref["spatial"][:3] + np.cross(twist[3:], twist[:3]) - drift[:3]).max() < TOL
    assert np.abs(ref["spatial"][:3] - drift[:3]).max() > 0.1


def test_limits_are_the_urdf_limits():
    arm = panda()
    model = pinocchio_model(arm)
    limits = arm.limits
    assert np.array_equal(limits.lower, model.lowerPositionLimit)
    assert np.array_equal(limits.upper, model.upperPositionLimit)
    assert np.array_equal(limits.velocity, model.velocityLimit)
    assert np.array_equal(limits.effort, model.effortLimit)
    assert limits.upper[3] == -0.0698 and limits.effort[0] == 87.0 and limits.effort[6] == 12.0


def test_adam_agrees():
    """adam-robotics (its own CRBA, RNEA, Jacobians on its own URDF parser) on the same
    arm, locked joints written as fixed joints at their values, base pose included (the
    Panda: its locked fingers are the harder case; benchmarks/bench_urdf.py builds the UR5
    too)."""
    pytest.importorskip("adam")
    from _adam_reference import AdamArm

    for arm in (panda(**BASE),):
        adam = AdamArm(arm)
        for q, v in states(arm, 2, seed=11):
            assert np.abs(u.mass_matrix(arm, q) - adam.mass_matrix(q)).max() < TOL
            assert np.abs(u.bias_forces(arm, q, v) - np.ravel(adam.bias(q, v))).max() < TOL
            assert np.abs(u.tip_jacobian(arm, q) - adam.jacobian(q)).max() < TOL
            assert np.abs(u.tip_drift(arm, q, v) - np.ravel(adam.drift(q, v))).max() < TOL
            pose = np.array(adam.pose(q))
            assert np.abs(u.tip_pose(arm, q).position - pose[:3, 3]).max() < TOL


def test_quaternion_is_xyzw():
    from scipy.spatial.transform import Rotation

    quaternion = np.array([0.1, -0.5, 0.3, 0.8]) / np.linalg.norm([0.1, -0.5, 0.3, 0.8])
    assert np.abs(u.quaternion_matrix(quaternion) - Rotation.from_quat(quaternion).as_matrix()).max() < 1e-15
    quarter_turn_z = u.quaternion_matrix((0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)))
    assert np.abs(quarter_turn_z @ [1, 0, 0] - [0, 1, 0]).max() < 1e-15
    with pytest.raises(ClosedChainError, match="unit quaternion"):
        ur5(base_orientation=(1.0, 0.0, 0.0, 1.0))


def test_moving_the_base_moves_the_tip_and_turns_gravity(small_urdf):
    """Base pose (p_b, R_b): tip position R_b p + p_b, rotation R_b R, Jacobian and drift
    rotated by blockdiag(R_b, R_b), M unchanged, h as at the origin with gravity R_b^T g."""
    at_origin, placed = small(small_urdf), small(small_urdf, **BASE)
    rotation, position = u.quaternion_matrix(BASE["base_orientation"]), BASE["base_position"]
    both = np.kron(np.eye(2), rotation)
    for q, v in states(placed, 2, seed=13):
        pose0, pose = u.tip_pose(at_origin, q), u.tip_pose(placed, q)
        assert np.abs(pose.position - (rotation @ pose0.position + position)).max() < 1e-14
        assert np.abs(pose.rotation - rotation @ pose0.rotation).max() < 1e-14
        assert np.abs(u.tip_jacobian(placed, q) - both @ u.tip_jacobian(at_origin, q)).max() < 1e-14
        assert np.abs(u.tip_drift(placed, q, v) - both @ u.tip_drift(at_origin, q, v)).max() < 1e-13
        assert np.abs(u.mass_matrix(placed, q) - u.mass_matrix(at_origin, q)).max() < 1e-14
        turned = rotation.T @ np.array(u.GRAVITY)
        assert (
            np.abs(u.bias_forces(placed, q, v) - u.bias_forces(at_origin, q, v, gravity=turned)).max() < 1e-12
        )


@pytest.fixture(scope="module")
def panda_graphs():
    arm = panda(**BASE)
    q, v, a = (casadi.SX.sym(k, arm.n_joints) for k in ("q", "v", "a"))
    return arm, q, v, a


def test_mass_matrix_symmetric_positive_definite(panda_graphs):
    arm = panda_graphs[0]
    for q, _ in states(arm, 5, seed=17):
        mass = u.mass_matrix(arm, q)
        assert np.abs(mass - mass.T).max() == 0.0
        assert np.linalg.eigvalsh(mass).min() > 1e-4


def test_energy_identity_and_rnea_equals_crba(panda_graphs):
    """q_dot^T (M_dot - 2 C) q_dot = 0 with C q_dot = h(g = 0) and M_dot = dM/dq q_dot (AD
    of the CRBA graph); and RNEA's tau = M q_ddot + h (two algorithms)."""
    arm, q, v, a = panda_graphs
    mass = u.mass_matrix(arm, q)
    mass_dot = casadi.jtimes(casadi.vec(mass), q, v)
    coriolis = u.bias_forces(arm, q, v, gravity=np.zeros(3))
    power = casadi.Function(
        "p",
        [q, v],
        [
            casadi.dot(v, casadi.reshape(mass_dot, arm.n_joints, arm.n_joints) @ v)
            - 2 * casadi.dot(v, coriolis)
        ],
    )
    for qn, vn in states(arm, 3, seed=19):
        scale = vn @ u.mass_matrix(arm, qn) @ vn
        assert abs(float(power(qn, vn))) < 1e-12 * scale
        acceleration = np.random.default_rng(1).uniform(-3, 3, arm.n_joints)
        tau = u.inverse_dynamics(arm, qn, vn, acceleration)
        assert np.abs(tau - u.mass_matrix(arm, qn) @ acceleration - u.bias_forces(arm, qn, vn)).max() < 1e-11


def test_jacobian_is_the_derivative_of_the_pose_and_drift_its_rate(panda_graphs):
    """Linear rows = d(position)/dq (AD); angular rows from R_dot R^T (AD); J_dot q_dot =
    (J(q + e q_dot) - J(q - e q_dot)) / 2e q_dot (central differences, e = 1e-6)."""
    arm, q, v, _ = panda_graphs
    pose = u.tip_pose(arm, q)
    rotation_rate = casadi.reshape(casadi.jtimes(casadi.vec(pose.rotation), q, v), 3, 3)
    omega = rotation_rate @ pose.rotation.T
    check = casadi.Function(
        "c",
        [q, v],
        [casadi.jacobian(pose.position, q), casadi.vertcat(omega[2, 1], omega[0, 2], omega[1, 0])],
    )
    for qn, vn in states(arm, 3, seed=23):
        jacobian = u.tip_jacobian(arm, qn)
        linear, angular_velocity = (np.array(x) for x in check(qn, vn))
        assert np.abs(jacobian[:3] - linear).max() < 1e-12
        assert np.abs(jacobian[3:] @ vn - angular_velocity.ravel()).max() < 1e-12
        e = 1e-6
        rate = (u.tip_jacobian(arm, qn + e * vn) - u.tip_jacobian(arm, qn - e * vn)) / (2 * e)
        drift = u.tip_drift(arm, qn, vn)
        assert np.abs(rate @ vn - drift).max() < 1e-7 * (1 + np.abs(drift).max())


def test_numpy_and_symbolic_paths_are_one_graph(panda_graphs):
    arm, q, v, _ = panda_graphs
    qn, vn = states(arm, 1, seed=29)[0]
    function = casadi.Function("f", [q, v], [u.bias_forces(arm, q, v), u.tip_drift(arm, q, v)])
    bias, drift = (np.ravel(x) for x in function(qn, vn))
    assert np.array_equal(bias, u.bias_forces(arm, qn, vn))
    assert np.array_equal(drift, u.tip_drift(arm, qn, vn))
    mx = casadi.MX.sym("q", arm.n_joints)
    jacobian = casadi.Function("j", [mx], [u.tip_jacobian(arm, mx)])(qn)
    assert np.abs(np.array(jacobian) - u.tip_jacobian(arm, qn)).max() < 1e-14


def _write(tmp_path, text):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    return str(path)


def _two_links(joint_type="revolute", inertial=True, extra=""):
    body = (
        '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
        if inertial
        else ""
    )
    return (
        f'<robot name="r"><link name="a"/><link name="b">{body}</link>'
        f'<joint name="j" type="{joint_type}"><parent link="a"/><child link="b"/>'
        f'<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>'
        f"{extra}</robot>"
    )


BRANCH = (
    '<link name="c"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" '
    'ixz="0" iyz="0"/></inertial></link><joint name="k" type="revolute"><parent '
    'link="b"/><child link="c"/><limit lower="-1" upper="1"/></joint>'
)


@pytest.mark.parametrize(
    "text, base, tip, locked, pattern",
    [
        (None, "a", "b", {}, r"missing\.urdf.*expected an existing file"),
        (_two_links(), "a", "nowhere", {}, r"link 'nowhere': not in the file"),
        (_two_links(), "b", "a", {}, r"tip_link 'a': expected a descendant of base_link 'b'"),
        (_two_links("floating"), "a", "b", {}, r"type 'floating': expected revolute, continuous"),
        (_two_links("planar"), "a", "b", {}, r"joint 'j' type 'planar'"),
        (
            _two_links(inertial=False),
            "a",
            "b",
            {},
            r"link 'b' \(moved by joint 'j'\): expected an "
            r"<inertial>",
        ),
        (_two_links(), "a", "b", {"elbow": 0.1}, r"locked joint 'elbow': not in the chain"),
        (
            _two_links(),
            "a",
            "b",
            {"j": 2.0},
            r"locked joint 'j' = 2.0: expected a movable joint and "
            r"a value in \[-1.0, 1.0\]",
        ),
        (_two_links(extra=BRANCH), "a", "b", {}, r"joint 'k' \(revolute\) branches off the chain"),
        (_two_links("fixed"), "a", "b", {}, r"expected at least one revolute"),
        ("<robot><link", "a", "b", {}, r"not readable XML"),
    ],
    ids=[
        "missing_file",
        "missing_link",
        "not_serial",
        "floating",
        "planar",
        "no_inertial",
        "lock_unknown",
        "lock_out_of_range",
        "unlocked_branch",
        "no_joint",
        "bad_xml",
    ],
)
def test_bad_urdf_is_one_line(tmp_path, text, base, tip, locked, pattern):
    path = str(tmp_path / "missing.urdf") if text is None else _write(tmp_path, text)
    with pytest.raises(UrdfError, match=pattern) as error:
        u.UrdfArm(path, base, tip, locked=locked)
    assert "\n" not in str(error.value)


def test_a_locked_branch_is_accepted_and_carried(tmp_path):
    """The same branch, locked: its mass rides on the body it hangs from."""
    path = _write(tmp_path, _two_links(extra=BRANCH))
    arm = u.UrdfArm(path, "a", "b", locked={"k": 0.5})
    assert arm.n_joints == 1 and arm.mass == 2.0


def test_example_robot_names():
    assert u.example_robot_urdf("panda").name == "panda.urdf"
    with pytest.raises(UrdfError, match="robot 'kuka': no file robots/kuka") as error:
        u.example_robot_urdf("kuka")
    assert "\n" not in str(error.value)
    arm = u.panda_arm(finger_opening=0.02, name="left")
    assert arm.n_joints == 7 and dict(arm.locked)["panda_finger_joint2"] == 0.02
    assert u.ur5_arm().joint_names[0] == "shoulder_pan_joint"


def test_bad_arguments_are_one_line():
    arm = ur5()
    with pytest.raises(ClosedChainError, match=r"q: expected shape \(6,\)"):
        u.mass_matrix(arm, np.zeros(7))
    with pytest.raises(ClosedChainError, match="gravity"):
        u.bias_forces(arm, np.zeros(6), np.zeros(6), gravity=(0.0, 9.81))
    with pytest.raises(ClosedChainError, match="q: expected 6 entries"):
        u.tip_jacobian(arm, casadi.SX.sym("q", 5))
    with pytest.raises(ClosedChainError, match="locked"):
        u.UrdfArm(arm.urdf, "base_link", "tool0", locked=[("a",)])


def test_readme_example_runs():
    """The README's URDF example (a ``py`` block under its section) runs as written, and its
    comments' shapes are the shapes returned."""
    import re
    from pathlib import Path

    _robot("panda")
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## 3-D arms from URDF") :]
    block = re.search(r"```py\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(block, "README.md URDF example", "exec"), namespace)
    assert namespace["M"].shape == (7, 7) and namespace["h"].shape == (7,)
    assert namespace["J"].shape == (6, 7) and namespace["a"].shape == (6,)
    assert namespace["pose"].position.shape == (3,) and namespace["pose"].rotation.shape == (3, 3)
    assert namespace["right"].n_joints == 6


def test_continuous_is_revolute_without_position_limits(tmp_path):
    continuous = u.UrdfArm(
        _write(tmp_path, _two_links("continuous", extra=BRANCH)), "a", "b", locked={"k": 0.3}
    )
    (tmp_path / "r.urdf").write_text(_two_links("revolute", extra=BRANCH))
    revolute = u.UrdfArm(str(tmp_path / "r.urdf"), "a", "b", locked={"k": 0.3})
    assert continuous.joint_kinds == ("revolute",)
    assert continuous.limits.lower[0] == -np.inf and continuous.limits.upper[0] == np.inf
    assert continuous.limits.effort[0] == 1.0
    q, v = np.array([0.7]), np.array([-1.3])
    assert np.array_equal(u.mass_matrix(continuous, q), u.mass_matrix(revolute, q))
    assert np.array_equal(u.bias_forces(continuous, q, v), u.bias_forces(revolute, q, v))


def test_missing_robot_package_is_one_line(monkeypatch):
    from importlib import metadata

    def absent(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "distribution", absent)
    with pytest.raises(MissingDependencyError, match=r"pip install 'closedchain\[urdf\]'"):
        u.example_robot_urdf("panda")


def test_bad_limit_is_one_line(tmp_path):
    path = _write(tmp_path, _two_links().replace('upper="1"', 'upper="high"'))
    with pytest.raises(UrdfError, match=r"joint 'j' limit: upper='high': expected 1 finite"):
        u.UrdfArm(path, "a", "b")
