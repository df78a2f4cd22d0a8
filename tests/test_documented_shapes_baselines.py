"""Documented array shapes are the shapes returned, for the planar baselines and the
comparison study (issue 12; the numpydoc reader is tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of the channel map's values and of the LQR's design, are evaluated at valid
inputs: every baseline on the paper's five-bar (n_q = 4, n_third = 2, n_int = 2,
pose_size = 2) and, but leader-follower (it does not apply to self-motion), on a bar
held by a redundant 3-R arm and a 2-R arm (n_q = 5, n_third = 4, n_int = 1, pose_size =
3: sizes that differ, so that a swapped symbol shows); the comparison's tables on a
stand-in set of results (3 periods x 2 delays: no run needed for the map's shapes). A
documented shape that is not the returned one, a symbol the test cannot resolve, a
documented function no case evaluates, or a documented parameter that is not in the
signature fails.
"""

from __future__ import annotations

import functools
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from test_documented_shapes import _chain, _documented, _key, check_attributes, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature
from test_documented_shapes_analysis import check_fields

from closedchain.analysis.comparison import report, study
from closedchain.analysis.config import load_scenario
from closedchain.control import ConstantForce
from closedchain.control import baselines
from closedchain.control.baselines import computed_torque, lqr
from closedchain.model.statics import assemble, static_torques
from closedchain.trajectories import Line

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below.
MODULES = (
    "control.baselines",
    "control.baselines.computed_torque",
    "control.baselines.leader_follower",
    "control.baselines.lqr",
    "control.baselines.optimal",
    "analysis.comparison",
    "analysis.comparison.study",
    "analysis.comparison.report",
    "analysis.comparison.extras",
)
SCENARIOS = resources.files("closedchain") / "scenarios"
CHAINS = ("paper_line", "redundant")


@functools.cache
def _controllers(name: str):
    """(mechanism, {baseline: controller}, state x) of one chain, at its start pose."""
    if name == "paper_line":
        scenario = load_scenario(SCENARIOS / "paper_line.toml")
        model, trajectory, pose0, motion = (
            scenario.controller_model(),
            scenario.trajectory,
            scenario.initial_position,
            (),
        )
        options = dict(force_setpoint=ConstantForce(scenario.force_setpoint))
        names = ("minimum_norm", "algebraic_force", "leader_follower", "optimal_load", "lqr")
    else:
        model, pose0, motion, definition = _chain(name)
        trajectory = Line(pose0[:2], (pose0[0] + 0.05, pose0[1] + 0.02), 1.0, "minimum_jerk")
        options = dict(
            force_setpoint=ConstantForce((2.0,)), self_motion_setpoint=motion, internal_forces=definition
        )
        names = ("minimum_norm", "algebraic_force", "optimal_load", "lqr")
    controllers = {n: baselines.make_controller(n, model, trajectory, **options) for n in names}
    mechanism = controllers["lqr"].system.mechanism
    q, pose = assemble(mechanism, pose0, motion)
    internal = controllers["lqr"].force_desired(0.0)[0]
    tau = static_torques(mechanism, q, pose, internal, controllers["lqr"].system.internal_forces)
    x = np.concatenate([q, 0.05 * np.ones_like(q), tau])
    return mechanism, controllers, x


def baseline_cases(name: str):
    """(function, arguments, extra sizes) of the baselines' functions and methods on one
    chain; and the instances whose Attributes or fields are checked."""
    mechanism, controllers, x = _controllers(name)
    norm, qp, linear = controllers["minimum_norm"], controllers["optimal_load"], controllers["lqr"]
    values = norm.channel_map.values(x)
    reference = norm.reference.sample(0.1)
    vector = norm.torque_reference(reference)
    rhs = norm.acceleration_command(reference, values) - values.B
    n_third = len(norm.system.third_order)
    extra = {"n_third": n_third}
    phi = np.vstack([values.A, values.D])
    cases = [
        (norm.acceleration_command, (reference, values), extra),
        (norm.torque_reference, (reference,), extra),
        (norm.reference_parts, (vector,), extra),
        (norm.force_desired, (0.1,), extra),
        (norm.__call__, (0.1, x), extra),
        (
            computed_torque.least_norm_torques,
            (values.A, rhs, np.linspace(1.0, 2.0, mechanism.joint_count)),
            {},
        ),
        (computed_torque.algebraic_torques, (phi, rhs, reference.internal[0] - values.offset), {}),
        (lqr.linearize, (linear.system, linear.y0, linear.tau0), extra),
        (linear.feedforward, (0.1, reference.third), extra),
        (qp.band, (0.1,), extra),
        (qp.solve, (0.1, values.A, rhs, values.D, values.offset), extra),
    ]
    cases += [(c.__call__, (0.1, x), extra) for c in controllers.values()]
    sizes = sizes_of(mechanism, n=mechanism.joint_count, m=n_third, **extra)
    return sizes, cases, [values, linear]


@pytest.mark.parametrize("name", CHAINS)
def test_baselines_return_their_documented_shapes(name):
    sizes, cases, (values, linear) = baseline_cases(name)
    assert sizes["n_third"] + sizes["n_int"] == sizes["n_q"]  # the guard: Phi0 is square
    for function, arguments, extra in cases:
        check_returns(function, function(*arguments), {**sizes, **extra})
    check_fields(values, sizes)
    check_attributes(linear, sizes)


def test_the_symbolic_channel_map_and_graphs_match_the_numeric_shapes():
    """The SX parts of ChannelMap.symbolic are the numeric ones as columns; each graph's
    tau is (n_q, 1) (the documented shapes of the symbolic side)."""
    mechanism, controllers, x = _controllers("paper_line")
    norm = controllers["minimum_norm"]
    symbolic = norm.channel_map.symbolic(ca.SX.sym("x", len(x)))
    numeric = norm.channel_map.values(x)
    for part, value in zip(symbolic, numeric):
        assert part.shape == (value.shape + (1,))[:2]
    reference = ca.SX.sym("r", norm.torque_reference_size())
    for name in ("minimum_norm", "algebraic_force", "leader_follower", "lqr"):
        graph = controllers[name].torque_graph(ca.SX.sym("x", len(x)), reference)
        assert graph.tau.shape == (mechanism.joint_count, 1)


# ------------------------------------------------------------------ the comparison
PERIODS, DELAYS = (0.5e-3, 1e-3, 2e-3), (0.0, 1e-3)


@functools.cache
def stand_in() -> study.Comparison:
    """A Comparison of made-up metrics on the circle's 3 x 2 map, every cell run but one
    (no simulation: the tables' shapes need none)."""
    results = []
    for p in PERIODS:
        for d in DELAYS:
            if (p, d) == (2e-3, 1e-3):
                continue  # a cell not run
            condition = "nominal" if (p, d) == (1e-3, 0.0) else "timing"
            metrics = {
                "status": "success",
                "tracking_max_after_0.5s_m": 1e-3 * (1 + 10 * d / 1e-3),
                "force_error_max_after_0.5s_N": 0.1,
            }
            case = study.Case("paper", "circle", condition, control_period=p, input_delay=d)
            results.append(study.CaseResult(case, metrics))
    return study.Comparison(results)


def comparison_cases():
    comparison = stand_in()
    sizes = {"n_periods": len(PERIODS), "n_delays": len(DELAYS), "n_int": 2}
    return sizes, [
        (comparison.stability, ("paper",)),
        (comparison.ran, ("paper",)),
        (report.predicted_map, ("paper", PERIODS, DELAYS)),
        (report.force_gains, ("circle",)),
    ]


def test_comparison_tables_return_their_documented_shapes():
    sizes, cases = comparison_cases()
    for function, arguments in cases:
        check_returns(function, function(*arguments), sizes)
    assert not stand_in().ran("paper")[2, 1]  # the guard: the cell not run shows


# ------------------------------------------------------------------ nothing left out
def test_every_documented_shape_is_evaluated():
    evaluated = {_key(f) for name in CHAINS for f, _, _ in baseline_cases(name)[1]}
    evaluated |= {_key(f) for f, _ in comparison_cases()[1]}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 12  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
