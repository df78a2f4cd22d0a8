"""Issue 10, scenario 3: three 3-DOF fingers (closedchain's ``robots/finger3.urdf``) turning
a ball held by point grasps (tests/_fingers3d.py builds the hand).

* The shipped finger URDF: found in the installed package; its M, h, tip pose, Jacobian
  and drift agree with Pinocchio on the same file (1e-10, as tests/test_urdf.py for the
  Panda: both are exact algorithms in float64, measured ~1e-16); its inertials are the
  solids its comment states (recomputed here from the dimensions; 1e-5 relative: the
  file gives 6 significant digits); the joint axes' signs by hand-computed tip positions.
* The hand: 9 joints, 9 constraints, 3 internal coordinates, no self-motion, grasp matrix
  of rank 6; its scenario tables (analysis.mechanism3d_file, robot = "finger") build it
  and round-trip. constrained_dynamics_3d against Pinocchio's constraintDynamics at
  closed states (1e-8, the issue's bound; measured ~1e-12).
* Internal coordinates (internal3d, three point grasps): the tensions of the triangle's
  three members, which for three point contacts are exactly the pairwise squeezes along
  the contact-to-contact lines (every internal force of three point contacts is a sum of
  such pairs); a symmetric squeeze of s N per finger towards the centre reads -s/sqrt(3)
  on each member; at rest the static torques give the hand-computed contact forces.
* Controller: relative degrees 3 (x6 pose) and 1 (x3 internal), Phi of full rank.
* Closed loop (exact model, no saturation), the ball turned 30 deg about the palm normal
  in 0.6 s (minimum jerk, then 0.1 s at rest), its centre fixed, squeezing 5 N per
  finger: the stated bounds, the errors' first order in the control period (the
  zero-order hold is their only source), the internal errors' (1 - k_F h) per sample
  decay; the URDF's joint, velocity and torque limits hold along the path and the run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")

import _closed3d_states as cs  # noqa: E402
import _fingers3d as fh  # noqa: E402
from test_urdf import _assert_agrees, pinocchio_model  # noqa: E402

from closedchain.control.controller3d import TrajectoryForceController3D  # noqa: E402
from closedchain.control.outputs3d import chart_angle  # noqa: E402
from closedchain.control.reference import ConstantForce  # noqa: E402
from closedchain.errors import UrdfError  # noqa: E402
from closedchain.model import urdf as u  # noqa: E402
from closedchain.model.assembly3d import assemble_3d  # noqa: E402
from closedchain.model.closure3d import object_state_3d  # noqa: E402
from closedchain.model.dynamics3d import constrained_dynamics_3d  # noqa: E402
from closedchain.model.internal3d import (  # noqa: E402
    grasp_matrix_3d,
    internal_matrix_3d,
    internal_names_3d,
)
from closedchain.model.statics3d import static_torques_3d  # noqa: E402
from closedchain.simulation import pinocchio3d as p3  # noqa: E402
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d  # noqa: E402
from closedchain.trajectories3d import LineTurn3D, axis_rotation  # noqa: E402

MECH = fh.hand()
SQUEEZE = 5.0  # N, each finger towards the centre
SETPOINT = np.full(3, -SQUEEZE / math.sqrt(3.0))  # member tensions (N) of that squeeze
OFFSET = np.array([0.5, -0.3, 0.2])  # N, the start's internal error
TURN, DURATION, HOLD = math.radians(30.0), 0.6, 0.1  # rad, s, s
PERIODS = (1e-3, 2e-3)  # s: 1 kHz (the bounds) and half of it


@pytest.fixture(scope="module")
def q0():
    return assemble_3d(MECH, fh.CENTRE, np.eye(3), [fh.SEED] * 3)


@pytest.fixture(scope="module")
def controller(q0):
    centre = np.asarray(object_state_3d(MECH, q0).com)
    turn = LineTurn3D(centre, centre, DURATION, (0.0, 0.0, 1.0), TURN)
    return TrajectoryForceController3D(MECH, turn, force_setpoint=ConstantForce(tuple(SETPOINT)))


@pytest.fixture(scope="module")
def runs(controller, q0):
    tau0 = static_torques_3d(MECH, q0, SETPOINT + OFFSET)
    return {
        h: simulate_3d(
            ReducedPlant3D(MECH, substeps=1),
            controller,
            q0=q0,
            tau0=tau0,
            duration=DURATION + HOLD,
            control_period=h,
        )
        for h in PERIODS
    }


# ---------------------------------------------------------------- the finger URDF
def test_finger_urdf_is_shipped_and_agrees_with_pinocchio():
    path = u.shipped_urdf("finger")
    assert path.name == "finger3.urdf" and path.parent.name == "robots"
    assert path.parent.parent == Path(u.__file__).parents[1]
    with pytest.raises(
        UrdfError,
        match=r"robot 'hand': not shipped with closedchain "
        r"\(expected one of finger\)",
    ):
        u.shipped_urdf("hand")
    arm = u.finger_arm(name="finger")
    assert arm.joint_names == ("abduction", "proximal_flexion", "distal_flexion")
    assert arm.joint_kinds == ("revolute",) * 3
    for placed in (arm, fh.finger("index", fh.ANGLES[1])):
        model = pinocchio_model(placed)
        _assert_agrees(placed, model, model.getFrameId("fingertip"), 4, seed=21)


def _capsule(rho, r, h):
    """(mass, Ixx = Iyy, Izz) of a solid capsule: cylinder (r, h) and two hemispheres."""
    m_c, m_h = rho * math.pi * r * r * h, rho * 2.0 / 3.0 * math.pi * r**3
    ixx = m_c * (h * h / 12 + r * r / 4) + 2 * m_h * (83 / 320 * r * r + (h / 2 + 3 * r / 8) ** 2)
    return m_c + 2 * m_h, ixx, m_c * r * r / 2 + 2 * m_h * 0.4 * r * r


def test_finger_inertials_are_the_stated_solids_and_axes_curl_inwards():
    """Pinocchio's reading of the file's inertials (an independent parser) against solid
    aluminium (2700 kg/m^3) of the dimensions the file's comment states."""
    rho = 2700.0
    m_k = rho * math.pi * 0.01**2 * 0.01
    expected = {
        "abduction": ((m_k, m_k * (3e-4 + 1e-4) / 12, m_k * 1e-4 / 2), 0.005),
        "proximal_flexion": (_capsule(rho, 0.009, 0.05), 0.025),
        "distal_flexion": (_capsule(rho, 0.008, 0.04), 0.02),
    }
    model = pin.buildModelFromUrdf(str(u.shipped_urdf("finger")))
    for name, ((mass, ixx, izz), com_z) in expected.items():
        inertia = model.inertias[model.getJointId(name)]
        assert abs(inertia.mass - mass) < 1e-5 * mass
        assert np.abs(inertia.lever - [0.0, 0.0, com_z]).max() < 1e-15
        assert np.abs(inertia.inertia - np.diag([ixx, ixx, izz])).max() < 1e-5 * ixx
    arm = u.finger_arm()
    length = 0.01 + 0.05 + 0.048  # knuckle + proximal + distal to apex
    a = 0.3
    for q, tip in (
        ((0, 0, 0), (0.09, 0, length)),
        ((0, math.pi / 2, 0), (0.09 - 0.098, 0, 0.01)),  # curls to -x
        (
            (0, 0.4, 0.9),
            (
                0.09 - 0.05 * math.sin(0.4) - 0.048 * math.sin(1.3),
                0,
                0.01 + 0.05 * math.cos(0.4) + 0.048 * math.cos(1.3),
            ),
        ),
        ((a, 0, 0), (0.09, -length * math.sin(a), length * math.cos(a))),
    ):
        assert np.abs(u.tip_pose(arm, q).position - tip).max() < 1e-15
    limits = arm.limits
    assert np.all(limits.effort == 1.0) and np.all(limits.velocity == 6.0)


# ---------------------------------------------------------------- the hand
def test_hand_counts_rank_and_scenario_tables():
    import tomllib

    import tomli_w

    from closedchain.analysis.mechanism3d_file import mechanism3d_document, parse_mechanism3d

    assert (MECH.joint_count, MECH.constraint_count, MECH.internal_count, MECH.self_motion_count) == (
        9,
        9,
        3,
        0,
    )
    rotation = cs.Rotation.from_rotvec([0.2, -0.1, 0.4]).as_matrix()
    assert np.linalg.matrix_rank(grasp_matrix_3d(MECH, rotation), tol=1e-9) == 6
    assert internal_names_3d(MECH) == ("tension.thumb-index", "tension.index-middle", "tension.thumb-middle")
    parsed = parse_mechanism3d(tomllib.loads(fh.TOML), source="three_finger_ball.toml")
    assert parsed.joint_names == MECH.joint_names and parsed.object == MECH.object
    for ours, theirs in zip(parsed.arms, MECH.arms):
        assert (ours.urdf, ours.base_link, ours.tip_link) == (theirs.urdf, "palm", "fingertip")
        assert np.abs(np.subtract(ours.base_orientation, theirs.base_orientation)).max() < 1e-15
    for ours, theirs in zip(parsed.grasps, MECH.grasps):
        assert ours.kind == theirs.kind
        assert np.abs(np.subtract(ours.position, theirs.position)).max() < 1e-15
    assert parse_mechanism3d(tomllib.loads(tomli_w.dumps(mechanism3d_document(parsed)))) == parsed


def test_constrained_dynamics_agree_with_pinocchio():
    rng = np.random.default_rng(3)
    states = cs.states(MECH, [fh.SEED] * 3, 3, rng, spread=(0.005, 0.2), nominal=fh.CENTRE)
    robot = p3.pinocchio_model_3d(MECH)
    constraints = p3.grasp_constraints_3d(robot, MECH)
    for state in states:
        tau = rng.uniform(-0.5, 0.5, 9)  # N m, within the effort limit
        ours = constrained_dynamics_3d(MECH, state.q, state.q_dot, tau)
        theirs = p3.constraint_dynamics_3d(MECH, robot, constraints, state.q, state.q_dot, tau)
        assert np.abs(ours.q_ddot - theirs.q_ddot).max() < 1e-8
        assert np.abs(ours.object_acceleration - theirs.object_acceleration).max() < 1e-8
        for a, b in zip(ours.wrenches, theirs.wrenches):
            assert a.shape == (3,) and np.abs(a - b).max() < 1e-8
        assert np.abs(ours.q_ddot).max() > 1.0  # not vacuous


def test_internal_coordinates_are_the_pairwise_squeezes():
    """Three point contacts: G w = 0 leaves forces in the contact plane along the three
    contact-to-contact lines, one magnitude per pair. A squeeze of s between two fingers
    alone reads -s on their member and 0 on the others (E is exact on the null space, not
    only least squares); s per finger towards the centre is s / sqrt(3) along each of the
    two lines at the contact (the bisector of the equilateral triangle's 60 deg angle):
    -s / sqrt(3) on every member. At rest, the static torques of that set-point give back,
    through the dynamics, the contact forces computed by hand: s inwards plus a third of
    the weight upwards (the vertical forces are no squeeze: they read zero)."""
    rotation = axis_rotation((0.0, 0.0, 1.0), 0.4)
    points = [rotation @ np.array(p) for p in fh.grasp_points()]
    e, g = internal_matrix_3d(MECH, rotation), grasp_matrix_3d(MECH, rotation)
    s = 4.0
    for member, (i, j) in enumerate([(0, 1), (1, 2), (0, 2)]):
        line = (points[j] - points[i]) / np.linalg.norm(points[j] - points[i])
        w = np.zeros(9)
        w[3 * i : 3 * i + 3], w[3 * j : 3 * j + 3] = s * line, -s * line  # i pushed to j
        assert np.abs(g @ w).max() < 1e-12
        assert np.abs(e @ w - np.where(np.arange(3) == member, -s, 0.0)).max() < 1e-12
    inward = np.concatenate([-s * p / np.linalg.norm(p) for p in points])
    assert np.abs(e @ inward + s / math.sqrt(3.0)).max() < 1e-12
    weight = np.tile([0.0, 0.0, fh.BALL_MASS * 9.81 / 3], 3)
    assert np.abs(e @ weight).max() < 1e-15
    q = assemble_3d(MECH, fh.CENTRE, rotation, [fh.SEED] * 3)
    motion = constrained_dynamics_3d(MECH, q, np.zeros(9), static_torques_3d(MECH, q, SETPOINT))
    assert np.abs(motion.q_ddot).max() < 1e-9 and np.abs(motion.object_acceleration).max() < 1e-9
    hand = inward * SQUEEZE / s + weight
    assert np.abs(np.concatenate(motion.wrenches) - hand).max() < 1e-9


# ---------------------------------------------------------------- controller and the turn
def test_relative_degrees_and_full_rank_phi(controller):
    assert controller.linearization.relative_degrees == (3,) * 6 + (1,) * 3
    assert [c.name for c in controller.system.channels][6:] == list(internal_names_3d(MECH))
    rng = np.random.default_rng(8)
    for state in cs.states(MECH, [fh.SEED] * 3, 3, rng, spread=(0.005, 0.2), nominal=fh.CENTRE):
        phi = controller.linearization.Phi(np.concatenate([state.q, state.q_dot, rng.uniform(-0.5, 0.5, 9)]))
        singular = np.linalg.svd(phi, compute_uv=False)
        assert singular[-1] > 1e-6 * singular[0], singular


def _errors(run):
    """Worst (centre of mass m, rotation rad, internal N after 0.1 s) over the run."""
    turned = max(chart_angle(r, d) for r, d in zip(run.rotation, run.rotation_desired))
    late = run.time >= 0.1
    return np.array(
        [
            np.abs(run.com - run.com_desired).max(),
            turned,
            np.abs(run.internal - run.internal_desired)[late].max(),
        ]
    )


def test_turn_tracks_within_bounds_and_the_errors_are_the_hold_s(runs):
    """At 1 kHz the ball's centre stays within 5 um of its fixed point, its rotation within
    3e-4 rad (0.017 deg) of the path, the squeeze within 1e-4 N of the set-point after
    0.1 s (the scenario's bounds: about 3 x the measured 0.98 um, 9.2e-5 rad, 1.7e-5 N),
    and it ends turned by 30 deg. The model is exact, so the zero-order hold is the
    errors' only source (the plant's RK4 is O(h^4); 4 substeps change them by < 1e-5
    relative): halving the rate doubles them (measured ratios 1.94, 1.94, 2.00; asserted
    2 within 20 %)."""
    run = runs[PERIODS[0]]
    errors = _errors(run)
    assert np.all(errors < [5e-6, 3e-4, 1e-4]), errors
    assert abs(chart_angle(run.rotation[-1], np.eye(3)) - TURN) < 1e-4
    assert run.closure_error.max() < 1e-10
    ratio = _errors(runs[PERIODS[1]]) / errors
    assert np.all(np.abs(ratio - 2.0) < 0.4), ratio


def test_internal_errors_shrink_by_one_minus_kF_h(controller, runs):
    """e_F = t - t_d follows e_F(0) (1 - k_F h)^k within max|Delta| / k_F (Delta: the change
    of t' over a period at the held u, from the controller's model), tests/test_control3d's
    budget, over the first 0.1 s."""
    h = PERIODS[0]
    run = runs[h]
    count = int(round(0.1 / h))
    error = (run.internal - run.internal_desired)[:count]
    np.testing.assert_allclose(error[0], OFFSET, atol=1e-9)
    k_f = controller.gains.force
    expected = error[0] * (1.0 - k_f * h) ** np.arange(count)[:, None]
    lin, internal = controller.linearization, controller.system.internal
    rates = []
    for q, q_dot, tau in zip(run.theta[:count], run.theta_dot[:count], run.torque[:count]):
        phi, drift, _ = lin.evaluate(np.concatenate([q, q_dot, tau]))
        rates.append((drift[internal], phi[internal]))
    delta = np.array(
        [
            (rates[k + 1][0] + rates[k + 1][1] @ u) - (rates[k][0] + rates[k][1] @ u)
            for k, u in enumerate(run.torque_rate[: count - 1])
        ]
    )
    bound = np.abs(delta).max(axis=0) / k_f + 1e-9 * np.abs(OFFSET).max()  # + rounding
    assert np.all(np.abs(error - expected).max(axis=0) <= bound)
    assert np.all(np.abs(error[-1]) < 1e-3 * np.abs(OFFSET))


def test_turn_stays_within_the_urdf_limits(controller, runs):
    """Before running: every 10 ms of the desired path, the joints that hold the ball there
    (IK from the previous sample) are within the URDF's ranges. In the run: joint angles,
    rates and torques within the URDF's ranges, velocity and effort limits."""
    limits = [np.tile(v, 3) for v in MECH.arms[0].limits]
    q = np.tile(fh.SEED, 3)
    for t in np.arange(0.0, DURATION + 1e-9, 0.01):
        sample = controller.trajectory.sample(t)
        q = assemble_3d(MECH, sample.position, sample.rotation, np.split(q, 3))
        assert np.all((limits[0] < q) & (q < limits[1])), (t, q)
    run = runs[PERIODS[0]]
    assert np.all((limits[0] < run.theta.min(axis=0)) & (run.theta.max(axis=0) < limits[1]))
    assert np.all(np.abs(run.theta_dot).max(axis=0) < limits[2])
    assert np.all(np.abs(run.torque).max(axis=0) < limits[3])
