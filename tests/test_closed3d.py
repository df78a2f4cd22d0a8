"""The 3-D closed chain's model (model/mechanism3d, closure3d, dynamics3d, internal3d):
constrained dynamics against Pinocchio's ``constraintDynamics`` on one tree built from
the same URDF files (two Pandas and two UR5s with rigid grasps, a Panda and a UR5 with a
rigid and a point grasp), the chart against the chosen object pose and twist, the grasp
matrix's null space and the internal coordinates, power balance, a static equilibrium
derived by hand, one-line errors.

Tolerances (absolute, SI): dynamics 1e-8 (the issue's bound; measured at most 7e-11 with
accelerations up to 1.4e3 rad/s^2: both sides are exact algorithms in float64);
kinematic identities 1e-10 to 1e-12 (measured ~1e-15).
"""

from __future__ import annotations

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")
pytest.importorskip("scipy")

import _closed3d_states as cs  # noqa: E402
from closedchain.errors import ClosedChainError, MissingDependencyError  # noqa: E402
from closedchain.model import urdf as u  # noqa: E402
from closedchain.model.closure3d import (  # noqa: E402
    closure_errors_3d,
    closure_rate_errors_3d,
    object_state_3d,
)
from closedchain.model.dynamics3d import constrained_dynamics_3d  # noqa: E402
from closedchain.model.internal3d import (  # noqa: E402
    grasp_matrix_3d,
    internal_basis_3d,
    internal_matrix_3d,
    internal_names_3d,
    line_frame,
)
from closedchain.model.mechanism3d import Grasp3D, Mechanism3D, RigidBody  # noqa: E402
from closedchain.simulation import pinocchio3d as p3  # noqa: E402

TOL = 1e-8
CASES = {
    "panda_pair": ("panda", "panda", ("rigid", "rigid")),
    "ur5_pair": ("ur5", "ur5", ("rigid", "rigid")),
    "panda_rigid_ur5_point": ("panda", "ur5", ("rigid", "point")),
}


@pytest.fixture(scope="module")
def cases():
    """Per case: the mechanism and three seeded closure-consistent states."""
    try:
        u.example_robot_urdf("panda")
    except MissingDependencyError as error:
        pytest.skip(str(error))
    out = {}
    for k, (name, (left, right, kinds)) in enumerate(CASES.items()):
        mechanism = cs.pair(left, right, kinds)
        seeds = (cs.SEEDS[left], cs.SEEDS[right])
        out[name] = (mechanism, cs.states(mechanism, seeds, 3, np.random.default_rng(10 + k)))
    return out


@pytest.mark.parametrize(
    "case,reference",
    [
        ("panda_pair", "local_world_aligned"),
        ("panda_pair", "local"),
        ("ur5_pair", "local_world_aligned"),
        ("panda_rigid_ur5_point", "local_world_aligned"),
    ],
)
def test_constrained_dynamics_agree_with_pinocchio(cases, case, reference):
    mechanism, states = cases[case]
    robot = p3.pinocchio_model_3d(mechanism)
    constraints = p3.grasp_constraints_3d(robot, mechanism, reference=reference)
    for state in states:
        ours = constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau)
        theirs = p3.constraint_dynamics_3d(mechanism, robot, constraints, state.q, state.q_dot, state.tau)
        assert np.abs(ours.q_ddot - theirs.q_ddot).max() < TOL
        assert np.abs(ours.object_acceleration - theirs.object_acceleration).max() < TOL
        for a, b, grasp in zip(ours.wrenches, theirs.wrenches, mechanism.grasps):
            assert a.shape == (grasp.kind.constraints,)
            assert np.abs(a - b).max() < TOL
        assert np.abs(ours.q_ddot).max() > 1.0  # not vacuous: real accelerations


def test_chart_gives_the_chosen_pose_and_twist_and_the_closure_holds(cases):
    for mechanism, states in cases.values():
        for state in states:
            obj = object_state_3d(mechanism, state.q, state.q_dot)
            assert np.abs(obj.position - state.position).max() < 1e-11
            assert np.abs(obj.rotation - state.rotation).max() < 1e-11
            assert (
                np.abs(obj.com - state.position - state.rotation @ np.array(mechanism.object.com)).max()
                < 1e-12
            )
            assert np.abs(np.concatenate([obj.velocity, obj.angular_velocity]) - state.twist).max() < 1e-10
            assert np.abs(closure_errors_3d(mechanism, state.q)).max() < 1e-11
            assert np.abs(closure_rate_errors_3d(mechanism, state.q, state.q_dot)).max() < 1e-10
    mechanism, states = cases["ur5_pair"]
    moved = states[0].q.copy()
    moved[-1] += 1e-3  # turn the right wrist: closure broken
    error = closure_errors_3d(mechanism, moved)
    assert np.abs(error[:6]).max() < 1e-15 and np.abs(error[9:]).max() > 5e-4


def test_three_point_grasps_chart(cases):
    """With point grasps only, the object's frame comes from the grasp triangle: moving
    the tips as a rigid body moves the object with it (the chart's pose and spin)."""
    rng = np.random.default_rng(4)
    ur5 = [
        cs.arm("ur5", "left"),
        cs.arm("ur5", "right"),
        u.ur5_arm(base_position=(0.6, 0.0, 0.0), name="front"),
    ]
    grasps = (
        Grasp3D("left", (0.0, -0.15, 0.0), "point"),
        Grasp3D("right", (0.0, 0.15, 0.0), "point"),
        Grasp3D("front", (0.05, 0.0, 0.02), "point"),
    )
    mechanism = Mechanism3D(ur5, RigidBody.box(1.0, (0.1, 0.3, 0.1)), grasps)
    assert internal_names_3d(mechanism) == ("tension.left-right", "tension.right-front", "tension.left-front")
    seeds = (cs.SEEDS["ur5"], cs.SEEDS["ur5"], np.array([0.0, -1.5, 1.5, 0.0, 1.57, 0.0]))
    for state in cs.states(mechanism, seeds, 2, rng):
        obj = object_state_3d(mechanism, state.q, state.q_dot)
        assert np.abs(obj.rotation - state.rotation).max() < 1e-11
        assert np.abs(obj.position - state.position).max() < 1e-11
        assert np.abs(np.concatenate([obj.velocity, obj.angular_velocity]) - state.twist).max() < 1e-10
        assert np.abs(closure_errors_3d(mechanism, state.q)).max() < 1e-11
    # three grasps: member tensions (+ a rigid grasp's moment in object axes) span the
    # null space of G; a squeeze towards the centroid has no moments
    rotation = cs.Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    mixed = Mechanism3D(ur5, mechanism.object, (Grasp3D("left", (0.0, -0.15, 0.0), "rigid"),) + grasps[1:])
    assert internal_names_3d(mixed)[3:] == ("moment.left.x", "moment.left.y", "moment.left.z")
    for chain in (mechanism, mixed):
        g, n = grasp_matrix_3d(chain, rotation), internal_basis_3d(chain, rotation)
        assert n.shape == (chain.constraint_count, chain.constraint_count - 6)
        assert np.abs(g @ n).max() < 1e-12
        assert np.abs(internal_matrix_3d(chain, rotation) @ n - np.eye(n.shape[1])).max() < 1e-12
    points = np.array([gr.position for gr in grasps])
    inward = (points.mean(axis=0) - points) @ rotation.T
    w = np.concatenate(inward)
    assert np.abs(grasp_matrix_3d(mechanism, rotation) @ w).max() < 1e-12
    t = internal_matrix_3d(mechanism, rotation) @ w
    assert np.all(t < -1e-3)  # every member squeezed


def test_layout_is_symmetric():
    turned = cs.Rotation.from_euler("z", np.pi) * cs.Rotation.from_quat(cs.RIGHT_GRASP)
    assert np.abs(turned.as_matrix() - u.quaternion_matrix(cs.LEFT_GRASP)).max() < 1e-15


def test_power_balance(cases):
    """The grasp wrenches do no net work on closure-consistent rates: what the arms' tips
    deliver, sum_i (J_i q_dot_i) . w_i, is what the object receives, (v_c, w) . G w."""
    for mechanism, states in cases.values():
        for state in states:
            motion = constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau)
            delivered = 0.0
            for arm, grasp, w in zip(mechanism.arms, mechanism.grasps, motion.wrenches):
                q_i, q_dot_i = (x[mechanism.joint_slice(arm.name)] for x in (state.q, state.q_dot))
                delivered += (u.tip_jacobian(arm, q_i)[: grasp.kind.constraints] @ q_dot_i) @ w
            resultant = grasp_matrix_3d(mechanism, state.rotation) @ np.concatenate(motion.wrenches)
            assert abs(delivered) > 0.1  # not vacuous (W)
            assert abs(delivered - state.twist @ resultant) < 1e-10


def test_static_equilibrium_by_hand(cases):
    """At rest at the nominal pose, the torques tau_i = h_i + J_i^T w_i built from hand
    wrenches that hold the box - each arm lifts f = (0, 0, m g / 2), and with the grasp
    points at +-0.15 y (object frame = world frame here) the moments about the centre of
    mass c balance when m_1 = m_2 = c x f - give zero accelerations and those wrenches."""
    mechanism, _ = cases["panda_pair"]
    seeds = (cs.SEEDS["panda"], cs.SEEDS["panda"])
    state = cs.states(mechanism, seeds, 1, np.random.default_rng(0), spread=(0.0, 0.0))[0]
    m, g, c = mechanism.object.mass, 9.81, np.array(mechanism.object.com)
    force = np.array([0.0, 0.0, m * g / 2])
    # sum_i r_i x f = (p_1 + p_2 - 2 c) x f with p_1 + p_2 = 0 (object frame = world here)
    moment = -np.cross(-2 * c, force) / 2
    hand = [np.concatenate([force, moment])] * 2
    resultant = grasp_matrix_3d(mechanism, np.eye(3)) @ np.concatenate(hand)
    assert np.abs(resultant - [0, 0, m * g, 0, 0, 0]).max() < 1e-12
    tau, rest = [], np.zeros(7)
    for arm, w in zip(mechanism.arms, hand):
        q_i = state.q[mechanism.joint_slice(arm.name)]
        tau.append(u.bias_forces(arm, q_i, rest) + u.tip_jacobian(arm, q_i).T @ w)
    motion = constrained_dynamics_3d(mechanism, state.q, np.zeros(14), np.concatenate(tau))
    assert np.abs(motion.q_ddot).max() < 1e-8
    assert np.abs(motion.object_acceleration).max() < 1e-9
    for w, expected in zip(motion.wrenches, hand):
        assert np.abs(w - expected).max() < 1e-8


def test_grasp_matrix_null_space_and_internal_coordinates(cases):
    rotation = cs.Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    for mechanism, _ in cases.values():
        g = grasp_matrix_3d(mechanism, rotation)
        n = internal_basis_3d(mechanism, rotation)
        e = internal_matrix_3d(mechanism, rotation)
        assert g.shape == (6, mechanism.constraint_count)
        assert n.shape == (mechanism.constraint_count, mechanism.internal_count)
        assert np.abs(g @ n).max() < 1e-12
        assert np.abs(e @ n - np.eye(mechanism.internal_count)).max() < 1e-12
    mechanism, _ = cases["panda_pair"]
    assert internal_names_3d(mechanism) == (
        "tension.left-right",
        "torsion.left-right",
        "bending.left.1",
        "bending.left.2",
        "bending.right.1",
        "bending.right.2",
    )
    assert internal_names_3d(cases["panda_rigid_ur5_point"][0]) == (
        "tension.left-right",
        "bending.left.1",
        "bending.left.2",
    )


def test_pure_squeeze_reads_as_tension_alone(cases):
    rotation = cs.Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    for name in ("panda_pair", "panda_rigid_ur5_point"):
        mechanism = cases[name][0]
        e = rotation @ np.array([0.0, 1.0, 0.0])  # grasp 1 -> grasp 2, world
        w = np.zeros(mechanism.constraint_count)
        (s1, s2) = mechanism.constraint_slices()
        w[s1.start : s1.start + 3], w[s2.start : s2.start + 3] = 20.0 * e, -20.0 * e
        assert np.abs(grasp_matrix_3d(mechanism, rotation) @ w).max() < 1e-12
        t = internal_matrix_3d(mechanism, rotation) @ w
        assert abs(t[0] + 20.0) < 1e-12 and np.abs(t[1:]).max() < 1e-12
    # a pure torsion: equal and opposite moments about the line
    mechanism = cases["panda_pair"][0]
    frame = line_frame(mechanism)
    w = np.zeros(12)
    w[3:6], w[9:12] = 2.0 * rotation @ frame[:, 0], -2.0 * rotation @ frame[:, 0]
    assert np.abs(grasp_matrix_3d(mechanism, rotation) @ w).max() < 1e-12
    assert np.abs(internal_matrix_3d(mechanism, rotation) @ w - [0, 2, 0, 0, 0, 0]).max() < 1e-12


def test_symbolic_and_numeric_are_one_graph(cases):
    mechanism, states = cases["ur5_pair"]
    q, q_dot, tau = (casadi.SX.sym(k, 12) for k in ("q", "q_dot", "tau"))
    motion = constrained_dynamics_3d(mechanism, q, q_dot, tau)
    f = casadi.Function("f", [q, q_dot, tau], [motion.q_ddot, *motion.wrenches])
    state = states[0]
    numeric = constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau)
    values = [np.array(v.full())[:, 0] for v in f(state.q, state.q_dot, state.tau)]
    assert np.abs(values[0] - numeric.q_ddot).max() < 1e-12
    assert np.abs(values[1] - numeric.wrenches[0]).max() < 1e-12


@pytest.mark.parametrize("gains", [(0.0, 0.0), (400.0, 40.0)])
def test_grasp_accelerations_and_stabilization(cases, gains):
    """Off the closure (the right arm's joints moved by 1e-3 rad, rates inconsistent),
    each tip accelerates as the object carries its grasp frame, minus Baumgarte's
    correction: ``J_i q_ddot_i + J_i' q_dot_i - (a_c + w' x r + w x (w x r); w')
    = -(kp e_i + kd e_i')``, with e_i, e_i' the closure's pose and twist mismatches."""
    mechanism, states = cases["panda_rigid_ur5_point"]
    state = states[0]
    q = state.q + np.r_[np.zeros(7), np.full(6, 1e-3)]
    q_dot = state.q_dot + np.r_[np.zeros(7), np.full(6, 0.05)]
    motion = constrained_dynamics_3d(mechanism, q, q_dot, state.tau, stabilization=gains)
    obj = object_state_3d(mechanism, q, q_dot)
    errors, rates = closure_errors_3d(mechanism, q), closure_rate_errors_3d(mechanism, q, q_dot)
    a_c, w_dot, w = motion.object_acceleration[:3], motion.object_acceleration[3:], obj.angular_velocity
    kp, kd = gains
    assert np.abs(errors[6:]).max() > 1e-4  # the closure is broken
    for arm, grasp, rows in zip(mechanism.arms, mechanism.grasps, mechanism.constraint_slices()):
        sl, c = mechanism.joint_slice(arm.name), grasp.kind.constraints
        tip = (u.tip_jacobian(arm, q[sl]) @ motion.q_ddot[sl] + u.tip_drift(arm, q[sl], q_dot[sl]))[:c]
        r = obj.position + obj.rotation @ np.array(grasp.position) - obj.com
        carried = np.r_[a_c + np.cross(w_dot, r) + np.cross(w, np.cross(w, r)), w_dot][:c]
        expected = -(kp * errors[rows] + kd * rates[rows])
        assert np.abs(tip - carried - expected).max() < 1e-9


def test_ldlt_solve_on_spd_matrices():
    from closedchain.model._linalg import ldlt_solve, solve_spd

    rng = np.random.default_rng(5)
    for n in (2, 4, 7):
        a = rng.normal(size=(n, n))
        a = a @ a.T + 0.1 * np.eye(n)
        b = rng.normal(size=(n, 3))
        expected = np.linalg.solve(a, b)
        for solve in (ldlt_solve, solve_spd):
            x = np.array(casadi.DM(solve(casadi.SX(a), casadi.SX(b))).full())
            assert np.abs(x - expected).max() < 1e-12 * np.abs(expected).max()


def _grasps(kind="rigid"):
    return (Grasp3D("left", (0, -0.15, 0), kind), Grasp3D("right", (0, 0.15, 0), kind))


@pytest.mark.parametrize(
    "build,pattern",
    [
        (lambda a: RigidBody(0.0, np.eye(3)), "object mass = 0.0"),
        (lambda a: RigidBody(1.0, [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        (lambda a: RigidBody(1.0, np.diag([1.0, 1.0, -0.1])), "positive-definite"),
        (lambda a: RigidBody(1.0, np.diag([0.1, 0.1, 0.3])), "triangle inequality"),
        (lambda a: RigidBody(1.0, np.eye(2)), "inertia"),
        (lambda a: RigidBody(1.0, np.eye(3), com=(0, 0)), "object com"),
        (lambda a: Grasp3D("left", (0, 0, 0), "weld"), "kind = 'weld'"),
        (lambda a: Grasp3D("left", (0, 0, 0), orientation=(0, 0, 0, 2)), "orientation"),
        (lambda a: Mechanism3D(a, RigidBody(1.0, np.eye(3)), _grasps("point")), "rank 5"),
        (lambda a: Mechanism3D(a, RigidBody(1.0, np.eye(3)), _grasps()[:1]), "missing"),
        (lambda a: Mechanism3D(a, RigidBody(1.0, np.eye(3)), _grasps() + _grasps()[:1]), "one grasp per arm"),
        (
            lambda a: Mechanism3D(a, RigidBody(1.0, np.eye(3)), (Grasp3D("x"),) + _grasps()[1:]),
            "grasp arm = 'x'",
        ),
        (lambda a: Mechanism3D((a[0], a[0]), RigidBody(1.0, np.eye(3)), _grasps()), "distinct"),
        (lambda a: Mechanism3D(("left",), RigidBody(1.0, np.eye(3)), _grasps()), "UrdfArm"),
        (lambda a: Mechanism3D(a, 2.0, _grasps()), "RigidBody"),
        (lambda a: Mechanism3D(a, RigidBody(1.0, np.eye(3)), _grasps(), gravity=(0, 9.81)), "gravity"),
    ],
)
def test_bad_descriptions_are_one_line(cases, build, pattern):
    arms = cases["ur5_pair"][0].arms
    with pytest.raises(ClosedChainError, match=pattern) as info:
        build(arms)
    assert "\n" not in str(info.value)


def test_bad_states_are_one_line(cases):
    mechanism, states = cases["ur5_pair"]
    state = states[0]
    for args, pattern in (
        ((state.q[:5], state.q_dot, state.tau), "q: expected shape"),
        ((state.q, state.q_dot, [np.nan] * 12), "tau: expected finite"),
        ((state.q, state.q_dot, "x"), "tau"),
    ):
        with pytest.raises(ClosedChainError, match=pattern):
            constrained_dynamics_3d(mechanism, *args)
    with pytest.raises(ClosedChainError, match="expected a Mechanism3D"):
        constrained_dynamics_3d("box", state.q, state.q_dot, state.tau)
    with pytest.raises(ClosedChainError, match="stabilization kp"):
        constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau, stabilization=(-1.0, 0.0))


def test_readme_example_runs(cases):
    """The README's 3-D chain example (the ``py`` block of its section) runs as written."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text[text.index("### The 3-D closed chain") :]
    namespace: dict = {}
    exec(compile(re.search(r"```py\n(.*?)```", section, re.S).group(1), "README 3-D", "exec"), namespace)
    assert namespace["names"] == internal_names_3d(cases["ur5_pair"][0])
    assert namespace["G"].shape == (6, 12)
    assert namespace["chain"].grasps == cases["ur5_pair"][0].grasps


BOX_TOML = """
[[arm]]
name = "left"
robot = "panda"
base_position = [0.0, -0.45, 0.0]
base_orientation = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]

[[arm]]
name = "right"
robot = "panda"
base_position = [0.0, 0.45, 0.0]
base_orientation = [0.0, 0.0, -0.7071067811865476, 0.7071067811865476]

[object]
mass = 2.0
size = [0.1, 0.3, 0.1]
com = [0.01, 0.0, -0.005]

[[grasp]]
arm = "left"
position = [0.0, -0.15, 0.0]
orientation = [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]

[[grasp]]
arm = "right"
position = [0.0, 0.15, 0.0]
orientation = [0.7071067811865476, 0.0, 0.0, 0.7071067811865476]

[controller]     # the next step's tables are not read here
"""


def test_toml_tables_build_the_mechanism_and_round_trip(cases, tmp_path):
    import tomllib

    import tomli_w

    from closedchain.analysis.mechanism3d_file import mechanism3d_document, parse_mechanism3d

    mechanism = parse_mechanism3d(tomllib.loads(BOX_TOML), source="box.toml")
    assert mechanism == cases["panda_pair"][0]
    text = tomli_w.dumps(mechanism3d_document(mechanism))
    assert parse_mechanism3d(tomllib.loads(text)) == mechanism
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(open(mechanism.arms[0].urdf).read())
    own = BOX_TOML.replace(
        'robot = "panda"',
        'urdf = "arm.urdf"\nbase_link = "panda_link0"\n'
        'tip_link = "panda_hand"\nlocked = { panda_finger_joint1 = 0.0, '
        "panda_finger_joint2 = 0.0 }",
    )
    from_file = parse_mechanism3d(tomllib.loads(own), folder=tmp_path)
    assert from_file.arms[1].urdf == str(urdf) and from_file.joint_names == mechanism.joint_names


@pytest.mark.parametrize(
    "edit,pattern",
    [
        (('robot = "panda"', 'robot = "kuka"'), r"\[arm 1\] robot = 'kuka': expected"),
        (('robot = "panda"', 'robot = "panda"\nurdf = "x.urdf"'), r"\[arm 1\] robot, urdf"),
        (('robot = "panda"', 'urdf = "x.urdf"'), r"\[arm 1\] base_link: missing"),
        (('robot = "panda"', 'robot = "panda"\nwheels = 4'), r"\[arm 1\] wheels: unknown key"),
        (("mass = 2.0", "mass = -2.0"), r"\[object\] mass = -2.0"),
        (
            ("size = [0.1, 0.3, 0.1]", "size = [0.1, 0.3, 0.1]\ninertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]"),
            r"\[object\] size, inertia",
        ),
        (
            ("size = [0.1, 0.3, 0.1]", "inertia = [[1, 0, 0], [0, 1, 0], [0, 0, 3]]"),
            r"\[object\] object inertia .* triangle",
        ),
        (("position = [0.0, -0.15, 0.0]", "position = [0.0, -0.15]"), r"\[grasp 1\] position"),
        (('arm = "left"\nposition', 'arm = "lft"\nposition'), r"\[mechanism\] grasp arm = 'lft'"),
        (
            (
                "orientation = [0.0, 0.7071067811865476, 0.7071067811865476, 0.0]",
                "orientation = [0.0, 1.0, 1.0, 0.0]",
            ),
            r"\[\[grasp\]\] grasp of 'left' orientation",
        ),
    ],
)
def test_bad_toml_tables_are_one_line(cases, edit, pattern):
    import tomllib

    from closedchain.analysis.mechanism3d_file import parse_mechanism3d
    from closedchain.errors import ConfigError

    document = tomllib.loads(BOX_TOML.replace(*edit, 1))
    with pytest.raises(ConfigError, match=pattern) as info:
        parse_mechanism3d(document, source="box.toml")
    assert "\n" not in str(info.value) and str(info.value).startswith("box.toml: ")


def test_orientation_mismatch_is_sin_angle_times_axis(cases):
    """Off the closure, a rigid grasp's orientation rows are sin(angle) times the unit axis
    that turns the grasp frame onto the tip frame (the angle from the trace, computed here
    from the tip pose and the object's state): the scale the Baumgarte gains are designed
    for (kp, kd) = (400, 40) -> a double pole at -20 1/s. Measured ~1e-16."""
    mechanism, states = cases["ur5_pair"]
    q = states[0].q + np.r_[np.zeros(6), np.linspace(-2e-2, 3e-2, 6)]
    obj = object_state_3d(mechanism, q, np.zeros_like(q))
    arm, grasp = mechanism.arms[1], mechanism.grasps[1]
    tip = u.tip_pose(arm, q[mechanism.joint_slice(arm.name)])
    relative = tip.rotation @ (obj.rotation @ grasp.rotation).T
    angle = np.arccos((np.trace(relative) - 1.0) / 2.0)
    rows = closure_errors_3d(mechanism, q)[mechanism.constraint_slices()[1]][3:]
    assert angle > 1e-2
    assert abs(np.linalg.norm(rows) - np.sin(angle)) < 1e-12
