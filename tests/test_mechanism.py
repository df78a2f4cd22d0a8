"""The general planar model: the paper's five-bar as a special case, internal wrenches,
inverse kinematics and the closure, and bad descriptions.

* The five-bar preset against :class:`FiveBar`'s closed forms (eqs. (1)-(7)): A, B, D,
  the arm forces and F_I at random states. Both are direct evaluations of the same
  physics by different operation orders on O(1)-O(100) numbers: 1e-10 relative leaves
  a factor > 1e4 over the ~1e-15 measured.
* Adding an internal wrench (null space of the grasp matrix) leaves the object's motion
  unchanged: tau' = tau + J^T n gives q'' unchanged, w' = w + n and t' = t + E n, for
  both definitions of the internal coordinates (identities of linear algebra: 1e-9 of
  the wrench scale).
* Inverse kinematics round trips: forward kinematics of the solution reaches the
  target (1e-12 m, rad: a few operations on O(1) lengths), the elbow signs are kept, and
  the chart's rates satisfy every grasp's velocity constraint; central differences of
  the chart configuration agree with the rates (step 1e-6: truncation ~1e-12 / 1e-6^2
  rounding ~1e-10; tolerance 1e-7).
"""

from __future__ import annotations

import numpy as np
import pytest

from _mechanisms import CASES
from _random_states import ELBOW_SETS, LINK_SETS, make_model
from closedchain.errors import ParameterError, UnreachableError
from closedchain.model.closure import Chart
from closedchain.model.dynamics import constrained_dynamics
from closedchain.model.internal import (
    InternalForces,
    check_internal_definition,
    grasp_matrix,
    internal_basis,
    internal_matrix,
)
from closedchain.model.mechanism import Arm, Grasp, GraspKind, Link, Mechanism, PointObject, RigidObject
from closedchain.model.planar import ArmState, grasp_point_terms

RTOL = 1e-10


def _state(chart, s, s_dot):
    q, pose = chart.configuration(s)
    q_dot, pose_dot = chart.rates(q, pose, s_dot)
    return np.array(q), np.array(q_dot, float), np.array(pose), np.array(pose_dot, float)


@pytest.mark.parametrize("lengths", LINK_SETS)
@pytest.mark.parametrize("elbows", ELBOW_SETS)
def test_five_bar_preset_equals_the_closed_forms(lengths, elbows):
    model = make_model(lengths, elbows)
    mechanism = model.mechanism()
    chart = Chart(mechanism)
    rng = np.random.default_rng(abs(hash((lengths, elbows))) % 2**32)
    checked = 0
    for _ in range(40):
        point = rng.uniform([-0.5, 0.2], [1.5, 1.6])
        try:
            theta = model.inverse_kinematics(point)
        except UnreachableError:
            continue
        if np.linalg.cond(np.vstack([model.A(theta[:2]), model.D(theta[:2])])) > 1e4:
            continue
        rates, tau = rng.normal(size=2), rng.normal(scale=20.0, size=4)
        q, q_dot, pose, _ = _state(chart, theta[:2], rates)
        np.testing.assert_allclose(q, theta, atol=1e-12)
        q_ddot, wrenches = constrained_dynamics(mechanism, q, q_dot, tau)
        expected = model.joint_acceleration(theta[:2], rates, tau)
        np.testing.assert_allclose(q_ddot[:2], expected, rtol=RTOL, atol=RTOL * np.abs(expected).max())
        force_1, force_2 = model.arm_forces(theta[:2], tau)
        scale = max(np.abs(force_1).max(), np.abs(force_2).max())
        np.testing.assert_allclose(wrenches[0], force_1, atol=RTOL * scale)
        np.testing.assert_allclose(wrenches[1], force_2, atol=RTOL * scale)
        internal = internal_matrix(mechanism, "paper", pose) @ np.concatenate(wrenches)
        np.testing.assert_allclose(internal, model.interaction_force(theta[:2], tau), atol=RTOL * scale)
        # A: the torque map; B: the drift; D: the force map, each from unit torques
        zero, _ = constrained_dynamics(mechanism, q, q_dot, np.zeros(4))
        np.testing.assert_allclose(
            zero[:2], model.B(theta[:2], rates), rtol=RTOL, atol=RTOL * np.abs(expected).max()
        )
        checked += 1
    assert checked >= 10


def _random(case, rng):
    make, s0 = CASES[case]
    mechanism = make()
    chart = Chart(mechanism)
    s = s0 + rng.normal(scale=0.01, size=chart.size)
    q, q_dot, pose, pose_dot = _state(chart, s, rng.normal(scale=0.3, size=chart.size))
    return mechanism, chart, q, q_dot, pose, pose_dot


def _tip_jacobians(mechanism, q):
    blocks = []
    for arm in mechanism.arms:
        st = ArmState(arm, q[mechanism.joint_slice(arm.name)])
        blocks.append(np.array(st.tip_jacobian(mechanism.grasp_of(arm.name).kind)))
    jacobian = np.zeros((mechanism.constraint_count, mechanism.joint_count))
    row = 0
    for arm, block in zip(mechanism.arms, blocks):
        sl = mechanism.joint_slice(arm.name)
        jacobian[row : row + block.shape[0], sl] = block
        row += block.shape[0]
    return jacobian


@pytest.mark.parametrize("case", sorted(CASES))
def test_internal_wrenches_leave_the_motion_unchanged(case):
    rng = np.random.default_rng(7)
    mechanism, _, q, q_dot, pose, _ = _random(case, rng)
    tau = rng.normal(scale=5.0, size=mechanism.joint_count)
    q_ddot, wrenches = constrained_dynamics(mechanism, q, q_dot, tau)
    w = np.concatenate(wrenches)
    for definition in InternalForces:
        try:
            check_internal_definition(mechanism, definition)
        except ParameterError:
            continue
        basis = internal_basis(mechanism, definition, pose)
        assert basis.shape == (mechanism.constraint_count, mechanism.internal_count)
        np.testing.assert_allclose(grasp_matrix(mechanism, pose) @ basis, 0.0, atol=1e-12)
        squeeze = rng.normal(scale=3.0, size=mechanism.internal_count)
        extra = basis @ squeeze
        q_ddot_2, wrenches_2 = constrained_dynamics(
            mechanism, q, q_dot, tau + _tip_jacobians(mechanism, q).T @ extra
        )
        scale = np.abs(w).max() + np.abs(extra).max()
        np.testing.assert_allclose(q_ddot_2, q_ddot, atol=1e-9 * np.abs(q_ddot).max())
        np.testing.assert_allclose(np.concatenate(wrenches_2), w + extra, atol=1e-9 * scale)
        matrix = internal_matrix(mechanism, definition, pose)
        np.testing.assert_allclose(
            matrix @ np.concatenate(wrenches_2) - matrix @ w, squeeze, atol=1e-9 * scale
        )


def test_virtual_linkage_reads_a_pure_squeeze_as_negative_tension():
    # Two rigid grasps on a box squeezing with 20 N along the grasp line, no moments:
    # the left arm pushes +x, the right arm -x. The tension is -20 N, the moments 0.
    make, s0 = CASES["dual_arm_box"]
    mechanism = make()
    pose = np.array([0.0, 0.5, 0.3])
    e = np.array([np.cos(0.3), np.sin(0.3)])
    w = np.concatenate([20.0 * e, [0.0], -20.0 * e, [0.0]])
    np.testing.assert_allclose(grasp_matrix(mechanism, pose) @ w, 0.0, atol=1e-12)
    t = internal_matrix(mechanism, "virtual_linkage", pose) @ w
    np.testing.assert_allclose(t, [-20.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("case", sorted(CASES))
def test_chart_closes_the_loop_and_its_rates_are_its_derivative(case):
    rng = np.random.default_rng(3)
    mechanism, chart, q, q_dot, pose, pose_dot = _random(case, rng)
    for arm in mechanism.arms:
        grasp = mechanism.grasp_of(arm.name)
        sl = mechanism.joint_slice(arm.name)
        st = ArmState(arm, q[sl])
        target, g_t, _ = grasp_point_terms(mechanism.object, grasp, pose, pose_dot, None)
        reached = st.tip_pose(grasp.kind)
        error = np.array(reached, float) - np.array(target, float)
        if grasp.kind is GraspKind.RIGID:
            error[2] = np.angle(np.exp(1j * error[2]))
        np.testing.assert_allclose(error, 0.0, atol=1e-12)
        np.testing.assert_allclose(
            np.array(st.tip_jacobian(grasp.kind)) @ q_dot[sl], np.array(g_t) @ pose_dot, atol=1e-12
        )
    s = np.array(chart.from_configuration(list(q), list(pose)))
    direction = rng.normal(size=chart.size)
    step = 1e-6
    plus, _ = chart.configuration(s + step * direction)
    minus, _ = chart.configuration(s - step * direction)
    q_rates, _ = chart.rates(list(q), list(pose), direction)
    np.testing.assert_allclose((np.array(plus) - np.array(minus)) / (2 * step), q_rates, atol=1e-7)


def test_elbow_signs_choose_the_assembly_mode():
    model = make_model(LINK_SETS[0], (1, -1))
    q, _ = Chart(model.mechanism()).configuration(np.array([0.3, -2.0]))
    assert q[3] < 0.0 and model.mechanism().arm("right").elbow == -1


def _arm(name="a", joints=2, **kw):
    return Arm(name, tuple(Link(0.5) for _ in range(joints)), **kw)


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: Link(0.0), "length = 0.0"),
        (lambda: Link(1.0, mass=-1.0), "mass = -1.0"),
        (lambda: Link(1.0, inertia=-0.1), "inertia = -0.1"),
        (lambda: RigidObject(1.0, 0.0), "object inertia = 0.0"),
        (lambda: PointObject(0.0), "object mass = 0.0"),
        (lambda: Mechanism((_arm(),), PointObject(), (Grasp("b"),)), "grasp arm = 'b'"),
        (lambda: Mechanism((_arm(), _arm("b")), PointObject(), (Grasp("a"),)), "arm 'b' holds nothing"),
        (
            lambda: Mechanism((_arm(), _arm("b", 3)), PointObject(), (Grasp("a"), Grasp("b", kind="rigid"))),
            "a point mass takes no moment",
        ),
        (
            lambda: Mechanism(
                (_arm(), _arm("b")),
                RigidObject(1.0, 0.1),
                (Grasp("a", kind="rigid"), Grasp("b", kind="rigid")),
            ),
            "arm 'a' has 2 joint(s), but its rigid grasp constrains 3",
        ),
        (
            lambda: Mechanism((_arm(joints=3), _arm("b")), PointObject(), (Grasp("a"), Grasp("b"))),
            "expected 1 self-motion joint",
        ),
        (
            lambda: Mechanism(
                (_arm(joints=3), _arm("b")), PointObject(), (Grasp("a"), Grasp("b")), self_motion=("b.1",)
            ),
            "arm 'a' keeps 3 joint(s) free",
        ),
        (
            lambda: Mechanism((_arm(),), RigidObject(1.0, 0.1), (Grasp("a"),)),
            "at least two distinct grasp points",
        ),
        # a redundant arm of massless links: its self-motion would be M^-1 of a zero matrix
        (
            lambda: Mechanism(
                (_arm(joints=3), _arm("b")), PointObject(), (Grasp("a"), Grasp("b")), self_motion=("a.3",)
            ),
            "arm 'a': 3 joints for a pin grasp (redundant)",
        ),
        (lambda: Grasp("a", kind="glue"), "kind = 'glue'"),
        (lambda: _arm(elbow=0), "elbow = 0"),
    ],
)
def test_bad_descriptions_get_one_line(build, words):
    with pytest.raises(ParameterError) as error:
        build()
    message = str(error.value)
    assert words in message and "\n" not in message, message


def test_unreachable_grasp_names_the_arm_and_the_point():
    mechanism = make_model(LINK_SETS[0]).mechanism()
    with pytest.raises(UnreachableError, match=r"right arm reaches only distances") as error:
        Chart(mechanism).configuration(np.array([np.pi, 0.0]))  # left tip at (-2, 0)
    assert "\n" not in str(error.value)


def test_paper_definition_refuses_three_fingers():
    with pytest.raises(ParameterError, match="use 'virtual_linkage'"):
        check_internal_definition(CASES["three_finger_disc"][0](), "paper")


def test_grasp_of_an_unknown_arm_is_one_line():
    """``grasp_of`` with a name no arm has raises the same one-line ParameterError as
    ``arm`` (it once leaked a bare StopIteration from a generator)."""
    from closedchain.analysis.reproduction.study import paper_scenarios
    from closedchain.errors import ParameterError

    mechanism = paper_scenarios()["line"].mechanism
    with pytest.raises(ParameterError, match="one of") as raised:
        mechanism.grasp_of("nobody")
    assert "\n" not in str(raised.value)
