"""The MuJoCo plant: its MJCF, its dynamics against the reduced model, its force readout, the loop.

MuJoCo's five-bar has links of small mass (``link_mass`` per link, a thin rod)
where the paper's links are massless, and it closes the loop with a soft
(near-rigid) connect constraint. Every comparison with the reduced model
therefore carries two errors, each checked separately below:

* the links' mass: linear in ``link_mass`` (checked by running at 1e-3 and
  1e-2 kg, and 1e-4 kg for the loop), ~1e-4 relative at 1e-3 kg against the 10 kg
  object;
* the constraint's softness: impedance d = 0.9999 leaves ~(1 - d) = 1e-4 of
  the constraint force unsolved at an instant, and the closure drifts by
  ~0.5 um on the paper's paths.

Kinematics for the checks come from tests/_random_states.py (written without
the package's kinematics) where it matters which convention MuJoCo follows.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from closedchain import (Circle, FiveBar, Line, ReducedPlant,  # noqa: E402
                         TrajectoryForceController, simulate)
from closedchain.simulation.mujoco_plant import (INSTALL_MESSAGE, MujocoPlant,  # noqa: E402
                                                 fivebar_mjcf)

from _random_states import ELBOW_SETS, LINK_SETS, jac, make_model, sample_state, tip  # noqa: E402

FORCE_SETPOINT = np.array([1.0, 1.5])   # N, the paper's F_I,d (ConstantForce default)


def full_inertia(m, d) -> np.ndarray:
    """MuJoCo's joint-space mass matrix (nv, nv) (mj_fullM's signature changed in 3.x)."""
    dense = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, dense)
    except TypeError:   # MuJoCo < 3.3: mj_fullM(m, dst, M)
        mujoco.mj_fullM(m, dense, d.qM)
    return dense


def set_state(plant: MujocoPlant, d, theta_L, theta_R, w_L, w_R, phi=0.0):
    """Put the closed-chain state into MjData (phi_dot keeps the object's absolute angle fixed)."""
    qpos, qvel = plant.joint_addresses()
    d.qpos[qpos] = [*theta_L, *theta_R, phi]
    d.qvel[qvel] = [*w_L, *w_R, -(w_L[0] + w_L[1])]


# --------------------------------------------------------------------------- MJCF
@pytest.mark.parametrize("lengths", LINK_SETS)
@pytest.mark.parametrize("elbows", ELBOW_SETS)
def test_mjcf_compiles_and_the_start_is_closed(lengths, elbows):
    """Every link set and assembly mode compiles; qpos0 and the reset state are closed to 1e-12 m.

    Both are computed in double precision from the same lengths (written with
    repr, so the MJCF carries them exactly): the closure then holds to rounding,
    ~1e-15 m. The joints follow the paper's convention: the elbow and tip
    positions MuJoCo computes equal an independent forward kinematics.
    """
    model = make_model(lengths, elbows)
    xml = fivebar_mjcf(model)
    m = mujoco.MjModel.from_xml_string(xml)
    assert (m.nq, m.nv, m.nu, m.neq) == (5, 5, 4, 1)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert np.all(m.dof_damping == 0) and not np.any(m.jnt_limited)
    assert np.allclose(m.opt.gravity, [0.0, -model.gravity, 0.0])
    assert np.allclose(m.actuator_ctrlrange, [[-150.0, 150.0]] * 4)
    plant = MujocoPlant(model)
    d = mujoco.MjData(plant.mj_model)
    mujoco.mj_forward(plant.mj_model, d)            # qpos0: the MJCF's reference pose
    tip_id, obj_id = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)
                      for n in ("right_tip", "object"))
    assert np.linalg.norm(d.site_xpos[tip_id] - d.site_xpos[obj_id]) < 1e-12

    rng = np.random.default_rng(7)
    l0 = model.base_separation
    for _ in range(3):
        theta_L, theta_R, _, _ = sample_state(model, rng)
        data = plant.reset(theta_L, np.zeros(4))
        seen = plant.observe(data)
        assert seen.closure_error < 1e-12
        np.testing.assert_allclose(seen.theta, [*theta_L, *theta_R], atol=1e-12)
        np.testing.assert_allclose(seen.theta_dot, 0.0)
        np.testing.assert_allclose(seen.position, tip((0, 0), model.left_links, theta_L),
                                   atol=1e-12)
        xpos = data.mjdata.xpos
        elbow_l = tip((0, 0), (model.left_links[0], 0.0), theta_L)
        elbow_r = tip((l0, 0), (model.right_links[0], 0.0), theta_R)
        np.testing.assert_allclose(xpos[m.body("left_link2").id, 0:2], elbow_l, atol=1e-12)
        np.testing.assert_allclose(xpos[m.body("right_link2").id, 0:2], elbow_r, atol=1e-12)
        np.testing.assert_allclose(d.site_xpos[tip_id, 2], 0.0)


def test_missing_mujoco_gives_one_line_import_error():
    """Without mujoco the module still imports; constructing the plant says how to install it."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "from closedchain import FiveBar\n"
        "from closedchain.simulation.mujoco_plant import MujocoPlant, fivebar_mjcf\n"
        "assert 'connect' in fivebar_mjcf(FiveBar())\n"
        "try:\n    MujocoPlant(FiveBar())\n"
        "except ImportError as error:\n    print(error)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == INSTALL_MESSAGE


# ------------------------------------------------------------------------ dynamics
def _closure_map(model: FiveBar, plant: MujocoPlant, theta_L, w_L):
    """S = dq/dtheta_L (nv, 2) and S_dot theta_L_dot (nv,) over MuJoCo's dofs.

    Rows theta1, theta2: identity. Rows theta3, theta4: Gamma2^-1 Gamma1 (equal tip
    velocities). Row phi: (-1, -1), the object keeping its absolute angle (a point
    mass's rotation carries no energy, so this choice removes the object's tiny
    inertia exactly). S_dot w: the right arm's joint accelerations at theta_L_ddot =
    0, from Gamma2 a_R + Gamma2_dot w_R = Gamma1_dot w_L.
    """
    _, qvel = plant.joint_addresses()
    theta_R = model.right_angles(theta_L)
    w_R = model.right_rates(theta_L, w_L)
    gamma1, gamma2 = model.Gamma1(theta_L), model.Gamma2(theta_L)
    nv = plant.mj_model.nv
    S = np.zeros((nv, 2))
    S[qvel[0:2]] = np.eye(2)
    S[qvel[2:4]] = np.linalg.solve(gamma2, gamma1)
    S[qvel[4]] = -1.0
    sdot_w = np.zeros(nv)
    sdot_w[qvel[2:4]] = np.linalg.solve(
        gamma2, model.Gamma1_dot(theta_L, w_L) @ w_L
        - model.right_arm.jacobian_rate(theta_R, w_R) @ w_R)
    return S, sdot_w, theta_R, w_R


def _reduced_from_mujoco(model, link_mass, theta_L, w_L):
    """(H, C + G) of MuJoCo's model mapped through the closure: S^T M S, S^T (bias + M S_dot w)."""
    plant = MujocoPlant(model, link_mass=link_mass)
    S, sdot_w, theta_R, w_R = _closure_map(model, plant, theta_L, w_L)
    d = mujoco.MjData(plant.mj_model)
    set_state(plant, d, theta_L, theta_R, w_L, w_R, phi=0.3)
    mujoco.mj_forward(plant.mj_model, d)
    M = full_inertia(plant.mj_model, d)
    return S.T @ M @ S, S.T @ (d.qfrc_bias + M @ sdot_w), S, sdot_w


def _link_bounds(model, S, sdot_w, w_L, plant):
    """Bounds per kg of link mass on |Delta H|_2 and |Delta (C + G)| from the links.

    For an arm with joints q (S_a = dq/dtheta_L, (2, 2)) and reach L_a = la + lb,
    a point of either link moves at most |q_dot|_1 L_a <= sqrt(2) L_a |S_a| per
    unit |theta_L_dot|, and the rod's rotation adds at most 1/12 of that energy:
    each link adds at most (13/12) 2 L_a^2 |S_a|^2 to |H|. Its generalized
    inertia force is bounded by that speed factor times its largest acceleration
    at theta_L_ddot = 0, L_a (sqrt(2) |S_dot w| + 2 |q_dot|^2), and its weight by
    g sqrt(2) L_a |S_a|.
    """
    qvel = plant.joint_addresses()[1]
    bound_h = bound_cg = 0.0
    for rows, links in ((qvel[0:2], model.left_links), (qvel[2:4], model.right_links)):
        reach, s_a = sum(links), np.linalg.norm(S[rows], 2)
        q_dot, q_ddot = S[rows] @ w_L, sdot_w[rows]
        speed = math.sqrt(2.0) * reach * s_a
        bound_h += 2 * (13 / 12) * speed**2
        bound_cg += 2 * ((13 / 12) * speed * reach * (math.sqrt(2.0) * np.linalg.norm(q_ddot)
                                                      + 2.0 * np.linalg.norm(q_dot) ** 2)
                         + model.gravity * speed)
    return bound_h, bound_cg


@pytest.mark.parametrize("lengths", LINK_SETS)
def test_mass_matrix_and_bias_match_the_reduced_model(lengths):
    """S^T M S and S^T (bias + M S_dot w) from MuJoCo equal FiveBar's H and C + G up to the links.

    MuJoCo's M and bias are linear in the link masses (their inertias scale with
    them), so the discrepancy e(m_l) = a m_l + e0 with e0 the massless-link
    mismatch. Measured: e(1e-2) = 10 e(1e-3) to ~1e-13 (relative 1e-11), i.e.
    e0 ~ 1e-14: MuJoCo's massless limit IS the reduced model, and all of the
    discrepancy is the links. Its size is below the (loose, rigorous) bound of
    :func:`_link_bounds` times link_mass: measured 0.5-10 % of the bound,
    |Delta H| up to 5e-3 kg m^2 at 1e-3 kg against H ~ 10-50 kg m^2. The
    intercept tolerance 1e-10 (relative to 1 + |H|) leaves room for rounding in
    the 10x extrapolation; rtol 1e-6 on the linearity likewise.
    """
    rng = np.random.default_rng(11)
    model = make_model(lengths)
    for _ in range(4):
        theta_L, _, w_L, _ = sample_state(model, rng)   # |sin theta2|, |sin theta4| > 0.2
        h_red = model.H(theta_L)
        cg_red = model.C(theta_L, w_L) + model.G(theta_L)
        errors = {}
        for link_mass in (1e-3, 1e-2):
            h_mj, cg_mj, S, sdot_w = _reduced_from_mujoco(model, link_mass, theta_L, w_L)
            errors[link_mass] = (h_mj - h_red, cg_mj - cg_red)
            bound_h, bound_cg = _link_bounds(model, S, sdot_w, w_L, MujocoPlant(model))
            assert np.linalg.norm(h_mj - h_red, 2) <= link_mass * bound_h
            assert np.linalg.norm(cg_mj - cg_red) <= link_mass * bound_cg
        for small, large, scale in zip(errors[1e-3], errors[1e-2], (h_red, cg_red)):
            assert np.linalg.norm(small) > 0.0                      # the links are there...
            intercept = (10.0 * small - large) / 9.0                # ...and nothing else
            assert np.max(np.abs(intercept)) < 1e-10 * (1.0 + np.max(np.abs(scale)))
            np.testing.assert_allclose(large, 10.0 * small, rtol=1e-6, atol=1e-12)


# ---------------------------------------------------------------------- force readout
def _rigid_force(plant: MujocoPlant, d) -> np.ndarray:
    """F on the object (2,) of a RIGID closure with MuJoCo's own M, bias and torques, at rest.

    KKT of M qacc + bias = qfrc_actuator + J^T f, J qacc = 0 (J_dot q_dot = 0 at rest),
    J = J_object - J_right tip (x, y rows), independent of MuJoCo's constraint solver.
    """
    m = plant.mj_model
    point = d.site_xpos[m.site("object").id]
    j_obj, j_tip = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, j_obj, None, point, m.body("object").id)
    mujoco.mj_jac(m, d, j_tip, None, point, m.body("right_link2").id)
    J = (j_obj - j_tip)[0:2]
    kkt = np.block([[full_inertia(m, d), -J.T], [J, np.zeros((2, 2))]])
    rhs = np.concatenate([d.qfrc_actuator - d.qfrc_bias, np.zeros(2)])
    return np.linalg.solve(kkt, rhs)[m.nv:]


@pytest.mark.parametrize("point", [(0.5, 1.2), (0.3, 0.6), (0.8, 1.55)])
def test_static_force_readout(point):
    """At the static torques of the reduced model, MuJoCo's F2 and F1 - F2 are the reduced model's.

    Three sources, separated (link_mass 1e-3 kg):
    * softness: efc_force vs the rigid KKT force of the same MuJoCo model, within
      3e-4 |F| (impedance 0.9999 leaves at most ~1e-4 unsolved; measured 3e-5 to
      5e-5 |F|, independent of the link mass);
    * the links' weight, which the reduced model's torques do not carry: rigid
      KKT F2 minus Gamma2^-T tau_R is linear in link_mass (measured x9.98..x10.01
      from 1e-3 to 1e-2 kg; +/- 2 % allowed, the links also accelerate a little,
      a second-order term);
    * so at 1e-3 kg: |F2 - Gamma2^-T tau_R| and |F1 - F2 - F_I,d| within 0.03 N
      (measured <= 0.012 N: each link weighs 0.01 N, passed through Gamma^-T, plus
      5e-5 of ~50 N).
    """
    model = FiveBar()
    theta_L = model.inverse_kinematics(point)[0:2]
    tau = model.equilibrium_torques(theta_L, FORCE_SETPOINT)
    _, force_2 = model.arm_forces(theta_L, tau)
    link_errors = {}
    for link_mass in (1e-3, 1e-2):
        plant = MujocoPlant(model, link_mass=link_mass)
        data = plant.reset(theta_L, tau)
        seen = plant.observe(data)
        rigid = _rigid_force(plant, data.mjdata)
        assert np.linalg.norm(seen.force_right - rigid) < 3e-4 * np.linalg.norm(rigid)
        link_errors[link_mass] = rigid - force_2
        if link_mass == 1e-3:
            assert np.linalg.norm(seen.force_right - force_2) < 0.03
            assert np.linalg.norm(seen.force_left - seen.force_right - FORCE_SETPOINT) < 0.03
    ratio = np.linalg.norm(link_errors[1e-2]) / np.linalg.norm(link_errors[1e-3])
    assert 9.8 < ratio < 10.2


def test_object_force_balance_uses_mujocos_acceleration():
    """F1 + F2 - m g e_y = m a with a = Gamma1 theta_ddot + Gamma1_dot theta_dot from MuJoCo's qacc.

    Checks the sign of the gravity offset in mj_objectAcceleration (it reports a -
    gravity) at moving states with arbitrary torques: agreement to 1e-9 relative.
    """
    rng = np.random.default_rng(5)
    model = FiveBar()
    plant = MujocoPlant(model)
    qvel = plant.joint_addresses()[1]
    for _ in range(5):
        theta_L, theta_R, w_L, w_R = sample_state(model, rng)
        data = plant.reset(theta_L, rng.uniform(-50, 50, 4))
        set_state(plant, data.mjdata, theta_L, theta_R, w_L, w_R)
        seen = plant.observe(data)
        d = data.mjdata
        accel = jac(model.left_links, theta_L) @ d.qacc[qvel[0:2]] + model.Gamma1_dot(
            theta_L, w_L) @ w_L
        newton = (seen.force_left + seen.force_right) / model.object_mass - [0.0, model.gravity]
        np.testing.assert_allclose(newton, accel, rtol=1e-9, atol=1e-9 * np.abs(accel).max())
        np.testing.assert_allclose(seen.velocity, jac(model.left_links, theta_L) @ w_L, atol=1e-12)


# ------------------------------------------------------------------------ closed loop
_RUNS: dict = {}


def _run(plant_name, case, link_mass=1e-3):
    key = (plant_name, case, link_mass)
    if key not in _RUNS:
        model = FiveBar()
        trajectory, start, duration = {
            "line": (Line((0.1, 0.1), (0.9, 0.1), 1.0), (0.05, 0.05), 1.0),
            "circle": (Circle((0.5, 1.55), 0.25, 2.0), (0.8, 1.55), 2.0),
        }[case]
        plant = (ReducedPlant(model, torque_limit=150.0) if plant_name == "reduced"
                 else MujocoPlant(model, torque_limit=150.0, link_mass=link_mass))
        _RUNS[key] = simulate(plant, TrajectoryForceController(model, trajectory),
                              initial_position=start, duration=duration, control_period=1e-3)
    return _RUNS[key]


def _differences(case, link_mass=1e-3):
    engine, reduced = _run("mujoco", case, link_mass), _run("reduced", case)
    t = engine.time
    position = np.linalg.norm(engine.position - reduced.position, axis=1)
    force = np.linalg.norm(engine.interaction_force - reduced.interaction_force, axis=1)
    return engine, position[t >= 0.5].max(), force[t >= 0.1].max()


@pytest.mark.parametrize("case", ["line", "circle"])
def test_closed_loop_matches_the_reduced_plant(case, tmp_path):
    """The paper's loop on MuJoCo (1 g links) follows the reduced plant.

    Measured (link_mass 1e-3 kg, RK4, h = 0.1 ms): position difference after
    0.5 s 8.1e-6 m (line) and 3.2e-6 m (circle); interaction-force difference
    after 0.1 s 0.098 N and 0.0096 N; closure error <= 5.1e-7 m. The position
    and force differences are the links' mass: they scale linearly with it
    (8.1e-7 m and 0.0097 N on the line at 1e-4 kg, checked below) and do not
    change when the MuJoCo step is halved. Tolerances: 1e-5 m after 0.5 s, when
    the start transient (joint 1 saturated at 150 N m, 8e-5 m apart) has decayed;
    0.5 N after 0.1 s, when the force loop (300 1/s) has settled; 1e-5 m on the
    closure, twenty times the soft constraint's measured drift.
    """
    engine, position, force = _differences(case)
    assert engine.success, engine.message
    assert engine.reports_closure and engine.closure_error.shape == engine.time.shape
    assert position < 1e-5
    assert force < 0.5
    assert np.max(engine.closure_error) < 1e-5
    assert np.max(engine.closure_error) > 0.0             # enforced numerically, so not exact

    path = tmp_path / "timeseries.csv"
    engine.write_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert header[-1] == "closure_error"
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, -1], engine.closure_error, rtol=1e-9, atol=1e-18)
    reduced_header = _run("reduced", case).columns
    assert "closure_error" not in reduced_header


def test_closed_loop_difference_is_the_links_mass():
    """Ten times lighter links, ten times closer to the reduced plant (line, to +/- 30 %)."""
    _, position_3, force_3 = _differences("line", 1e-3)
    _, position_4, force_4 = _differences("line", 1e-4)
    assert 7.0 < position_3 / position_4 < 13.0
    assert 7.0 < force_3 / force_4 < 13.0


def test_an_unstable_step_is_reported_not_reset_silently(tmp_path, monkeypatch):
    """MuJoCo resets the data when the state blows up (|qvel| > 1e10); the plant reports it instead."""
    monkeypatch.chdir(tmp_path)     # MuJoCo writes its warning to MUJOCO_LOG.TXT in the cwd
    model = FiveBar()
    plant = MujocoPlant(model)
    theta_L = model.inverse_kinematics((0.5, 1.2))[0:2]
    data = plant.reset(theta_L, model.equilibrium_torques(theta_L, FORCE_SETPOINT))
    plant.step(data, np.zeros(4), 1e-3)
    plant.observe(data)                                     # a healthy period reads fine
    data.mjdata.qvel[plant.joint_addresses()[1][0]] = 1e11
    plant.step(data, np.zeros(4), 1e-3)
    with pytest.raises(FloatingPointError, match="unstable"):
        plant.observe(data)
