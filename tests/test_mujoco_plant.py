"""The MuJoCo plant of any planar chain: its MJCF, its start, its wrench readout, its
dynamics against the reduced model, and the paper's loop.

MuJoCo closes every grasp with a soft (near-rigid) equality, so each comparison with the
reduced model (``ReducedPlant`` of the SAME mechanism the engine simulates, link masses
included: exact physics on both sides) carries the constraint's softness:

* at an instant the solver delivers all but ~(1 - d) = 1e-4 of the rigid constraint force
  (up to ~4x that where MuJoCo's diagonal estimate of the Delassus matrix, taken at the
  compile pose q = 0, is off): seen on the first samples after a reset, before the
  constraint has taken up its deflection (time constant 5 timesteps = 0.5 ms);
* once settled, the force is the rigid one up to the constraint's lag and RK4's error on
  the stiff constraint mode (module docstring of mujoco_plant: < 1e-4 relative here);
* the closure opens by the deflection: < 1 um (largest on the five-bar's 1 g links).

Kinematics and dynamics for the checks come from closedchain.model (verified against an
independent KKT model and Pinocchio in test_chain_dynamics_independent.py).
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from _mechanisms import CASES  # noqa: E402
from _engine_cases import LIMIT, run, start_at, torque_rate, wrap  # noqa: E402

from closedchain import FiveBar, Line, ReducedPlant, TrajectoryForceController, simulate  # noqa: E402
from closedchain.errors import ParameterError  # noqa: E402
from closedchain.model.closure import Chart  # noqa: E402
from closedchain.model.dynamics import constrained_dynamics  # noqa: E402
from closedchain.model.internal import grasp_matrix  # noqa: E402
from closedchain.model.mechanism import GraspKind, RigidObject  # noqa: E402
from closedchain.model.planar import ArmState, object_terms  # noqa: E402
from closedchain.simulation.mujoco_plant import (  # noqa: E402
    INSTALL_MESSAGE,
    MujocoPlant,
    mechanism_mjcf,
)
from closedchain.simulation.plant import saturated_torque  # noqa: E402
from closedchain.simulation.plants import make_plant  # noqa: E402


@functools.lru_cache(maxsize=None)
def plant_of(name: str) -> MujocoPlant:
    return MujocoPlant(CASES[name][0](), torque_limit=LIMIT)


def start(name: str):
    """:func:`_engine_cases.start_at` on this file's plant of the case."""
    return start_at(plant_of(name).model, name)


@functools.lru_cache(maxsize=None)
def open_loop(name: str):
    """(engine, reduced) observations of the same 100 ms open-loop run."""
    mech, q, pose, tau = start(name)
    u = torque_rate(name, mech)
    reduced = ReducedPlant(mech, torque_limit=LIMIT, substeps=10)  # RK4 at 0.1 ms
    return run(plant_of(name), q, pose, tau, u), run(reduced, q, pose, tau, u)


def worst(a, b, get, wrapped=False) -> float:
    return max(
        float(np.max(np.abs(wrap(get(x) - get(y)) if wrapped else get(x) - get(y)))) for x, y in zip(a, b)
    )


# ------------------------------------------------------------------------------ MJCF
@pytest.mark.parametrize("name", list(CASES))
def test_mjcf_layout_and_masses(name):
    """One hinge per joint, slides (and a hinge) for the object, one equality per grasp
    (weld for rigid, connect for pin), one motor per joint; the bodies carry exactly the
    plant's mechanism's masses (the geoms none); contacts off."""
    plant = plant_of(name)
    mech, m = plant.model, plant.mj_model
    size = mech.object.pose_size
    assert (m.nq, m.nv, m.nu, m.neq) == (mech.joint_count + size,) * 2 + (mech.joint_count, len(mech.grasps))
    kinds = [
        mujoco.mjtEq.mjEQ_WELD if g.kind is GraspKind.RIGID else mujoco.mjtEq.mjEQ_CONNECT
        for g in mech.grasps
    ]
    assert list(m.eq_type) == kinds
    assert np.all(m.eq_objtype == mujoco.mjtObj.mjOBJ_SITE)
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert np.all(m.dof_damping == 0) and not np.any(m.jnt_limited)
    np.testing.assert_allclose(m.opt.gravity, [0.0, -mech.gravity, 0.0])
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-LIMIT, LIMIT]] * mech.joint_count)
    links = sum(link.mass for arm in mech.arms for link in arm.links)
    assert np.sum(m.body_mass) == pytest.approx(links + mech.object.mass, rel=1e-14)
    for arm in mech.arms:
        for k, link in enumerate(arm.links):
            body = m.body(f"{arm.name}.{k + 1}").id
            assert m.body_mass[body] == link.mass
            np.testing.assert_allclose(m.body_ipos[body][:2], link.com, atol=1e-15)
            assert m.body_inertia[body][2] == pytest.approx(link.inertia, rel=1e-12)


def test_massless_links_get_the_link_mass_floor():
    """The five-bar's massless links become 1 g thin rods (the plant's model says so); heavy
    links keep their own mass."""
    five = MujocoPlant(FiveBar(), link_mass=1e-3).model
    for arm in five.arms:
        for link in arm.links:
            assert link.mass == 1e-3
            assert link.inertia == pytest.approx(1e-3 * link.length**2 / 12.0, rel=1e-15)
            assert link.com == (link.length / 2.0, 0.0)
    heavy = plant_of("heavy_five_bar").model
    assert heavy == CASES["heavy_five_bar"][0]()


@pytest.mark.parametrize("name", list(CASES))
def test_reset_is_the_given_configuration_at_rest(name):
    """qpos = (q, pose) exactly, qvel = 0; the tips and grasp frames MuJoCo computes are the
    model's forward kinematics (a few rounded products of lengths <= 1 m: 1e-12 m), so
    the closure holds to rounding."""
    plant = plant_of(name)
    mech, q, pose, tau = start(name)
    data = plant.reset(q, pose, tau)
    seen = plant.observe(data)
    np.testing.assert_array_equal(seen.theta, q)
    np.testing.assert_array_equal(seen.pose, pose)
    assert not np.any(seen.theta_dot) and not np.any(seen.pose_dot)
    np.testing.assert_array_equal(seen.torque, tau)
    assert seen.closure_error < 1e-12
    d, m = data.mjdata, plant.mj_model
    for arm in mech.arms:
        st = ArmState(arm, q[mech.joint_slice(arm.name)])
        site = m.site(f"{arm.name}.tip").id
        np.testing.assert_allclose(d.site_xpos[site][:2], st.tip, atol=1e-12)
        assert d.site_xpos[site][2] == 0.0
        xmat = d.site_xmat[site]
        assert math.atan2(xmat[3], xmat[0]) == pytest.approx(float(wrap(st.tip_angle)), abs=1e-12)


def test_reset_rejects_an_open_configuration():
    mech, q, pose, tau = start("dual_arm_box")
    with pytest.raises(ParameterError, match="does not close the chain"):
        plant_of("dual_arm_box").reset(q + 1e-3, pose, tau)


def test_missing_mujoco_gives_one_line_import_error():
    """Without mujoco the module imports and writes MJCF; building the plant says how to
    install it."""
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "from closedchain import FiveBar\n"
        "from closedchain.simulation.mujoco_plant import MujocoPlant, mechanism_mjcf\n"
        "assert 'connect' in mechanism_mjcf(FiveBar())\n"
        "try:\n    MujocoPlant(FiveBar())\n"
        "except ImportError as error:\n    print(error)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == INSTALL_MESSAGE
    with pytest.raises(ParameterError, match="integrator"):
        mechanism_mjcf(FiveBar(), integrator="Verlet")


# ------------------------------------------------------------------- wrench readout
@pytest.mark.parametrize("name", list(CASES))
def test_wrenches_balance_the_object_with_mujocos_acceleration(name):
    """Sign and frame of the readout: sum_i G_i w_i = M_o x_o'' + h_o (the model's grasp
    matrix and object terms) with x_o'' MuJoCo's own object acceleration, at moving states
    and arbitrary torques. The object's joints carry no actuator, so this is MuJoCo's
    equation of motion for them read through our wrenches: rounding only (1e-9 relative
    to the largest generalized force). Also: a connect row along z and a weld's z, x-
    and y-rotation rows carry exactly zero force, and a pin on a rigid object transmits
    no moment (its generalized force about the object hinge is (R r) x f)."""
    plant = plant_of(name)
    mech, q, pose, _ = start(name)
    chart, rng = Chart(mech), np.random.default_rng(3)
    for _ in range(3):
        rates = rng.standard_normal(chart.size)
        q_dot, pose_dot = (np.array(v, dtype=float) for v in chart.rates(q, pose, rates))
        data = plant.reset(q, pose, 5.0 * rng.standard_normal(mech.joint_count))
        dofs, pose_dofs = plant.dof_addresses
        data.mjdata.qvel[dofs], data.mjdata.qvel[pose_dofs] = q_dot, pose_dot
        seen = plant.observe(data)
        _, accel = plant.accelerations(data)
        m_o, h_o = object_terms(mech.object, pose, pose_dot, mech.gravity)
        newton = np.asarray(m_o) @ accel + np.asarray(h_o)
        balance = np.asarray(grasp_matrix(mech, pose)) @ seen.wrenches
        np.testing.assert_allclose(balance, newton, atol=1e-9 * (1 + np.abs(newton).max()))
        d = data.mjdata
        rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        for k, grasp in enumerate(mech.grasps):
            force = d.efc_force[rows & (d.efc_id == k)]
            idle = [2, 3, 4] if grasp.kind is GraspKind.RIGID else [2]
            assert np.all(force[idle] == 0.0), force
            if isinstance(mech.object, RigidObject) and grasp.kind is GraspKind.PIN:
                jac = d.efc_J[: d.nefc * plant.mj_model.nv].reshape(d.nefc, -1)
                general = jac[rows & (d.efc_id == k)][:, pose_dofs].T @ force
                lever = d.site_xpos[plant.mj_model.site(f"object@{grasp.arm}").id][:2] - pose[:2]
                assert general[2] == pytest.approx(
                    lever[0] * general[1] - lever[1] * general[0], abs=1e-12 * (1 + abs(general).max())
                )


@pytest.mark.parametrize("name", list(CASES))
def test_static_hold(name):
    """At the static torques of the plant's mechanism the wrenches are the model's
    constrained_dynamics wrenches and nothing moves.

    At the reset: within 1e-3 of the largest wrench (the impedance's ~1e-4 at an instant,
    times up to ~4 for MuJoCo's diagonal estimate; measured 1.9e-5 (heavy five-bar) to
    3.6e-4 (biped)). After 10 ms (20 time constants) at u = 0: within 1e-6 (measured
    <= 1.1e-7, the five-bar); the object has moved < 1e-8 m and the joints < 1e-6 m / the
    shortest link (both the closure's deflection, measured 3e-9 m and 4e-7 m/m);
    accelerations < 1e-5 g / shortest link (measured <= 6e-8 of it)."""
    plant = plant_of(name)
    mech, q, pose, tau = start(name)
    _, expected = constrained_dynamics(mech, q, np.zeros_like(q), tau)
    expected = np.concatenate(expected)
    scale = np.abs(expected).max()
    shortest = min(link.length for arm in mech.arms for link in arm.links)
    data = plant.reset(q, pose, tau)
    assert np.abs(plant.observe(data).wrenches - expected).max() < 1e-3 * scale
    for _ in range(10):
        plant.step(data, np.zeros_like(tau), 1e-3)
    seen = plant.observe(data)
    assert np.abs(seen.wrenches - expected).max() < 1e-6 * scale
    assert np.abs(seen.pose - pose).max() < 1e-8
    assert np.abs(seen.theta - q).max() * shortest < 1e-6
    for accel in plant.accelerations(data):
        assert np.abs(accel).max() < 1e-5 * mech.gravity / shortest


# ----------------------------------------------------------------- open loop
@pytest.mark.parametrize("name", list(CASES))
def test_open_loop_matches_the_reduced_plant(name):
    """100 ms of a fixed torque rate from rest: MuJoCo follows the reduced plant of the same
    mechanism (RK4 at 0.1 ms on both; the object moves 0.9-24 mm, the wrenches change by
    0.07-140 N, joints reach 0.5-6 rad/s).

    Wrenches: within 1e-4 of the largest after 5 ms (10 constraint time constants; measured
    2.7e-5 of it on the redundant box at 6 rad/s - the RK4 error on the stiff constraint
    mode ~ (timestep / timeconst)^4 |q'|^2 - and <= 1.2e-6 elsewhere), within 1e-3 from the
    reset on (the first samples' impedance deficit, as in test_static_hold; measured
    <= 3e-4, the biped). Object pose: < 1e-7 m (measured
    <= 1.3e-8 m). Joints (wrapped: the reduced plant's inverse kinematics wraps them):
    < 5e-6 rad (measured 1e-6 rad on the five-bar, whose 1 g links follow the deflected
    closure, <= 1.2e-7 rad elsewhere). Closure: < 1e-6 m (measured 8e-7 m on the five-bar's
    light arms, <= 3e-8 m elsewhere) and > 0 (it is enforced numerically).
    """
    engine, reduced = open_loop(name)
    scale = max(np.abs(o.wrenches).max() for o in reduced)
    assert worst(engine[5:], reduced[5:], lambda o: o.wrenches) < 1e-4 * scale
    assert worst(engine, reduced, lambda o: o.wrenches) < 1e-3 * scale
    assert worst(engine, reduced, lambda o: o.pose) < 1e-7
    assert worst(engine, reduced, lambda o: o.theta, wrapped=True) < 5e-6
    closure = [o.closure_error for o in engine]
    assert 0.0 < max(closure) < 1e-6
    moved = max(np.abs(o.pose - reduced[0].pose).max() for o in reduced)
    assert moved > 5e-4  # the comparison is not of two resting chains


def test_step_integrates_and_saturates_the_torque_state():
    """The torque state is the saturating integrator exactly, per joint limit."""
    mech, q, pose, tau = start("dual_arm_box")
    limits = tuple(float(v) for v in np.linspace(20.0, 30.0, mech.joint_count))
    plant = MujocoPlant(mech, torque_limit=limits)
    data = plant.reset(q, pose, tau)
    u = np.array([1e6, -1e6, 0.0, 2e3, -2e3, 0.0])
    plant.step(data, u, 1e-3)
    np.testing.assert_array_equal(data.tau, saturated_torque(tau, u, 1e-3, np.array(limits)))
    assert data.tau[0] == limits[0] and data.tau[1] == -limits[1]
    np.testing.assert_array_equal(plant.observe(data).torque, data.tau)
    np.testing.assert_allclose(data.mjdata.ctrl, data.tau)  # the observed state's torque


def test_an_unstable_step_is_reported_not_reset_silently(tmp_path, monkeypatch):
    """MuJoCo resets the data when the state blows up (|qvel| > 1e10); the plant reports it."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the cwd
    plant = plant_of("five_bar")
    _, q, pose, tau = start("five_bar")
    data = plant.reset(q, pose, tau)
    plant.step(data, np.zeros(4), 1e-3)
    plant.observe(data)
    data.mjdata.qvel[plant.dof_addresses[0][0]] = 1e11
    plant.step(data, np.zeros(4), 1e-3)
    with pytest.raises(FloatingPointError, match="unstable"):
        plant.observe(data)


# ------------------------------------------------------------------------ closed loop
@functools.lru_cache(maxsize=None)
def paper_line(kind: str, link_mass: float = 1e-3):
    """The paper's line for 0.2 s on a plant of the paper's five-bar (controller: massless
    links, as in the paper)."""
    plant = make_plant(kind, FiveBar(), torque_limit=150.0, link_mass=link_mass)
    controller = TrajectoryForceController(FiveBar(), Line((0.1, 0.1), (0.9, 0.1), 1.0))
    return simulate(plant, controller, initial_position=(0.05, 0.05), duration=0.2, control_period=1e-3)


def test_closed_loop_follows_the_reduced_plant():
    """The paper's controller on MuJoCo (1 g links) follows the reduced plant.

    The controller's model has massless links, so the links' mass is unmodelled load:
    measured after 0.1 s (the saturated start transient has passed) 7e-5 m of position and
    0.047 N of F_I (the old five-bar validation: 8 um after 0.5 s, 0.1 N). Tolerances 2e-4 m
    and 0.1 N. Ten times lighter links bring both ~10x closer (measured 8.5x: the soft
    closure adds ~1 um at 0.1 g); 5x to 15x allowed. Closure < 1e-5 m (measured 1.8e-6 m at
    1 g, 1.8e-5 m at 0.1 g: the deflection grows as 1 / link mass).
    """
    engine, reduced = paper_line("mujoco"), paper_line("reduced")
    assert engine.success, engine.message
    assert engine.reports_closure and not reduced.reports_closure
    late = engine.time >= 0.1
    gaps = {}
    for mass in (1e-3, 1e-4):
        run_ = paper_line("mujoco", mass)
        position = np.linalg.norm(run_.position - reduced.position, axis=1)[late].max()
        force = np.linalg.norm(run_.interaction_force - reduced.interaction_force, axis=1)[late].max()
        gaps[mass] = (position, force)
    assert gaps[1e-3][0] < 2e-4 and gaps[1e-3][1] < 0.1
    ratio = np.array(gaps[1e-3]) / np.array(gaps[1e-4])
    assert np.all((ratio > 5.0) & (ratio < 15.0)), ratio
    assert 0.0 < engine.closure_error.max() < 1e-5
