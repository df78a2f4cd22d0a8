"""Documented array shapes are the shapes returned (issue 12: a docstring once said
``theta_dot (n, 2)`` where the array was (n, 4)).

The shapes are read from the numpydoc sections themselves (``Returns`` and a dataclass's
``Attributes``: ``name : type, shape (n, n_q)``), each size symbol (n_q, n_c, n_int,
pose_size, mobility, ...) is given its value for the mechanism at hand, and every
documented function of the API's core modules is evaluated at a valid input: the paper's
five-bar, a rigid box held by two rigid grasps, a rigid bar held by a redundant 3-R arm and
a 2-R arm (self-motion, virtual linkage). A documented shape that is not the returned one,
a symbol the test cannot resolve, a documented function no case evaluates, or a documented
parameter that is not in the signature fails. The first tests show the check fails on
deliberately wrong docstrings.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.util
import inspect
import re
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from closedchain.analysis.config import load_scenario
from closedchain.analysis.scenario import run_scenario
from closedchain.control.outer_loop import (
    PAPER_POSITION_POLES,
    OuterLoop,
    outer_inputs,
    triple_integrator_gains,
)
from closedchain.control.lie import io_linearize, lie_derivative
from closedchain.control.reference import ConstantForce, ConstantSetpoint
from closedchain.errors import ParameterError
from closedchain.model import closure, contact, dynamics, internal, planar, statics
from closedchain.model.closure import Chart
from closedchain.model.fivebar import FiveBar
from closedchain.model.mechanism import Arm, Grasp, Link, Mechanism, RigidObject
from closedchain.simulation import plant as plant_module
from closedchain.simulation import result as result_module
from closedchain.simulation.reduced_plant import ReducedPlant
from closedchain import trajectories

simulate_module = importlib.import_module("closedchain.simulation.simulate")  # not the function
SCENARIOS = resources.files("closedchain") / "scenarios"
COVERAGE = Path(__file__).resolve().parents[1] / "docs" / "_gen" / "numpydoc_coverage.py"
#: The modules whose docstrings are numpydoc (issue 12's first pass); each of their
#: functions with a documented Returns shape must be evaluated below.
MODULES = (
    "model.mechanism",
    "model.arm",
    "model.planar",
    "model.dynamics",
    "model.statics",
    "model.internal",
    "model.closure",
    "model.fivebar",
    "model.contact",
    "trajectories",
    "simulation.simulate",
    "simulation.result",
    "simulation.reduced_plant",
    "simulation.plant",
    "control.controller",
    "control._conditioning",
    "control.outer_loop",
    "control.reference",
    "control.feedback",
    "control.lie",
)
_RULE = re.compile(r"-{3,}")


# ------------------------------------------------------------------ the numpydoc reader
def sections(doc: str | None) -> dict[str, list[tuple[tuple[str, ...], str]]]:
    """{section title: [(names, type), ...]} of a numpydoc docstring's entry sections."""
    lines = inspect.cleandoc(doc or "").splitlines()
    found, current = {}, None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and _RULE.fullmatch(lines[i + 1]) and line and line[0] != " ":
            current = found.setdefault(line.strip(), [])
        elif current is not None and line and line[0] != " " and not _RULE.fullmatch(line):
            names, colon, kind = line.partition(" : ")
            if not colon:  # an unnamed return: the line is its type
                names, kind = "", names
            current.append((tuple(n.strip() for n in names.split(",") if n.strip()), kind.strip()))
    return found


def documented_shape(kind: str) -> tuple[str, ...] | None:
    """The size expressions of ``shape (a, b)`` in an entry's type, or None."""
    match = re.search(r"shape \(([^()]*)\)", kind)
    return None if match is None else tuple(p.strip() for p in match[1].split(",") if p.strip())


def size(expression: str, sizes: dict[str, int]) -> int:
    """The value of a size expression (``n_q``, ``3 n_q``, ``4 n_third + 2 n_int``)."""
    unknown = sorted(set(re.findall(r"[A-Za-z_]\w*", expression)) - set(sizes))
    if unknown:
        pytest.fail(f"docstring shape ({expression}): symbols {unknown} not among {sorted(sizes)}")
    return int(
        eval(
            re.sub(r"(\d+) (?=[A-Za-z_(])", r"\1*", expression),  # noqa: S307
            {"__builtins__": {}},
            dict(sizes),
        )
    )


def shape_of(value) -> tuple[int, ...]:
    shape = getattr(value, "shape", None)  # numpy arrays, CasADi SX/DM
    return tuple(shape) if shape is not None else np.shape(value)


def _expected(kind: str, sizes: dict[str, int]):
    shape = documented_shape(kind)
    return None if shape is None else tuple(size(s, sizes) for s in shape)


def check_returns(function, value, sizes: dict[str, int], checked: set | None = None) -> None:
    """``value`` (what ``function`` returned) has the shapes its Returns section documents."""
    entries = sections(function.__doc__).get("Returns")
    assert entries, f"{function.__qualname__}: no Returns section"
    parts = [(names, kind) for names, kind in entries for _ in (names or ("",))]
    values = (value,) if len(parts) == 1 else tuple(value)
    assert len(values) == len(parts), (
        f"{function.__qualname__}: {len(values)} values returned, {len(parts)} documented"
    )
    for (names, kind), item in zip(parts, values):
        expected = _expected(kind, sizes)
        if expected is not None:
            assert shape_of(item) == expected, (
                f"{function.__qualname__} returns {names or kind}: shape {shape_of(item)}, "
                f"documented {kind} = {expected}"
            )
    if checked is not None:
        checked.add(_key(function))


def check_attributes(instance, sizes: dict[str, int], checked: set | None = None) -> None:
    """Each array attribute of a dataclass instance has its documented shape; every array
    field is documented."""
    cls = type(instance)
    entries = {name: kind for names, kind in sections(cls.__doc__).get("Attributes", ()) for name in names}
    for field in dataclasses.fields(cls):
        value = getattr(instance, field.name)
        if isinstance(value, np.ndarray):
            assert documented_shape(entries.get(field.name, "")) is not None, (
                f"{cls.__name__}.{field.name}: an array without a documented shape"
            )
        if field.name in entries and value is not None:
            expected = _expected(entries[field.name], sizes)
            if expected is not None:
                assert shape_of(value) == expected, (
                    f"{cls.__name__}.{field.name}: shape {shape_of(value)}, documented "
                    f"{entries[field.name]} = {expected}"
                )
    if checked is not None:
        checked.add(f"{cls.__module__}.{cls.__qualname__}")


def _key(function) -> str:
    function = getattr(function, "__func__", function)
    return f"{function.__module__}.{function.__qualname__}"


# ---------------------------------------------------------- the check can fail at all
def _wrong(mechanism):
    """Joint rates of the chain.

    Returns
    -------
    ndarray, shape (n_q, 2)
        rad/s.
    """
    return np.zeros(mechanism.joint_count)


@dataclasses.dataclass(frozen=True)
class _WrongResult:
    """A crafted result.

    Attributes
    ----------
    theta_dot : ndarray, shape (n, 2)
        The issue's wrong docstring: rad/s.
    """

    theta_dot: np.ndarray


def test_a_wrong_documented_shape_fails():
    mechanism = FiveBar().mechanism()
    with pytest.raises(AssertionError, match=r"shape \(4,\), documented ndarray, shape \(n_q, 2\)"):
        check_returns(_wrong, _wrong(mechanism), {"n_q": 4})
    with pytest.raises(AssertionError, match=r"theta_dot: shape \(5, 4\)"):
        check_attributes(_WrongResult(np.zeros((5, 4))), {"n": 5})
    with pytest.raises(pytest.fail.Exception, match="symbols \\['n_q'\\]"):
        check_returns(_wrong, _wrong(mechanism), {"n_c": 4})
    assert sections(_wrong.__doc__) == {"Returns": [((), "ndarray, shape (n_q, 2)")]}
    assert size("4 n_third + 2 n_int", {"n_third": 2, "n_int": 3}) == 14


# ------------------------------------------------------------------------ the chains
def _redundant() -> Mechanism:
    """A bar held by pins: a 3-R arm with massive links (one self-motion joint) and a 2-R arm."""
    links = tuple(Link(0.5, mass=1.0, inertia=0.02) for _ in range(3))
    arms = (Arm("a", links, (-0.5, 0.0)), Arm("b", (Link(0.7), Link(0.7)), (0.5, 0.0)))
    return Mechanism(
        arms, RigidObject(2.0, 0.1), (Grasp("a", (-0.2, 0.0)), Grasp("b", (0.2, 0.0))), self_motion=("a.1",)
    )


def _chain(name):
    """(mechanism, start pose, self-motion angles, internal definition)."""
    if name == "redundant":
        return _redundant(), (0.0, 1.0, 0.0), (1.2,), "virtual_linkage"
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    return scenario.mechanism, scenario.initial_position, scenario.initial_self_motion, "paper"


def sizes_of(mechanism: Mechanism, **extra) -> dict[str, int]:
    return {
        "n_q": mechanism.joint_count,
        "n_c": mechanism.constraint_count,
        "n_int": mechanism.internal_count,
        "pose_size": mechanism.object.pose_size,
        "mobility": Chart(mechanism).size,
        "n_self": len(mechanism.self_motion),
        "n_arms": len(mechanism.arms),
        **extra,
    }


def model_cases(name):
    """(function, arguments, extra sizes) of the model's functions on one chain."""
    mech, pose0, motion, definition = _chain(name)
    chart = Chart(mech)
    q, pose = statics.assemble(mech, pose0, motion)
    s = chart.from_configuration(list(q), list(pose))
    q_dot, pose_dot = (
        np.array(v, float) for v in chart.rates(list(q), list(pose), 0.1 * np.ones(chart.size))
    )
    tau = np.linspace(1.0, 2.0, mech.joint_count)
    internal_set = np.zeros(mech.internal_count)
    cases = [
        (dynamics.constrained_dynamics, (mech, q, q_dot, tau), {}),
        (dynamics.chain_dynamics, (mech, q, q_dot, pose, pose_dot, tau), {}),
        (dynamics.object_residual, (mech, q, q_dot, tau, np.zeros(mech.object.pose_size)), {}),
        (statics.assemble, (mech, pose0, motion), {}),
        (statics.static_system, (mech, q, pose, definition), {}),
        (statics.static_target, (mech, internal_set), {}),
        (statics.static_torques, (mech, q, pose, internal_set, definition), {}),
        (internal.grasp_matrix, (mech, pose), {}),
        (internal.internal_matrix, (mech, definition, pose), {}),
        (internal.internal_names, (mech, definition), {}),
        (internal.wrench_map, (mech, definition, pose), {}),
        (internal.internal_basis, (mech, definition, pose), {}),
        (closure.arm_branches, (mech, q), {}),
        (closure.pose_from_joints, (mech, q), {}),
        (closure.pose_rates_from_joints, (mech, q, q_dot, pose), {}),
        (chart.configuration, (s,), {}),
        (chart.configuration_and_slack, (s,), {"n_solved": len(mech.arms) - (chart.arm is not None)}),
        (chart.rates, (list(q), list(pose), 0.1 * np.ones(chart.size)), {}),
        (chart.from_configuration, (list(q), list(pose)), {}),
        (chart.acceleration, (list(q_dot), list(pose_dot)), {}),
        (planar.object_terms, (mech.object, pose, pose_dot, mech.gravity), {}),
        (planar.rotate, (None, 0.6, 0.8, (1.0, 2.0)), {}),
    ]
    for arm in mech.arms:
        sl, grasp = mech.joint_slice(arm.name), mech.grasp_of(arm.name)
        state = planar.ArmState(arm, q[sl], q_dot[sl])
        local = (0.1, 0.05)
        last = arm.joint_count - 1
        per_arm = {"n_arm": arm.joint_count, "c": grasp.kind.constraints}
        target = state.tip_pose(grasp.kind)
        cases += [
            (f, a, per_arm)
            for f, a in [
                (
                    closure.arm_inverse_kinematics,
                    (arm, grasp.kind, target, closure.free_joints(mech, arm), list(q[sl])),
                ),
                (state.point, (last, local)),
                (state.point_jacobian, (last, local)),
                (state.point_velocity_product, (last, local)),
                (state.tip_pose, (grasp.kind,)),
                (state.tip_jacobian, (grasp.kind,)),
                (state.tip_velocity_product, (grasp.kind,)),
                (state.dynamics_terms, (mech.gravity,)),
                (planar.grasp_point_terms, (mech.object, grasp, pose, pose_dot)),
            ]
        ]
    contacts = [contact.Contact(g.arm, (0.0, 1.0), 0.5, 100.0) for g in mech.grasps]
    normal = contact.contact_normal(mech, contacts[0], pose)
    tangents = contact.planar_tangents(normal)
    cases += [
        (contact.contact_normal, (mech, contacts[0], pose), {}),
        (contact.planar_tangents, (normal,), {}),
        (contact.cone_rows, (normal, tangents, 0.5, 100.0, 0.1), {"k": 2, "d": 2}),
        (contact.friction_margin, (np.ones((5, 2)), np.tile(normal, (5, 1)), 0.5), {"n": 5}),
    ]
    return mech, cases


def fivebar_cases():
    bar = FiveBar()
    theta_l, rates, tau = np.array([0.9, -1.4]), np.array([0.3, -0.2]), np.array([1.0, 2.0, 3.0, 4.0])
    arm = bar.left_arm
    point = arm.forward_kinematics(theta_l)
    return [
        (bar.object_position, (theta_l,)),
        (bar.right_angles, (theta_l,)),
        (bar.inverse_kinematics, (point,)),
        (bar.Gamma1, (theta_l,)),
        (bar.Gamma2, (theta_l,)),
        (bar.Gamma1_dot, (theta_l, rates)),
        (bar.right_rates, (theta_l, rates)),
        (bar.object_velocity, (theta_l, rates)),
        (bar.H, (theta_l,)),
        (bar.C, (theta_l, rates)),
        (bar.G, (theta_l,)),
        (bar.A, (theta_l,)),
        (bar.B, (theta_l, rates)),
        (bar.D, (theta_l,)),
        (bar.joint_acceleration, (theta_l, rates, tau)),
        (bar.arm_forces, (theta_l, tau)),
        (bar.interaction_force, (theta_l, tau)),
        (bar.object_acceleration, (theta_l, tau)),
        (bar.equilibrium_torques, (theta_l, (1.0, 1.5))),
        (bar.mechanical_energy, (theta_l, rates)),
        (arm.check_reachable, (point,)),
        (arm.forward_kinematics, (theta_l,)),
        (arm.joint_positions, (theta_l,)),
        (arm.jacobian, (theta_l,)),
        (arm.jacobian_rate, (theta_l, rates)),
        (arm.jacobian_second_rate, (theta_l, rates, rates)),
        (arm.inverse_kinematics, (point,)),
        (arm.inverse_kinematics_derivatives, (point, rates, rates, rates)),
    ]


def trajectory_cases():
    line = trajectories.Line((0.0, 1.0), (0.2, 1.1), 1.0, "minimum_jerk")
    sample = trajectories.Turning(line, 0.0, 0.3).sample(0.4)
    return sample, [
        (sample.pose_jet, (2,), {"pose_size": 2}),
        (sample.pose_jet, (3,), {"pose_size": 3}),
        (trajectories.sampled_path, (line, 1.0, 11), {"samples": 11}),
        (trajectories.path_distances, (line, np.zeros((5, 2)), 1.0), {"m": 5}),
        (trajectories.profile_value, (0.3, 1.0, "minimum_jerk"), {}),
    ]


@pytest.mark.parametrize("name", ["paper_line", "dual_arm_box", "redundant"])
def test_model_functions_return_their_documented_shapes(name):
    mech, cases = model_cases(name)
    for function, arguments, extra in cases:
        value = function(*arguments)
        check_returns(function, value, sizes_of(mech, **extra))
        if isinstance(value, dynamics.ChainMotion):
            check_attributes(value, sizes_of(mech))


def test_fivebar_arm_and_trajectories_return_their_documented_shapes():
    for function, arguments in fivebar_cases():
        check_returns(function, function(*arguments), {})
    sample, cases = trajectory_cases()
    check_attributes(sample, {})
    for function, arguments, extra in cases:
        check_returns(function, function(*arguments), extra)


def every_trajectory():
    """One trajectory of each class of :mod:`closedchain.trajectories` (the protocol aside)."""
    line = trajectories.Line((0.0, 1.0), (0.2, 1.1), 1.0, "minimum_jerk")
    return [
        line,
        trajectories.Circle((0.5, 1.0), 0.1, 2.0, 0.3, -1),
        trajectories.FigureEight((0.5, 1.0), 0.2, 0.1, 2.0),
        trajectories.Hold((0.4, 1.2)),
        trajectories.Turning(line, 0.1, 0.5, 0.8, "constant"),
        trajectories.CallableTrajectory(lambda t: ((t, 1.0), (1.0, 0.0), (0.0, 0.0), (0, 0))),
    ]


def test_every_trajectory_samples_its_documented_shapes():
    """Each class's ``sample`` returns a TrajectorySample whose arrays have their documented
    (2,) and whose angles are scalars, before, at and inside a jump and after the end; its
    ``distance_to_path`` returns a float, ~0 at a point it sampled on the path."""
    documented = dict(sections(trajectories.TrajectorySample.__doc__)["Attributes"])
    scalars = [n for names, kind in documented.items() if kind == "float" for n in names]
    assert len(scalars) == 4  # the guard: angle and its three derivatives
    kinds = set()
    for trajectory in every_trajectory():
        kinds.add(type(trajectory))
        for t in (-0.1, 0.0, 0.4, 1.0, 1.5):
            sample = trajectory.sample(t)
            check_returns(type(trajectory).sample, sample, {})
            assert isinstance(sample, trajectories.TrajectorySample)
            check_attributes(sample, {})
            assert all(np.ndim(getattr(sample, name)) == 0 for name in scalars)
        distance = trajectory.distance_to_path(trajectory.sample(0.4).position, 1.0)
        check_returns(type(trajectory).distance_to_path, distance, {})
        # 1e-9 m: t = 0.4 s is vertex 800 of the 2001-vertex polyline over [0, 1] s (the
        # curves' and the function's path), so only rounding (~1e-16 m) is left
        assert isinstance(distance, float) and 0.0 <= distance < 1e-9
    assert kinds == {
        getattr(trajectories, n) for n in trajectories.__all__ if isinstance(getattr(trajectories, n), type)
    } - {trajectories.TrajectorySample, trajectories.Trajectory}


# -------------------------------------------------------------- simulation and control
@pytest.fixture(scope="module")
def runs():
    """{name: (scenario, its run)} of three short runs (one shared controller each)."""
    out = {}
    for name in ("paper_line", "dual_arm_box", "three_finger_disc"):
        scenario = dataclasses.replace(load_scenario(SCENARIOS / f"{name}.toml"), duration=0.02)
        out[name] = scenario, run_scenario(scenario).result
    return out


def loop_cases(scenario, result):
    """(function, arguments, extra sizes) of the simulation's and control's functions; and
    the dataclass instances whose Attributes are checked."""
    mech = scenario.mechanism
    plant, controller = scenario.build()
    plant = ReducedPlant(mech, plant.torque_limit, backend="numpy")
    q, pose, tau = simulate_module.start_state(plant, controller, scenario.initial_position)
    x = np.concatenate([q, np.zeros_like(q), tau])
    data = plant.reset(q, pose, tau)
    u = np.ones_like(tau)
    linear = controller.linearization
    phi, drift, z = linear.evaluate(x)
    reference = controller.reference.sample(0.01)
    gains = controller.gains
    n_third, n_int = len(controller.system.third_order), mech.internal_count
    third = np.zeros(n_third)
    loop = dict(
        n=len(result.time), n_z=sum(linear.relative_degrees), n_third=n_third, n_columns=len(result.columns)
    )
    cases = [
        (simulate_module.start_torques, (plant, controller, q, pose), {}),
        (simulate_module.start_state, (plant, controller, scenario.initial_position), {}),
        (result_module.tracking_error, (result.position, result.position_desired), {}),
        (result_module.force_error, (result.internal, result.internal_desired), {}),
        (result.table, (), {}),
        (plant_module.saturated_torque, (tau, u, 0.01, 150.0), {}),
        (plant_module.clip_torque, (tau, 150.0), {}),
        (
            plant_module.rk4_period,
            (plant.derivative, data.state, lambda s: tau, 1e-3, 1),
            {"n_state": len(data.state)},
        ),
        (plant.configuration, (data.state,), {}),
        (plant.derivative, (data.state, tau), {}),
        (plant.outputs, (data.state, tau), {}),
        (plant.torque_at, (tau, u, 1e-3), {}),
        (plant.advance, (data.state, tau, u, 1e-3), {}),
        (linear.evaluate, (x,), {}),
        (linear.Phi, (x,), {}),
        (linear.drift, (x,), {}),
        (linear.normal_coordinates, (x,), {}),
        (linear.alpha, (x,), {}),
        (linear.beta, (x,), {}),
        (linear.control, (x, np.ones(len(q))), {}),
        (controller.__call__, (0.01, x), {}),
        (controller.law, (x, reference, phi, drift, z), {}),
        (reference.vector, (), {}),
        (ConstantForce(tuple(np.ones(n_int))).__call__, (0.0,), {}),
        (
            outer_inputs,
            (gains, third, third, third, third, np.zeros(n_int), np.ones(n_int), np.zeros(n_int)),
            {},
        ),
    ] + [(result.grasp_wrench, (k,), {"c": g.kind.constraints}) for k, g in enumerate(mech.grasps)]
    instances = [
        result,
        plant.observe(data),
        data,
        controller.evaluate(0.01, x),
        reference,
        linear.layout,
        gains,
    ]
    return mech, loop, cases, instances


def test_loop_functions_return_their_documented_shapes(runs):
    for scenario, result in runs.values():
        mech, loop, cases, instances = loop_cases(scenario, result)
        for function, arguments, extra in cases:
            check_returns(function, function(*arguments), sizes_of(mech, **loop, **extra))
        for instance in instances:
            check_attributes(instance, sizes_of(mech, **loop))


def test_outer_loop_and_lie_return_their_documented_shapes():
    loop = OuterLoop()
    gains = loop.channel_gains(2, 2)
    check_attributes(gains, {"n_third": 2, "n_int": 2})
    e = np.array([0.1, -0.2])
    for function, arguments in [
        (triple_integrator_gains, (PAPER_POSITION_POLES,)),
        (loop.channel_gains, (2, 2)),
        (loop.position_input, (e, e, e, e)),
        (loop.force_input, (e, e, e)),
        (ConstantSetpoint((0.3,)).__call__, (0.0,)),
    ]:
        check_returns(function, function(*arguments), {"n_self": 1})
    x = ca.SX.sym("x", 3)
    h = ca.vertcat(x[0], x[1])
    f, g = ca.vertcat(x[1], x[2], ca.SX(0)), ca.SX(ca.DM([[0, 0], [0, 1], [1, 0]]))
    check_returns(lie_derivative, lie_derivative(h, f, x), {"k": 2})
    linearization = io_linearize(f, g, h, x)
    check_attributes(linearization, {"n": 3, "m": 2, "n_z": sum(linearization.relative_degrees)})


# ------------------------------------------------------------------ nothing left out
@functools.cache
def _coverage():
    """docs/_gen/numpydoc_coverage.py, whose rule says which names are a module's own."""
    spec = importlib.util.spec_from_file_location("numpydoc_coverage", COVERAGE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def own_members(module_name: str):
    """(name, member, its attributes) of a module's own public names: defined there or, for
    a package, in its private modules; a class's attributes include those of its private
    base classes (the coverage count's rule: ``FiveBar``'s kinematics, the trajectories)."""
    module, coverage = importlib.import_module(f"closedchain.{module_name}"), _coverage()
    for name, member in vars(module).items():
        if not name.startswith("_") and coverage.is_own(member, module):
            yield name, member, coverage.class_members(member) if inspect.isclass(member) else {}


def _documented(module_name: str):
    """(key, function) of each function and method of a module with a Returns shape."""
    found = []
    for _, member, attributes in own_members(module_name):
        members = [member] + [m for n, m in attributes.items() if not n.startswith("_") or n == "__call__"]
        for item in members:
            item = getattr(item, "__func__", item)
            if inspect.isfunction(item) and any(
                documented_shape(kind) for _, kind in sections(item.__doc__).get("Returns", ())
            ):
                found.append((_key(item), item))
    return found


def test_every_documented_shape_is_evaluated(runs):
    evaluated = {_key(f) for name in ("paper_line", "redundant") for f, _, _ in model_cases(name)[1]}
    evaluated |= {_key(f) for f, _ in fivebar_cases()} | {_key(f) for f, _, _ in trajectory_cases()[1]}
    evaluated |= {_key(f) for f, _, _ in loop_cases(*runs["paper_line"])[2]}
    evaluated |= {
        _key(f)
        for f in (
            triple_integrator_gains,
            OuterLoop.channel_gains,
            OuterLoop.position_input,
            OuterLoop.force_input,
            ConstantSetpoint.__call__,
            lie_derivative,
        )
    }
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) > 80  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    for _, member, attributes in own_members(module_name):
        items = [member] + [m for n, m in attributes.items() if not n.startswith("__") or n == "__call__"]
        for item in items:
            item = getattr(item, "__func__", item)
            if not (inspect.isfunction(item) or inspect.isclass(item)):
                continue
            documented = {n for names, _ in sections(item.__doc__).get("Parameters", ()) for n in names}
            try:
                signature = set(inspect.signature(item).parameters)
            except (TypeError, ValueError):
                continue
            assert documented <= signature, (
                f"{item.__qualname__}: documents {sorted(documented - signature)}, not parameters"
            )


def test_the_internal_definition_of_the_redundant_chain_is_the_virtual_linkage():
    """The redundant chain's single internal coordinate is a member tension ('paper' needs
    two differences): a guard that its cases above exercise the virtual linkage."""
    mechanism = _redundant()
    with pytest.raises(ParameterError, match="virtual_linkage"):
        internal.check_internal_definition(mechanism, "paper")
    assert internal.internal_names(mechanism, "virtual_linkage") == ("tension.a-b",)
