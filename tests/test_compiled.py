"""The compiled control law and closed loop agree with the numpy reference.

The reference is :class:`TrajectoryForceController` (numpy, with its CasADi
VM Lie derivatives) and :func:`closedchain.simulate` on a
:class:`ReducedPlant`. The compiled path is generated C from the same model
functions, with a different but equivalent arithmetic: forward-mode Lie
derivatives, sin/cos of inverse trig functions rewritten algebraically, a
Householder solve instead of LAPACK's LU, and FMA contraction. Each of these
changes results by a few ulps times the conditioning: cond(Phi) stays below
~1e3 on these states (|sin theta2|, |sin theta4| > 0.2), so differences are
~1e-13 relative. The tolerance 1e-9 (relative, vector norm per sample, or the
largest deviation over a trajectory divided by the largest value) leaves a
margin of 1e4 while any real defect (a wrong sign, a wrong angle branch, a
missed clip) shows up at 1e-3 or more.

Everything compiles into a fresh cache folder, so the timings of this file
include compilation (~0.3 s per law, ~0.7 s per closed loop on 2 cores).
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from _random_states import LINK_SETS, extended_states, make_model
from closedchain import (Circle, FiveBar, Line, LinearizingFeedback, ReducedPlant,
                         TrajectoryForceController, simulate)
from closedchain.control.compiled import _codegen as compiled
from closedchain.control.compiled import (CompilationWarning, CompiledController, CompiledLaw,
                                          forward_linearization, law_function, operation_count,
                                          simplify_trigonometry)
from closedchain.errors import ShapeError, SingularConfigurationError, UnreachableError
from closedchain.simulation.compiled_loop import CompiledClosedLoop, simulate_compiled
from closedchain.trajectories import CallableTrajectory

RTOL = 1e-9
#: (link lengths (l0..l4), elbow signs, object mass): paper, two unequal sets, all four modes.
PARAMETER_SETS = (
    (LINK_SETS[0], (-1, 1), 10.0),
    (LINK_SETS[1], (1, -1), 7.5),
    (LINK_SETS[2], (1, 1), 12.0),
    (LINK_SETS[1], (-1, -1), 10.0),
)
PAPER_LINE = (Line((0.1, 0.1), (0.9, 0.1), 1.0), (0.05, 0.05), 1.0)
PAPER_CIRCLE = (Circle((0.5, 1.55), 0.25, 2.0), (0.8, 1.55), 2.0)


@pytest.fixture(scope="module", autouse=True)
def fresh_cache(tmp_path_factory):
    """Compile into an empty cache folder (timings include compilation)."""
    patch = pytest.MonkeyPatch()
    patch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path_factory.mktemp("closedchain-cache")))
    yield
    patch.undo()


def _reference_controller(model, reference, force):
    """The numpy controller with the given Cartesian sample and force set-point at every t."""
    trajectory = CallableTrajectory(lambda t: (reference[0:2], reference[2:4], reference[4:6],
                                               reference[6:8]))
    return TrajectoryForceController(model, trajectory,
                                     force_setpoint=lambda t: (force[0:2], force[2:4]))


def _random_cases(model, rng, n):
    """n (x, reference, force): states from the tests' sampler, desired points reachable."""
    states = extended_states(model, rng, n)
    targets = extended_states(model, rng, n)   # their object positions are reachable
    cases = []
    for x, target in zip(states, targets):
        reference = np.concatenate([model.object_position(target[0:2]), rng.normal(0, 1, 6)])
        cases.append((x, reference, rng.normal(0, 2, 4)))
    return cases


def _relative(actual, expected):
    return float(np.max(np.abs(np.asarray(actual) - expected)) / np.max(np.abs(expected)))


@pytest.mark.parametrize("lengths, signs, mass", PARAMETER_SETS)
def test_law_matches_reference_at_random_states(lengths, signs, mass):
    model = make_model(lengths, signs, mass=mass)
    law = CompiledLaw(model)
    assert law.kind == "c-extension", law.library.message
    rng = np.random.default_rng(11)
    for x, reference, force in _random_cases(model, rng, 100):
        expected = _reference_controller(model, reference, force).evaluate(0.0, x)
        u, cond_phi, cond_gamma = law.evaluate(x, reference, force)
        assert np.linalg.norm(u - expected.u) <= RTOL * np.linalg.norm(expected.u)
        np.testing.assert_array_equal(law(x, reference, force), u)
        # cond_2 <= ||Phi||_F ||Phi^-1||_F <= 4 cond_2 (n = 4)
        assert expected.condition_number * (1 - RTOL) <= cond_phi
        assert cond_phi <= 4.0 * expected.condition_number * (1 + RTOL)
        gamma = model.left_arm.jacobian(model.left_arm.inverse_kinematics(reference[0:2]))
        assert cond_gamma == pytest.approx(np.linalg.cond(gamma), rel=RTOL)


def test_forward_lie_derivatives_match_io_linearize():
    """forward_linearization (jtimes) gives io_linearize's Phi, drift and z."""
    for lengths, signs, mass in PARAMETER_SETS[:2]:
        model = make_model(lengths, signs, mass=mass)
        x = ca.SX.sym("x", 8)
        forward = ca.Function("forward", [x], list(forward_linearization(model, x)))
        reference = LinearizingFeedback(model)
        for state in extended_states(model, np.random.default_rng(3), 30):
            for actual, expected in zip(forward(state), reference.evaluate(state)):
                actual = np.asarray(actual).reshape(np.shape(expected))
                assert _relative(actual, expected) <= 1e-12


def test_trig_simplification_keeps_values_and_drops_closure_angles():
    model = make_model(LINK_SETS[1], (1, -1))
    plain = law_function(model, simplify=False)
    simple = simplify_trigonometry(plain)
    before, after = operation_count(plain), operation_count(simple)
    # the right arm's closure angles (acos, two atan2) only feed sin/cos: they vanish;
    # the desired left-arm angles remain (the position error needs them)
    assert after["by_op"].get("ACOS", 0) == 1 and after["by_op"].get("ATAN2", 0) == 2
    assert before["by_op"]["ACOS"] == 2 and after["transcendental"] < before["transcendental"]
    for x, reference, force in _random_cases(model, np.random.default_rng(5), 20):
        for a, b in zip(plain(x, reference, force), simple(x, reference, force)):
            assert _relative(np.asarray(a), np.asarray(b)) <= 1e-12


def _paper_runs(trajectory, start, duration, plant_mass=10.0, substeps=4):
    model = FiveBar()
    plant = ReducedPlant(replace(model, object_mass=plant_mass), torque_limit=150.0,
                         substeps=substeps)
    controller = TrajectoryForceController(model, trajectory)
    reference = simulate(plant, controller, initial_position=start, duration=duration)
    fast = simulate_compiled(plant, controller, initial_position=start, duration=duration)
    return reference, fast


@pytest.mark.parametrize("case, plant_mass, substeps", [
    (PAPER_LINE, 10.0, 4), (PAPER_CIRCLE, 10.0, 4), (PAPER_LINE, 15.0, 2)],
    ids=["line", "circle", "line-mass-mismatch-2-substeps"])
def test_trajectories_match_reference(case, plant_mass, substeps):
    reference, fast = _paper_runs(*case, plant_mass=plant_mass, substeps=substeps)
    assert reference.success and fast.success, (reference.message, fast.message)
    assert fast.time.shape == reference.time.shape
    assert np.max(np.abs(reference.torque)) == 150.0   # saturation is exercised
    for name in ("position", "velocity", "theta", "theta_dot", "torque", "torque_rate",
                 "force_left", "force_right", "interaction_force", "position_desired",
                 "interaction_force_desired"):
        assert _relative(getattr(fast, name), getattr(reference, name)) <= RTOL, name
    ratio = fast.condition_number / reference.condition_number   # the documented bound
    assert np.all(ratio >= 1 - RTOL) and np.all(ratio <= 4 * (1 + RTOL))


@pytest.mark.parametrize("line", [
    Line((0.5, 1.2), (0.5, 2.3), 0.5),      # the desired point leaves the left arm's reach
    Line((-0.5, 0.5), (-1.1, 0.2), 0.5),    # the right arm is dragged through its stretched pose
], ids=["desired-unreachable", "plant-non-finite"])
def test_failure_is_reported_like_the_reference(line):
    """A failing run stops at the same sample with the same status and message."""
    model = FiveBar()
    plant = ReducedPlant(model, torque_limit=150.0)
    controller = TrajectoryForceController(model, line)
    kwargs = dict(initial_position=line.start, duration=0.5)
    reference = simulate(plant, controller, **kwargs)
    fast = simulate_compiled(plant, controller, **kwargs)
    assert not reference.success
    assert (fast.status, fast.message) == (reference.status, reference.message)
    assert fast.time.shape == reference.time.shape
    assert _relative(fast.torque, reference.torque) <= RTOL


def test_singular_state_raises_like_the_reference():
    model = FiveBar()
    law = CompiledLaw(model)
    x = np.array([1.0, 1e-5, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0])     # left elbow nearly stretched
    reference, force = np.array([0.5, 1.0, 0, 0, 0, 0, 0, 0]), np.array([1.0, 1.5, 0, 0])
    with pytest.raises(SingularConfigurationError):
        _reference_controller(model, reference, force).evaluate(0.0, x)
    with pytest.raises(SingularConfigurationError):
        law(x, reference, force)
    with pytest.raises(ShapeError):
        law(np.zeros(7), reference, force)


def test_compiled_controller_is_a_drop_in():
    model = FiveBar()
    trajectory, start, _ = PAPER_CIRCLE
    controller = TrajectoryForceController(model, trajectory)
    twin = CompiledController.from_controller(controller)
    for t, x in zip(np.linspace(0, 2, 10), extended_states(model, np.random.default_rng(8), 10)):
        expected = controller(t, x)
        assert np.linalg.norm(twin(t, x) - expected) <= RTOL * np.linalg.norm(expected)
    # through the Controller protocol, in the reference loop
    plant = ReducedPlant(model, torque_limit=150.0)
    runs = [simulate(plant, c, initial_position=start, duration=0.1) for c in (controller, twin)]
    for name in ("position", "torque", "torque_rate"):
        assert _relative(getattr(runs[1], name), getattr(runs[0], name)) <= RTOL, name


def test_vm_fallback_gives_the_same_numbers():
    model = make_model(LINK_SETS[2], (1, 1), mass=12.0)
    c_law, vm_law = CompiledLaw(model), CompiledLaw(model, backend="vm")
    assert (c_law.kind, vm_law.kind) == ("c-extension", "vm")
    for x, reference, force in _random_cases(model, np.random.default_rng(2), 30):
        for a, b in zip(c_law.evaluate(x, reference, force), vm_law.evaluate(x, reference, force)):
            assert _relative(np.asarray(a), np.asarray(b)) <= 1e-12
    trajectory, start, _ = PAPER_LINE
    plant, controller = ReducedPlant(FiveBar()), TrajectoryForceController(FiveBar(), trajectory)
    runs = [CompiledClosedLoop(plant, controller, backend=backend).simulate(
        initial_position=start, duration=0.3) for backend in ("c", "vm")]
    for name in ("position", "torque", "torque_rate", "force_left"):
        assert _relative(getattr(runs[1], name), getattr(runs[0], name)) <= 1e-12, name


def test_no_compiler_falls_back_with_a_warning(monkeypatch):
    monkeypatch.setattr(compiled, "_compiler", lambda: None)
    compiled._LOADED.clear()
    with pytest.warns(CompilationWarning, match="no C compiler"):
        law = CompiledLaw(FiveBar())
    assert law.kind == "vm"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(RuntimeError, match="no C compiler"):
            CompiledLaw(FiveBar(), backend="c")


@pytest.mark.parametrize("lengths, signs, mass", PARAMETER_SETS[1:3])
def test_start_state_matches_reference(lengths, signs, mass):
    """The compiled equilibrium start (theta1 wrapped, static torques) and its errors."""
    model = make_model(lengths, signs, mass=mass)
    plant = ReducedPlant(model, torque_limit=1e6)
    controller = TrajectoryForceController(model, PAPER_LINE[0])
    loop = CompiledClosedLoop(plant, controller)
    for target in extended_states(model, np.random.default_rng(4), 10):
        position = model.object_position(target[0:2])
        theta = model.inverse_kinematics(position)[0:2]
        for choice in ("equilibrium", "zero"):
            tau = (model.equilibrium_torques(theta, (1.0, 1.5)) if choice == "equilibrium"
                   else np.zeros(4))
            expected = np.concatenate([theta, np.zeros(2), tau])
            assert _relative(loop.initial_state(position, choice), expected) <= RTOL
    with pytest.raises(UnreachableError):
        loop.initial_state((5.0, 5.0))
