"""The Pinocchio plant: model construction, constrained dynamics, and the closed loop.

Pinocchio simulates the five-bar as a tree (left arm carrying the object, right
arm) closed by a rigid point constraint, with thin-rod links of small mass
``link_mass``; the reduced model (FiveBar, eq. (4)) has massless links. The two
must therefore agree up to terms of first order in link_mass / object_mass,
which is what the tolerances below scale with.

Scale of the link-mass terms: a link adds at most m_l l^2 to the joint-space
inertia and m_l g l to the gravity torques, against m l^2 and m g l from the
object (m = object_mass), i.e. a relative m_l / m. Mapping joint torques through
the arm Jacobians amplifies this by at most cond(Gamma)^2 ~ 1 / sin^2(elbow)
<= 25 for the sampled states (|sin theta2|, |sin theta4| > 0.2). The bound used
is 50 m_l / m relative, twice that; the measured worst case over the 48 states
is 16 m_l / m for accelerations and 6.2 m_l / m for F2.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from _random_states import ELBOW_SETS, LINK_SETS, make_model, sample_state  # noqa: E402

from closedchain import (Circle, FiveBar, Line, ReducedPlant,  # noqa: E402
                         TrajectoryForceController, simulate)
from closedchain.simulation.pinocchio_plant import (  # noqa: E402
    OBJECT_FRAME, RIGHT_TIP_FRAME, PinocchioPlant, closure_constraint, fivebar_pinocchio_model)
from closedchain.simulation.plant import saturated_torque  # noqa: E402

#: Relative first-order link-mass bound (see the module docstring): |error| <= K m_l / m * scale.
K_LINK = 50.0
LINK_MASSES = (1e-3, 1e-2)
STATES_PER_CASE = 4      # 3 link sets x 4 assembly modes x 4 = 48 states


def _states(model, rng, n):
    """n random consistent states (q (4,), v (4,)) and torques (4,) in [-100, 100] N m."""
    for _ in range(n):
        theta_L, theta_R, w_L, w_R = sample_state(model, rng)
        yield (np.concatenate([theta_L, theta_R]), np.concatenate([w_L, w_R]),
               rng.uniform(-100.0, 100.0, 4))


def _at(plant, q, v, tau):
    """Plant data placed at an arbitrary consistent state (q, v) with torque state tau."""
    data = plant.reset(q[0:2], tau)
    data.q, data.v = q.copy(), v.copy()
    return data


# ----------------------------------------------------------------- the model
@pytest.mark.parametrize("lengths", LINK_SETS)
@pytest.mark.parametrize("elbows", ELBOW_SETS)
def test_model_builds_and_matches_forward_kinematics(lengths, elbows):
    model = make_model(lengths, elbows)
    plant = PinocchioPlant(model)
    robot = fivebar_pinocchio_model(model)
    assert (robot.nq, robot.nv) == (4, 4)
    assert [robot.names[i] for i in range(1, 5)] == ["theta1", "theta2", "theta3", "theta4"]
    assert list(robot.idx_qs[1:5]) == [0, 1, 2, 3]
    # Mass: four links of 1e-3 kg plus the object.
    assert sum(inertia.mass for inertia in robot.inertias) == pytest.approx(
        model.object_mass + 4e-3, rel=1e-14)
    np.testing.assert_array_equal(robot.gravity.linear, [0.0, -model.gravity, 0.0])

    theta_L = model.inverse_kinematics(_point(model))[0:2]
    data = plant.reset(theta_L, np.zeros(4))
    theta = model.inverse_kinematics(model.object_position(theta_L))
    np.testing.assert_array_equal(data.q[0:2], theta_L)      # the given angles, exactly
    np.testing.assert_array_equal(data.q[2:4], theta[2:4])   # the right arm by the chain's IK
    np.testing.assert_allclose(theta[0:2], theta_L, rtol=0, atol=1e-12)   # IK round trip
    np.testing.assert_array_equal(data.v, np.zeros(4))
    seen = plant.observe(data)
    # The IK closes the loop up to rounding (~1e-16 m on lengths ~1 m).
    assert seen.closure_error < 1e-12

    pdata = robot.createData()
    pin.forwardKinematics(robot, pdata, data.q)
    pin.updateFramePlacements(robot, pdata)
    left = model.left_arm.joint_positions(theta[0:2])     # base, elbow, tip
    right = model.right_arm.joint_positions(theta[2:4])
    world = {"elbow L": pdata.oMi[2].translation, "elbow R": pdata.oMi[4].translation,
             "base R": pdata.oMi[3].translation,
             "object": pdata.oMf[robot.getFrameId(OBJECT_FRAME)].translation,
             "tip R": pdata.oMf[robot.getFrameId(RIGHT_TIP_FRAME)].translation}
    expected = {"elbow L": left[1], "elbow R": right[1], "base R": right[0], "object": left[2],
                "tip R": right[2]}
    for name, position in world.items():
        # A few rounded products of lengths ~1 m: agreement to 1e-12 m.
        np.testing.assert_allclose(position[0:2], expected[name], rtol=0, atol=1e-12, err_msg=name)
        assert position[2] == 0.0
    np.testing.assert_allclose(seen.position, left[2], rtol=0, atol=1e-12)


def _point(model):
    """A reachable object position well inside both arms' reach (the arms' common mid-reach)."""
    l0 = model.base_separation
    (l1, l2), (l3, l4) = model.left_links, model.right_links
    r_left, r_right = 0.5 * (abs(l1 - l2) + l1 + l2), 0.5 * (abs(l3 - l4) + l3 + l4)
    # Intersection (upper) of the circles of radius r_left about (0, 0) and r_right about (l0, 0).
    x = (r_left**2 - r_right**2 + l0**2) / (2.0 * l0)
    return np.array([x, np.sqrt(r_left**2 - x**2)])


# ---------------------------------------------------- constrained dynamics
def test_constraint_force_acts_on_the_object_in_world_axes():
    """Pinocchio's own equations of motion fix the sign and frame of contact_force.

    M a + nle - tau = J_obj^T f - J_tip^T f (x-y rows of the LOCAL_WORLD_ALIGNED point
    Jacobians) holds with f = the plant's F2: the constraint pushes the object with +F2
    and the right tip with -F2, in world axes. With reference_frame LOCAL the same force
    comes back in the object frame, rotated by theta1 + theta2.
    """
    model = make_model(LINK_SETS[1], (-1, 1))
    plant = PinocchioPlant(model)
    robot = fivebar_pinocchio_model(model)
    local = pin.StdVec_RigidConstraintModel()
    local.append(closure_constraint(robot, reference_frame="LOCAL"))
    local_datas = pin.StdVec_RigidConstraintData()
    local_datas.append(local[0].createData())
    local_data = robot.createData()
    pin.initConstraintDynamics(robot, local_data, local, local_datas)
    rng = np.random.default_rng(3)
    for q, v, tau in _states(model, rng, 5):
        data = _at(plant, q, v, tau)
        a, force = plant.constrained_dynamics(data, q, v, tau)
        check = robot.createData()
        mass_matrix = pin.crba(robot, check, q)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        nle = pin.nonLinearEffects(robot, check, q, v)
        pin.computeJointJacobians(robot, check, q)
        pin.updateFramePlacements(robot, check)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        j_obj = pin.getFrameJacobian(robot, check, robot.getFrameId(OBJECT_FRAME), world)[0:2]
        j_tip = pin.getFrameJacobian(robot, check, robot.getFrameId(RIGHT_TIP_FRAME), world)[0:2]
        residual = mass_matrix @ a + nle - tau - (j_obj - j_tip).T @ force
        # Rounding of terms up to ~|tau| = 100 N m and a proximal solution converged to
        # 1e-10 N: 1e-8 N m.
        np.testing.assert_allclose(residual, 0.0, atol=1e-8)

        settings = pin.ProximalSettings(1e-10, 1e-10, 1e-8, 10)
        a_local = pin.constraintDynamics(robot, local_data, q, v, tau, local, local_datas,
                                         settings).copy()
        np.testing.assert_allclose(a_local, a, rtol=1e-9, atol=1e-9)
        rotation = check.oMf[robot.getFrameId(OBJECT_FRAME)].rotation
        np.testing.assert_allclose(rotation[0:2, 0:2].T @ force,
                                   local_datas[0].contact_force.linear[0:2], rtol=1e-9, atol=1e-9)
        assert local_datas[0].contact_force.linear[2] == 0.0   # the redundant z row


@pytest.mark.parametrize("lengths", LINK_SETS)
def test_constrained_dynamics_match_reduced_model_to_first_order_in_link_mass(lengths):
    """Accelerations and F2 agree with eq. (4) and arm statics up to O(link_mass).

    Bound: K_LINK m_l / m relative (module docstring), on the scales |theta_L_ddot| +
    g / l_min (link gravity gives errors ~ m_l g / (m l) even at zero acceleration) and
    |F2| + m g. Linear scaling: going from m_l = 1e-3 to 1e-2 multiplies the error by 10,
    up to the second-order terms (K m_l / m <= 0.05 relative); measured 9.86 to 10.02.
    """
    rng = np.random.default_rng(11)
    for elbows in ELBOW_SETS:
        model = make_model(lengths, elbows)
        plants = {m_l: PinocchioPlant(model, link_mass=m_l) for m_l in LINK_MASSES}
        for q, v, tau in _states(model, rng, STATES_PER_CASE):
            theta_L, w_L = q[0:2], v[0:2]
            a_ref = model.joint_acceleration(theta_L, w_L, tau)
            f1_ref, f2_ref = model.arm_forces(theta_L, tau)
            scale_a = np.linalg.norm(a_ref) + model.gravity / min(lengths)
            scale_f = np.linalg.norm(f2_ref) + model.object_mass * model.gravity
            errors = {}
            for m_l, plant in plants.items():
                data = _at(plant, q, v, tau)
                a, force = plant.constrained_dynamics(data, q, v, tau)
                bound = K_LINK * m_l / model.object_mass
                error_a = np.linalg.norm(a[0:2] - a_ref)
                error_f = np.linalg.norm(force - f2_ref)
                assert error_a < bound * scale_a, (m_l, error_a, scale_a)
                assert error_f < bound * scale_f, (m_l, error_f, scale_f)
                # F1 = m a_obj + m g e_y - F2 from Pinocchio's object acceleration: same order.
                seen = plant.observe(data)
                f1_error = np.linalg.norm(seen.force_left - f1_ref)
                assert f1_error < bound * (np.linalg.norm(f1_ref) + scale_f), (m_l, f1_error)
                np.testing.assert_allclose(seen.force_right, force, rtol=0, atol=1e-9)
                errors[m_l] = (error_a, error_f)
            ratio = np.array(errors[1e-2]) / np.array(errors[1e-3])
            assert np.all((ratio > 9.0) & (ratio < 11.0)), ratio


def test_observation_kinematics_and_newton():
    """observe(): joint state as stored, object motion equals FiveBar's, F1 + F2 = m (a + g e_y)."""
    model = FiveBar()
    plant = PinocchioPlant(model)
    rng = np.random.default_rng(5)
    for q, v, tau in _states(model, rng, 5):
        data = _at(plant, q, v, tau)
        seen = plant.observe(data)
        np.testing.assert_array_equal(seen.theta, q)
        np.testing.assert_array_equal(seen.theta_dot, v)
        np.testing.assert_array_equal(seen.torque, tau)
        # Exact kinematics in both: rounding only.
        np.testing.assert_allclose(seen.position, model.object_position(q[0:2]), atol=1e-12)
        np.testing.assert_allclose(seen.velocity, model.object_velocity(q[0:2], v[0:2]),
                                   atol=1e-12)
        a, force = plant.constrained_dynamics(data, q, v, tau)
        gamma = model.Gamma1(q[0:2])
        p_ddot = gamma @ a[0:2] + model.Gamma1_dot(q[0:2], v[0:2]) @ v[0:2]
        np.testing.assert_allclose(seen.force_left + seen.force_right,
                                   model.object_mass * (p_ddot + [0.0, model.gravity]),
                                   rtol=1e-10, atol=1e-9)
        assert seen.closure_error < 1e-12


def test_step_integrates_and_saturates_the_torque_state():
    model = FiveBar()
    plant = PinocchioPlant(model, torque_limit=150.0)
    theta = model.inverse_kinematics([0.5, 1.2])[0:2]
    tau0 = model.equilibrium_torques(theta, [1.0, 1.5])
    data = plant.reset(theta, tau0)
    # Static torques hold the object: after 0.1 s at u = 0 it has moved by only the
    # link-mass effects (the links' weight, ~1e-2 N, is not in the reduced model's
    # equilibrium): ~ g m_l / m t^2 / 2 ~ 5e-6 m; bound 1e-4 m.
    for _ in range(100):
        plant.step(data, np.zeros(4), 1e-3)
    np.testing.assert_array_equal(data.tau, tau0)
    assert np.linalg.norm(plant.observe(data).position - [0.5, 1.2]) < 1e-4
    u = np.array([1e6, -1e6, 2e3, -2e3])
    before = data.tau.copy()
    plant.step(data, u, 1e-3)
    np.testing.assert_array_equal(data.tau, saturated_torque(before, u, 1e-3, 150.0))
    assert data.tau[0] == 150.0 and data.tau[1] == -150.0


def test_missing_pinocchio_raises_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)   # makes `import pinocchio` fail
    with pytest.raises(ImportError, match=r"Pinocchio is not installed: pip install "
                                          r"'closedchain\[pinocchio\]'"):
        PinocchioPlant(FiveBar())


# ------------------------------------------------------------- closed loop
_RUNS: dict = {}

LINE = (Line((0.1, 0.1), (0.9, 0.1), 1.0), (0.05, 0.05), 1.0)
CIRCLE = (Circle((0.5, 1.55), 0.25, 2.0), (0.8, 1.55), 2.0)


def _run(case, plant_kind, link_mass=1e-3):
    key = (case, plant_kind, link_mass)
    if key not in _RUNS:
        trajectory, start, duration = {"line": LINE, "circle": CIRCLE}[case]
        model = FiveBar()
        plant = (PinocchioPlant(model, torque_limit=150.0, link_mass=link_mass)
                 if plant_kind == "pinocchio" else ReducedPlant(model, torque_limit=150.0))
        _RUNS[key] = simulate(plant, TrajectoryForceController(model, trajectory),
                              initial_position=start, duration=duration, control_period=1e-3)
    return _RUNS[key]


@pytest.mark.parametrize("case", ["line", "circle"])
def test_closed_loop_matches_reduced_plant(case):
    """The paper's runs on Pinocchio agree with the reduced plant.

    The controller's model has massless links; the plant's links (1e-3 kg each) add
    unmodelled inertia and weight, which the loop (no integral action) leaves as a small
    offset. Measured: line 8.1e-6 m (at t = 1 s, the line's stop) and 0.098 N; circle
    3.2e-6 m and 0.0096 N; closure error 4e-12 m (line), 5e-13 m (circle). These scale
    linearly with the link mass (next test), so they are the links' physics, not integration
    error. Tolerances: 1e-5 m after 0.5 s, 0.5 N after the 0.1 s force transient, 1e-5 m
    closure (Baumgarte w = 100 rad/s holds it ~6 orders below).
    """
    pinocchio_run, reduced_run = _run(case, "pinocchio"), _run(case, "reduced")
    assert pinocchio_run.success and reduced_run.success
    assert pinocchio_run.reports_closure and not reduced_run.reports_closure
    t = pinocchio_run.time
    np.testing.assert_array_equal(t, reduced_run.time)
    position_gap = np.linalg.norm(pinocchio_run.position - reduced_run.position, axis=1)
    force_gap = np.linalg.norm(pinocchio_run.interaction_force - reduced_run.interaction_force,
                               axis=1)
    assert position_gap[t >= 0.5].max() < 1e-5
    assert force_gap[t >= 0.1].max() < 0.5
    assert pinocchio_run.closure_error.max() < 1e-5
    # Both plants still do what the paper claims: on the path, forces at the set-point.
    assert pinocchio_run.position_error[t >= 0.5].max() < 1e-3
    assert pinocchio_run.force_error[t >= 0.1].max() < 0.5


def test_closed_loop_gap_scales_with_link_mass():
    """Line run with 1e-4 kg links: the gap to the reduced plant shrinks 10x (measured 9.99x)."""
    reduced = _run("line", "reduced")
    gaps = []
    for link_mass in (1e-3, 1e-4):
        run = _run("line", "pinocchio", link_mass)
        assert run.success
        gaps.append(np.linalg.norm(run.position - reduced.position, axis=1)[run.time >= 0.5].max())
    # First order in m_l / m ~ 1e-4: the ratio is 10 to well within 10 %.
    assert 9.0 < gaps[0] / gaps[1] < 11.0, gaps


def test_write_csv_has_closure_error_column(tmp_path):
    run = _run("circle", "pinocchio")
    path = tmp_path / "timeseries.csv"
    run.write_csv(path)
    with open(path) as handle:
        header = handle.readline().strip().split(",")
    assert header[-1] == "closure_error"
    assert header == run.columns
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (len(run.time), len(header))
    # Written with %.10g: ten significant digits.
    np.testing.assert_allclose(table[:, -1], run.closure_error, rtol=1e-9, atol=0)
    assert np.all(table[:, -1] < 1e-5)
