"""Documented array shapes are the shapes returned, for the sampled-loop design, the planar
extended system, the online squeeze, the 3-D baselines, the Pinocchio 3-D tree, the 3-D
scenario and the viewer's items (issue 12's third pass; the numpydoc reader is
tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of their dataclasses and NamedTuples, are evaluated at valid inputs: the
sampled loop at h = 1 ms and d = 2.5 ms (m = 2 whole periods: the documented (m + 3,) and
(m + 4, m + 4) differ from the undelayed sizes); the planar extended system on symbols of
the paper's five-bar (n_q = 4, pose_size = 2) and the dual-arm box (n_q = 6, pose_size =
3); the online squeeze of dual_arm_box_friction.toml (n_int = 3, two contacts); the 3-D
baselines, the Pinocchio state and the 3-D scenario on the three-finger ball (n_q = 9,
n_c = 9, n_int = 3: sizes that differ from 2 n_q or n_q + 6). A documented shape that is
not the returned one, a symbol the test cannot resolve, a documented function no case
evaluates, or a documented parameter that is not in the signature fails.
"""

from __future__ import annotations

import dataclasses
import functools
import types
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from test_documented_shapes import _chain, _documented, _key, check_attributes, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature
from test_documented_shapes_analysis import check_fields

from closedchain.analysis import friction as analysis_friction
from closedchain.analysis import scenario3d
from closedchain.analysis.config import load_scenario
from closedchain.analysis.config3d import load_scenario_3d
from closedchain.analysis.comparison.study3d import build_controller_3d
from closedchain.control import sampled
from closedchain.control.outputs import ExtendedSystem
from closedchain.simulation import SensorNoise

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below (:func:`evaluated_keys`).
MODULES = (
    "control.sampled",
    "control.outputs",
    "control.friction",
    "control.baselines3d",
    "control._baseline3d",
    "simulation.plants",
    "simulation.pinocchio3d",
    "simulation.torque_hold",
    "simulation.failing_plant",
    "analysis.scenario3d",
    "analysis.plants3d",
    "analysis.run3d_files",
    "analysis.mechanism3d_file",
    "analysis.config3d",
    "analysis.comparison.study3d",
    "analysis.comparison.report3d",
    "analysis.friction",
    "interfaces.friction_plots",
    "interfaces.viewer3d",
    "interfaces.simulate3d",
    "interfaces.validate3d",
    "interfaces.compare3d",
)
SCENARIOS = resources.files("closedchain") / "scenarios"
PERIOD, DELAY = 1e-3, 2.5e-3  # m = 2 whole periods, f = 0.5


# ------------------------------------------------------------------ the sampled loop
def sampled_cases():
    m, f = sampled.delay_split(PERIOD, DELAY)
    assert (m, f) == (2, 0.5)  # the guard: the sizes below are delayed ones
    gains = (1000.0, 300.0, 30.0)
    return [
        (sampled.force_loop_polynomial, (300.0, PERIOD, DELAY), {"m": m}),
        (sampled.motion_loop_matrix, (gains, PERIOD, DELAY), {"m": m}),
    ]


def test_sampled_loop_returns_its_documented_shapes():
    for function, arguments, extra in sampled_cases():
        check_returns(function, function(*arguments), extra)


# ------------------------------------------------------------------ the planar system
def system_cases(name: str):
    """(function, arguments) of the extended system's symbolic methods on one chain."""
    mechanism = _chain(name)[0]
    system = ExtendedSystem(mechanism)
    x = ca.SX.sym("x", system.layout.size)
    q, _, _, pose, _, motion = system.motion_terms(x)
    return mechanism, [
        (system.motion_terms, (x,)),
        (system.outputs, (q, pose, motion.wrenches)),
        (system.dynamics, (x,)),
    ]


@pytest.mark.parametrize("name", ["paper_line", "dual_arm_box"])
def test_extended_system_returns_its_documented_shapes(name):
    mechanism, cases = system_cases(name)
    for function, arguments in cases:
        check_returns(function, function(*arguments), sizes_of(mechanism))


# ------------------------------------------------------------------ the online squeeze
@functools.cache
def _squeeze():
    """(mechanism, the online set-point, its spec) of dual_arm_box_friction.toml."""
    scenario = load_scenario(SCENARIOS / "dual_arm_box_friction.toml")
    setpoint = scenario.controller().force_setpoint
    return scenario.mechanism, setpoint, scenario.friction


def test_squeeze_and_friction_report_have_their_documented_shapes():
    mechanism, setpoint, spec = _squeeze()
    sizes = sizes_of(mechanism, n_contacts=len(spec.contacts))
    check_returns(type(setpoint).__call__, setpoint(0.1), sizes)
    solution = setpoint.solve(0.1)
    assert solution.feasible  # the guard: its slack is None, not checked
    check_attributes(solution, sizes)
    k = 5  # a stand-in run: k samples at the start pose
    pose = np.zeros(mechanism.object.pose_size)
    wrenches = [
        np.tile(w, (k, 1))
        for w in np.split(
            np.arange(1.0, mechanism.constraint_count + 1.0),
            np.cumsum([g.kind.constraints for g in mechanism.grasps])[:-1],
        )
    ]
    run = types.SimpleNamespace(
        time=np.linspace(0.0, 0.01, k), pose=np.tile(pose, (k, 1)), grasp_wrench=lambda g: wrenches[g]
    )
    report = analysis_friction.friction_report(run, mechanism, spec)
    check_attributes(report, {**sizes, "n": k})


# ------------------------------------------------------------------ the 3-D chain
@pytest.fixture(scope="module")
def fingers():
    """(scenario with sensor noise, its start state x, sizes): the three-finger ball."""
    scenario = dataclasses.replace(
        load_scenario_3d(SCENARIOS / "three_finger_ball.toml"),
        duration=0.01,
        sensor_noise=SensorNoise(0.01, 0.1, seed=3),
    )
    start = scenario.start()
    x = np.concatenate([start.q, np.zeros_like(start.q), start.tau])
    mechanism = scenario.mechanism
    sizes = {
        "n_q": mechanism.joint_count,
        "n_c": mechanism.constraint_count,
        "n_int": mechanism.internal_count,
        "g": len(mechanism.grasps),
        "n_arms": len(mechanism.arms),
        "samples": round(scenario.duration / scenario.control_period) + 1,
    }
    assert sizes["n_q"] == 9 and sizes["n_int"] == 3 and sizes["n_arms"] == 3  # the guard
    return scenario, x, sizes


def baseline_cases(scenario, x):
    """(function, arguments, extra sizes) of the 3-D baselines' methods at the state x."""
    norm = build_controller_3d("minimum_norm", scenario)
    qp = build_controller_3d("optimal_load", scenario)
    values, _ = norm.channels(0.0, x)
    reference = norm.reference(0.0)
    rhs = norm.acceleration_command(reference, values) - values.B
    extra = {"n_third": len(values.y)}
    return [
        (norm.torques, (0.0, x), extra),
        (norm.acceleration_command, (reference, values), extra),
        (norm.__call__, (0.0, x), extra),
        (qp.solve, (0.0, values.A, rhs, values.D, values.offset, reference.internal[0]), extra),
    ]


def scenario_cases(scenario):
    """(function, arguments, extra sizes) of the 3-D scenario's functions."""
    com, rotation = scenario.start_pose()
    return [
        (scenario3d.closure_configuration, (scenario.mechanism, com, rotation, scenario.seeds()), {}),
        (scenario.measurement_noise, (), {}),
        (scenario.torque_limits, (), {}),
        (scenario.start_pose, (), {}),
        (scenario.chart_reference, (), {}),
    ]


def pinocchio_cases(scenario, x):
    pytest.importorskip("pinocchio")
    from closedchain.simulation import pinocchio3d

    n = scenario.mechanism.joint_count
    return [(pinocchio3d.pinocchio_state_3d, (scenario.mechanism, x[:n], x[n : 2 * n]), {})]


def test_3d_baselines_return_their_documented_shapes(fingers):
    scenario, x, sizes = fingers
    for function, arguments, extra in baseline_cases(scenario, x):
        check_returns(function, function(*arguments), {**sizes, **extra})


def test_3d_scenario_and_pinocchio_state_return_their_documented_shapes(fingers):
    scenario, x, sizes = fingers
    for function, arguments, extra in scenario_cases(scenario) + pinocchio_cases(scenario, x):
        check_returns(function, function(*arguments), {**sizes, **extra})
    check_fields(scenario.start(), sizes)


def test_viewer_items_have_their_documented_shapes(fingers):
    from test_documented_shapes_analysis import finger_result

    from closedchain.analysis.path_checks3d import check_scenario_3d
    from closedchain.interfaces import _draw3d, viewer3d

    scenario, _, sizes = fingers
    path = check_scenario_3d(scenario)
    scene = _draw3d.scene_3d(finger_result(scenario, path), scenario.mechanism, samples=np.array([0, 4]))
    items = viewer3d.viewer_items(scene, 1, scale=0.01, longest=0.1)
    check_fields(items, sizes)
    assert [s.shape for s in items.segments] == [
        (len(arm.joint_names) + 1, 2, 3) for arm in scenario.mechanism.arms
    ]


# ------------------------------------------------------------------ nothing left out
def test_every_documented_shape_is_evaluated(fingers):
    scenario, x, _ = fingers
    evaluated = {_key(f) for f, _, _ in sampled_cases()}
    evaluated |= {_key(f) for f, _ in system_cases("paper_line")[1]}
    evaluated |= {_key(type(_squeeze()[1]).__call__)}
    evaluated |= {_key(f) for f, _, _ in baseline_cases(scenario, x) + scenario_cases(scenario)}
    evaluated |= {_key(f) for f, _, _ in pinocchio_cases(scenario, x)}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 12  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
