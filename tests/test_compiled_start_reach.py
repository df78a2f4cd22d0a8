"""The compiled start's reach slack (``start_function``'s third output) against the numeric
reach check it lets :func:`compiled_start` skip.

The slack is min(r - (|l1 - l2| + margin), (l1 + l2 - margin) - r) of each arm's two-link
inverse kinematics (margin = 1e-12 (l1 + l2)); here it is computed again from the geometry
(the target's distance from the arm's base, the arm's link lengths), not by the model's
code. Points are placed just inside and outside the margin of the reach on the paper's
1 m arms and on 5 cm ones (where a cond threshold failed, the reason the check exists),
and near a rigid grasp's (3-R arms) wrist reach; the compiled start must then raise
exactly where :func:`start_state` does, with its message, or agree with it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _mechanisms import CASES, rod
from closedchain import ConstantForce, ReducedPlant, TrajectoryForceController
from closedchain.control.compiled import build_library
from closedchain.errors import ClosedChainError, UnreachableError
from closedchain.model.closure import Chart
from closedchain.model._closure_parts import reach_slack
from closedchain.model._ops import NUMPY
from closedchain.model.mechanism import Arm, Grasp, Mechanism, PointObject
from closedchain.simulation.compiled_step import compiled_start, start_function
from closedchain.simulation.simulate import start_state
from closedchain.trajectories import Hold

from _compile_env import compile_settings  # noqa: E402,F401  (autouse: -O0, shared cache)

MARGIN = 1e-12  # the model's REACH_MARGIN, relative to l1 + l2 (closure's docstring)
# The compiled and the test's slack are differences of O(reach) numbers, each rounded to
# ~1 ulp of the reach (a sqrt, a sum of link lengths, a rotation); 1e-14 of the reach is
# ~45 ulps, and 100x below the margin the points probe.
SLACK_TOL = 1e-14
RTOL = 1e-9  # compiled start vs start_state, as tests/test_compiled.py's (its docstring)
COND_VALUES = 1e4  # the starts whose values are compared (measured: 3e-14 of them at cond 4e2)
#: relative offsets f of the target distance r = reach (1 - f): inside the margin (1e-13,
#: 5e-13), just inside the accepted reach (2e-12, 1e-9, 1e-6), just beyond (-1e-9, -1e-6)
OFFSETS = (1e-13, 5e-13, 2e-12, 1e-9, 1e-6, -1e-9, -1e-6)


def _two_arms(length: float) -> Mechanism:
    """The paper's five-bar geometry scaled: two 2-R arms of ``length`` m links, bases
    ``length`` apart, holding a point object."""
    arms = (
        Arm("left", (rod(length, 1.0), rod(length, 1.0)), elbow=-1),
        Arm("right", (rod(length, 1.0), rod(length, 1.0)), (length, 0.0), elbow=1),
    )
    return Mechanism(arms, PointObject(10.0), (Grasp("left"), Grasp("right")), name=f"{length} m arms")


def _setup(mechanism, pose, motion=None):
    controller = TrajectoryForceController(
        mechanism,
        Hold(tuple(float(v) for v in pose[0:2])),
        force_setpoint=ConstantForce(tuple([0.0] * mechanism.internal_count)),
        self_motion_setpoint=motion,
    )
    plant = ReducedPlant(mechanism, torque_limit=1e6)
    start = build_library([start_function(plant, controller)]).fast["start"]
    return plant, controller, start


def _expected_slack(r: float, l1: float, l2: float) -> float:
    margin = MARGIN * (l1 + l2)
    return min(r - (abs(l1 - l2) + margin), (l1 + l2 - margin) - r)


def _agrees_with_reference(start, plant, controller, pose, motion, force):
    """compiled_start raises as start_state does (class and message) or agrees with it;
    returns whether the reference raised UnreachableError."""
    try:
        reference = plant.reset(*start_state(plant, controller, pose, self_motion=motion))
    except ClosedChainError as error:
        with pytest.raises(type(error)) as raised:
            compiled_start(start, plant, lambda: controller, pose, motion, force)
        assert str(raised.value) == str(error)
        return isinstance(error, UnreachableError)
    got = compiled_start(start, plant, lambda: controller, pose, motion, force)
    expected = np.concatenate([reference.state, reference.tau])
    assert np.all(np.isfinite(got))
    # the values only where the statics are well conditioned: next to a stretched arm the
    # elbow angle is acos near 1 (its rounding grows as 1 / sqrt(1 - cos psi)) and the
    # torques' difference with it (6e-3 of them at cond 2e6), as before the slack existed
    _, cond, _ = start(pose, np.asarray(motion, float), force, float(plant.model.object.mass))
    if cond <= COND_VALUES:
        assert np.max(np.abs(got - expected)) <= RTOL * np.max(np.abs(expected))
    return False


@pytest.mark.parametrize("length", [1.0, 0.05])
def test_compiled_slack_at_the_reach_margin_of_one_metre_and_five_cm_arms(length):
    """Targets at (1 - f) of the left arm's reach 2 l (outer edge) and at f of it (inner
    edge, |l1 - l2| = 0, inside the margin): the compiled slack is the geometric one, its sign is the numeric
    check's verdict, and the start raises exactly where the reference does."""
    mechanism = _two_arms(length)
    direction = np.array([0.3, 1.0]) / np.linalg.norm([0.3, 1.0])
    plant, controller, start = _setup(mechanism, direction * length)
    force = np.zeros(mechanism.internal_count)
    reach = 2.0 * length
    for f in OFFSETS:
        # the inner edge only inside the margin: a folded arm accepted there (2e-12) makes
        # the reference's own reset fail (numpy's SVD of a singular dynamics; left alone)
        for r_target in (reach * (1.0 - f),) + ((reach * f,) if 0.0 < f < MARGIN else ()):
            pose = direction * r_target
            _, _, slack = start(pose, np.zeros(0), force, 10.0)
            slack = np.ravel(slack)
            r_left = float(np.hypot(*pose))
            r_right = float(np.hypot(pose[0] - length, pose[1]))
            assert abs(slack[0] - _expected_slack(r_left, length, length)) <= SLACK_TOL * reach
            assert abs(slack[1] - _expected_slack(r_right, length, length)) <= SLACK_TOL * reach
            unreachable = _agrees_with_reference(start, plant, controller, pose, [], force)
            inside = f > MARGIN
            assert unreachable == (not inside), (f, r_target)
            assert (slack[0] > 0.0) == inside


def test_compiled_slack_of_a_rigid_grasp_near_the_wrist_reach():
    """Two 3-R arms rigidly holding a box (tests/_mechanisms.py: links 0.45 m, bases at
    +-0.45 m, grasps at +-0.2 m, the right one turned by pi): at pose (x, y, 0) the left
    wrist (the tip less the last link along the grasp angle 0) is at (x - 0.65, y), its
    distance from the base sqrt((x - 0.2)^2 + y^2); the right wrist's from its base is
    sqrt((x + 0.2)^2 + y^2). x puts the left one at (1 - f) of its reach 0.9 m."""
    mechanism = CASES["dual_arm_box"][0]()
    y = 0.3
    plant, controller, start = _setup(mechanism, np.array([0.0, y]))
    force = np.zeros(mechanism.internal_count)
    length = 0.45
    for f in OFFSETS:
        x = 0.2 - np.sqrt((2.0 * length * (1.0 - f)) ** 2 - y**2)
        pose = np.array([x, y, 0.0])
        _, _, slack = start(pose, np.zeros(0), force, 2.0)
        slack = np.ravel(slack)
        left, right = float(np.hypot(x - 0.2, y)), float(np.hypot(x + 0.2, y))
        assert abs(slack[0] - _expected_slack(left, length, length)) <= SLACK_TOL * 3 * length
        assert abs(slack[1] - _expected_slack(right, length, length)) <= SLACK_TOL * 3 * length
        unreachable = _agrees_with_reference(start, plant, controller, pose, [], force)
        assert unreachable == (f <= MARGIN), f
        assert (slack[0] > 0.0) == (f > MARGIN)


def test_compiled_slack_with_self_motion_joints_is_the_numeric_one():
    """Redundant 4-R arms (first joints self-motion coordinates): the compiled slack equals
    the numeric solve's (:meth:`Chart.configuration_and_slack`, numpy) at random poses and
    self-motion angles near the case's start (the same model code in two back-ends)."""
    mechanism, s0 = CASES["redundant_box"][0](), CASES["redundant_box"][1]
    plant, controller, start = _setup(mechanism, s0[0:2], [float(v) for v in s0[3:]])
    chart = Chart(mechanism)
    rng = np.random.default_rng(7)
    force = np.zeros(mechanism.internal_count)
    reach = max(arm.reach for arm in mechanism.arms)
    for _ in range(8):
        s = s0 + rng.normal(scale=0.05, size=s0.shape)
        _, _, expected = chart.configuration_and_slack(s)
        _, _, slack = start(s[0:3], s[3:], force, 2.0)
        assert np.max(np.abs(np.ravel(slack) - np.array(expected))) <= SLACK_TOL * reach


def test_the_slacks_sign_is_the_strict_reach_test():
    """reach_slack > 0 exactly where inner + margin < r < outer - margin (the check's
    former comparison), at distances within a few ulps of both edges and at NaN: an IEEE
    difference of two doubles has the sign of their comparison."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        l1, l2 = rng.uniform(0.01, 2.0, size=2)
        inner, outer = abs(l1 - l2), l1 + l2
        margin = MARGIN * outer
        for edge in (inner + margin, outer - margin):
            for r in edge + np.arange(-4, 5) * np.spacing(edge):
                expected = inner + margin < r < outer - margin
                assert (reach_slack(float(r), float(l1), float(l2), NUMPY) > 0.0) == expected
    assert np.isnan(reach_slack(math.nan, 1.0, 1.0, NUMPY))
    assert np.isnan(NUMPY.fmin(1.0, math.nan)) and np.isnan(NUMPY.fmin(math.nan, 1.0))
