"""The linearizing feedback u = Phi^-1 (v - b) really gives y''' = v and t' = v, on the plant.

Yun & Kumar (1991), eqs. (14)-(16), (18)-(27), for every chain. The check is independent
of the CasADi-derived Lie derivatives: on the *plant* side (a ReducedPlant of the same
mechanism whose chart coordinates are the third-order outputs, ``_plant_flow``), the
third-order outputs' second derivatives (the chart accelerations, ``plant.derivative``)
and the internal coordinates t = E w of the plant's grasp wrenches (E written in the test
from its definition) are differentiated in time by central finite differences along the
flow of the dynamically extended plant, ``(s, tau)' = (plant.derivative(s, tau), u)``,
with the u that the controller's model produces for a random v.

States: the four five-bars of the old test (lengths, masses and all elbow modes, over the
whole workspace: 25 each), every mechanism of ``_mechanisms.CASES`` (20 each, around its
start) and every shipped scenario's mechanism (12 each, around random points of its
desired path); about 310 in all.

Finite-difference error budget (eps = 2.5e-5 s, Richardson extrapolation
R = (4 D(eps/2) - D(eps)) / 3 of the central difference D):

* truncation: O(eps^4). Measured on the general cases it falls 16x per halving of eps
  from ~1e-7 at eps = 2e-4 (the redundant box, the stiffest: light 0.36 m links) to
  ~1e-10 at 5e-5 and ~3e-11 at 2.5e-5.
* rounding: ~3 eps_mach |y''| / eps ~ 3e-11 |y''|, measured ~1e-11 at 2.5e-5 and rising
  to ~7e-11 at 1e-5.

Both are measured relative to the size of what the difference resolves, |v_i| + |b_i|
(b = drift, so |Phi u| <= |v| + |b|): b and Phi u can be far larger than v and cancel.
Measured worst over all states: 4.4e-11 (general cases), 4.0e-10 (five-bars over the
whole workspace, larger |b|/|v|). Tolerance FD_RTOL = 1e-8: a margin of 25 over the worst, and
far below what an error of the feedback produces (a wrong drift term or a wrong Phi shows
up at order 1e-3 or more, see the wrong-model tests).
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources

import numpy as np
import pytest

from _mechanisms import CASES
from _plant_flow import PlantFlow, chart_states, flow_plant, length_scale
from _random_states import extended_states
from closedchain import FiveBar, TrajectoryForceController
from closedchain.analysis.config import is_3d_document, load_scenario
from closedchain.control import ChannelKind, ConstantForce, ConstantSetpoint
from closedchain.model.statics import assemble
from closedchain.trajectories import Hold

EPS = 2.5e-5  # s, finite-difference step along the flow
FD_RTOL = 1e-8  # relative to |v_i| + |b_i|, see the module docstring

#: (model, number of states): the old test's four five-bars, 4 x 25 = 100 states.
FIVE_BARS = [
    (
        FiveBar(
            base_separation=1.0,
            left_links=(1.0, 1.0),
            right_links=(1.0, 1.0),
            object_mass=10.0,
            elbow_signs=(-1, 1),
        ),
        25,
    ),
    (FiveBar(0.8, (0.9, 0.7), (1.1, 0.6), object_mass=3.0, elbow_signs=(1, -1)), 25),
    (FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=25.0, elbow_signs=(1, 1)), 25),
    (FiveBar(1.3, (1.0, 1.2), (0.9, 1.1), object_mass=10.0, elbow_signs=(-1, 1)), 25),
]
FIVE_BAR_IDS = ["paper-10kg", "short-3kg-(1,-1)", "long-25kg-(1,1)", "long-10kg-(-1,1)"]

#: dual_arm_box_friction is left out: dual_arm_box's mechanism and outputs (the same
#: linearization; only its force set-point differs).
SCENARIOS = sorted(
    p.name
    for p in (resources.files("closedchain") / "scenarios").iterdir()
    if p.name.endswith(".toml")  # an actuator failure: another's chain
    and "[actuator_failure]" not in p.read_text()
    and p.name != "dual_arm_box_friction.toml"
    and not is_3d_document(tomllib.loads(p.read_text()))
)  # planar only
CASE_STATES, SCENARIO_STATES = 20, 12


def five_bar_controller(model):
    return TrajectoryForceController(model, Hold((0.5, 1.2)))


def random_v(rng, controller):
    """v of the size the outer loop produces: third-order channels k0 ~ 1e5 1/s^3 times
    errors of ~1e-2 rad (or 1e-2 L m), internal channels k_F = 300 1/s times the typical
    grasp load (the weight shared by the grasps)."""
    mech = controller.system.mechanism
    scale = np.array([length_scale(mech) if c.unit == "m" else 1.0 for c in controller.system.channels])
    total = mech.object.mass + sum(link.mass for a in mech.arms for link in a.links)
    load = max(mech.gravity, 1.0) * total / len(mech.grasps)
    v = rng.uniform(-1000.0, 1000.0, len(scale)) * scale
    v[controller.system.internal] = rng.uniform(-300.0, 300.0, len(controller.system.internal)) * load
    return v


# ------------------------------------------------------------------------ cases
def _case_controller(name):
    factory, s0 = CASES[name]
    mech = factory()
    setpoint = ConstantSetpoint(tuple(s0[mech.object.pose_size :])) if mech.self_motion else None
    controller = TrajectoryForceController(
        mech,
        Hold((0.0, 0.5)),
        force_setpoint=ConstantForce((0.0,) * mech.internal_count),
        self_motion_setpoint=setpoint,
    )
    return controller, [s0]


def _scenario_controller(name):
    """The scenario's controller (its model is the plant's: asserted) and the chart
    coordinates of its desired path at the start and at 4 random times."""
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / name)
    controller = scenario.controller()
    assert controller.system.mechanism == scenario.mechanism  # exact model
    chart = flow_plant(controller.system).chart
    rng = np.random.default_rng(len(name))
    centres = []
    motion = controller.system.count(ChannelKind.MOTION)
    for t in [0.0, *rng.uniform(0.0, scenario.duration, 4)]:
        reference = controller.reference.sample(t)
        pose = reference.sample.pose_jet(scenario.mechanism.object.pose_size)[0]
        q, pose = assemble(scenario.mechanism, pose, reference.third[0, motion:])
        centres.append(np.array(chart.from_configuration(list(q), list(pose))))
    return controller, centres


GENERAL = [("case", n) for n in CASES] + [("scenario", n) for n in SCENARIOS]
GENERAL_IDS = [f"{kind}:{name}" for kind, name in GENERAL]


@pytest.fixture(scope="module", params=GENERAL, ids=GENERAL_IDS)
def general(request):
    kind, name = request.param
    controller, centres = (_case_controller if kind == "case" else _scenario_controller)(name)
    flow = PlantFlow(controller.system)
    rng = np.random.default_rng(list(GENERAL).index(request.param) + 2000)
    count = CASE_STATES if kind == "case" else SCENARIO_STATES
    states = chart_states(flow.mechanism, flow.plant.chart, centres, rng, count)
    return controller, flow, states, rng


def _errors(controller, flow, s, tau, v):
    """|measured - v| / (|v| + |b|) per channel, and b, under u = control(x, v)."""
    lin = controller.linearization
    x = flow.state(s, tau)
    u = lin.control(x, v)
    measured = flow.in_channel_order(*flow.flow_derivative(s, tau, u, EPS))
    b = lin.drift(x)
    return np.abs(measured - v) / (np.abs(v) + np.abs(b)), b


def test_general_closed_loop_derivatives_equal_v(general):
    """y''' = v (motion and self-motion channels) and t' = v (internal channels) under
    u = Phi^-1 (v - b) of the controller's model, measured on the plant."""
    controller, flow, states, rng = general
    worst = 0.0
    for s, tau in states:
        v = random_v(rng, controller)
        err, _ = _errors(controller, flow, s, tau, v)
        worst = max(worst, err.max())
        assert np.all(err <= FD_RTOL), (s, tau, v, err)
    assert worst > 0.0  # the check really compared something


def test_general_drift_and_input_columns(general):
    """With u = 0 the derivatives are the drift b; with u = Phi^-1 e_j they move output j
    alone by 1 (Phi beta = I, on the plant). Same budget: the drift relative to |b_i|
    (+ 1e-6 for a b_i that happens to be ~0; |b| ~ 1e1-1e4 here), the columns are
    differences of two such results, each off by <= FD_RTOL (1 + |b|)."""
    controller, flow, states, _ = general
    lin = controller.linearization
    n = len(controller.system.channels)
    for s, tau in states[:4]:
        x = flow.state(s, tau)
        b = lin.drift(x)
        base = flow.in_channel_order(*flow.flow_derivative(s, tau, np.zeros(n), EPS))
        assert np.all(np.abs(base - b) <= FD_RTOL * np.abs(b) + 1e-6), (s, tau, base, b)
        beta = lin.beta(x)
        for j in range(n):
            moved = flow.in_channel_order(*flow.flow_derivative(s, tau, beta[:, j], EPS)) - base
            assert np.all(np.abs(moved - np.eye(n)[j]) <= 2 * FD_RTOL * (1 + np.abs(b))), (s, j, moved)


def test_general_wrong_object_mass_is_felt(general):
    """The check can fail: a controller whose model has twice the object mass, applied to
    the true plant, misses y''' = v on the motion channels by far more than FD_RTOL
    (> 1e-3 of |v| + |b| at every state: the weight and inertia of the object enter every
    motion channel's drift and decoupling row)."""
    controller, flow, states, rng = general
    mech = controller.system.mechanism
    heavier = dataclasses.replace(mech, object=dataclasses.replace(mech.object, mass=2.0 * mech.object.mass))
    wrong = dataclasses.replace(controller, model=heavier)
    motion = [i for i, c in enumerate(controller.system.channels) if c.kind is ChannelKind.MOTION]
    for s, tau in states[:5]:
        v = random_v(rng, controller)
        x = flow.state(s, tau)
        measured = flow.in_channel_order(
            *flow.flow_derivative(s, tau, wrong.linearization.control(x, v), EPS)
        )
        b = controller.linearization.drift(x)  # the true drift scales the error
        err = np.abs(measured - v) / (np.abs(v) + np.abs(b))
        assert np.any(err[motion] > 1e-3), err


# -------------------------------------------------------------------- five-bars
@pytest.fixture(scope="module", params=range(len(FIVE_BARS)), ids=FIVE_BAR_IDS)
def case(request):
    model, n = FIVE_BARS[request.param]
    controller = five_bar_controller(model)
    flow = PlantFlow(controller.system)
    rng = np.random.default_rng(1000 + request.param)
    states = [(x[0:4], x[4:8]) for x in extended_states(model, rng, n)]  # s = (theta_L, w_L)
    return model, controller, flow, states, rng


def test_plant_is_the_paper_model(case):
    """The general plant's measurements are the paper's theta'' = A tau + B (eq. (4)) and
    F_I = D tau (eq. (6)) of FiveBar: the same physics by different operation orders on
    sums of terms up to |A||tau| + |B| (resp. |D||tau|), so 1e-10 of that sum (measured
    ~1e-14)."""
    model, _, flow, states, _ = case
    for s, tau in states:
        theta, rates = s[0:2], s[2:4]
        acc, force = flow.measure(s, tau)
        expected_acc = model.joint_acceleration(theta, rates, tau)
        scale = np.abs(model.A(theta)) @ np.abs(tau) + np.abs(model.B(theta, rates))
        assert np.all(np.abs(acc - expected_acc) <= 1e-10 * scale)
        expected_force = model.interaction_force(theta, tau)
        assert np.all(np.abs(force - expected_force) <= 1e-10 * np.abs(model.D(theta)) @ np.abs(tau))


def test_closed_loop_derivatives_equal_v(case):
    """theta''' = v[0:2] and F_I' = v[2:4] under u = alpha(x) + beta(x) v (eqs. (18), (24))."""
    _, controller, flow, states, rng = case
    lin = controller.linearization
    worst = 0.0
    for s, tau in states:
        x = flow.state(s, tau)
        v = np.concatenate([rng.uniform(-1000, 1000, 2), rng.uniform(-300, 300, 2)])
        u = lin.alpha(x) + lin.beta(x) @ v
        measured = flow.in_channel_order(*flow.flow_derivative(s, tau, u, EPS))
        err = np.abs(measured - v) / (np.abs(v) + np.abs(lin.drift(x)))
        worst = max(worst, err.max())
        assert np.all(err <= FD_RTOL), (x, v, measured, err)
    assert worst > 0.0


def test_phi_alpha_and_phi_beta_identities(case):
    """Eqs. (15)-(16): Phi alpha = -b and Phi beta = I; control(x, v) = alpha + beta v."""
    _, controller, flow, states, rng = case
    lin = controller.linearization
    for s, tau in states:
        x = flow.state(s, tau)
        phi, b = lin.Phi(x), lin.drift(x)
        alpha, beta = lin.alpha(x), lin.beta(x)
        # Backward-stable solve/inverse: residuals <= c n eps |Phi| |solution| with
        # c n eps ~ 1e-15; 1e-12 leaves a margin of ~1000.
        norm_phi = np.linalg.norm(phi, 2)
        assert np.linalg.norm(phi @ alpha + b) <= 1e-12 * (
            norm_phi * np.linalg.norm(alpha) + np.linalg.norm(b)
        )
        assert np.linalg.norm(phi @ beta - np.eye(4), 2) <= 1e-12 * norm_phi * np.linalg.norm(beta, 2)
        v = np.concatenate([rng.uniform(-1000, 1000, 2), rng.uniform(-300, 300, 2)])
        u = lin.control(x, v)
        reference = alpha + beta @ v
        # Two backward-stable evaluations of Phi^-1 (v - b): forward errors
        # <= cond(Phi) * few eps * (|alpha| + |beta v|); cond < ~1e3 here.
        bound = 1e-13 * np.linalg.cond(phi) * (np.linalg.norm(alpha) + np.linalg.norm(beta @ v))
        assert np.linalg.norm(u - reference) <= bound


def test_phi_is_A_over_D_and_beta_closed_form(case):
    """Phi = [A; D] of FiveBar (eq. (13); the right arm's columns are theta3, theta4), and
    beta = Phi^-1 by hand. With A = (1/m) Gamma1^-1 [Gamma1^-T, Gamma2^-T] and
    D = [Gamma1^-T, -Gamma2^-T], Phi = diag(Gamma1^-1 / m, I) [[P, Q], [P, -Q]]
    (P = Gamma1^-T, Q = Gamma2^-T), whose inverse is
    beta = 1/2 [[m Gamma1^T Gamma1, Gamma1^T], [m Gamma2^T Gamma1, -Gamma2^T]].
    Phi: 1e-12 of max|Phi| (algorithmic differentiation vs the printed forms, a few ulps);
    beta: the forward error of a 4x4 inverse, <= cond(Phi) * few eps relative."""
    model, controller, flow, states, _ = case
    lin = controller.linearization
    m = model.object_mass
    for s, tau in states:
        x = flow.state(s, tau)
        theta = s[0:2]
        expected_phi = np.vstack([model.A(theta), model.D(theta)])
        assert np.abs(lin.Phi(x) - expected_phi).max() <= 1e-12 * np.abs(expected_phi).max()
        g1, g2 = model.Gamma1(theta), model.Gamma2(theta)
        expected = 0.5 * np.block([[m * g1.T @ g1, g1.T], [m * g2.T @ g1, -g2.T]])
        rel = np.abs(lin.beta(x) - expected).max() / np.abs(expected).max()
        assert rel <= 1e-13 * np.linalg.cond(lin.Phi(x)), rel


def test_wrong_mass_breaks_only_the_position_channels(case):
    """Feedback computed for twice the object mass, applied to the true plant.

    F_I = D(theta) tau and L_f F_I = D' theta_dot tau do not involve the mass,
    and the force rows of Phi u = v - b read D u = v_F - L_f F_I, so F_I' = v_F
    still holds exactly; theta''' = A_true tau' + ... does not (A scales as 1/m).
    This also shows that the finite-difference comparison can fail.
    """
    model, controller, flow, states, rng = case
    wrong = five_bar_controller(dataclasses.replace(model, object_mass=2.0 * model.object_mass))
    position_misses = 0
    for s, tau in states[:20]:
        x = flow.state(s, tau)
        v = np.concatenate([rng.uniform(-1000, 1000, 2), rng.uniform(-300, 300, 2)])
        u = wrong.linearization.control(x, v)
        measured = flow.in_channel_order(*flow.flow_derivative(s, tau, u, EPS))
        # Same budget as the exact case; the scale uses the plant's true drift.
        true_drift = flow.in_channel_order(*flow.flow_derivative(s, tau, np.zeros(4), EPS))
        err = np.abs(measured - v) / (np.abs(v) + np.abs(true_drift))
        assert np.all(err[2:4] <= FD_RTOL), err
        position_misses += bool(np.any(err[0:2] > 1e-3))
    assert position_misses == 20
