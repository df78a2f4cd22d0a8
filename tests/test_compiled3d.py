"""The compiled 3-D closed loop agrees with simulate_3d; its model cache's key and flag.

Two UR5s holding a 2 kg box (the layout of tests/test_control3d.py; the Panda pair's law
takes minutes to compile, see benchmarks/bench_compiled3d.py). The loop runs on CasADi's
virtual machine here: the SAME step graph that is compiled to C (the backend changes only
who evaluates it; test_compiled.py checks VM against C for the planar step), so the test
costs no C compile of the 3-D law (about a minute at -O2 for two UR5s).

Agreement budget: the compiled step evaluates the same model graphs as simulate_3d but in a
different, equivalent arithmetic (the rewrites of ``optimize``, a Householder solve of Phi
instead of LAPACK's LU), which changes each result by a few roundings times cond(Phi)
(at most 145 along this run, 1e4 asserted): ~1e-12 per sample, not amplified by the
stable closed loop over 21 samples; measured 4.8e-15 (largest deviation over the largest
value, per array). RTOL = 1e-9 leaves a margin of 1000 at the worst conditioning while a
real defect (a wrong sign, a missed clip, the period's torque held from the wrong sample)
shows at 1e-4 or more.
"""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

import _closed3d_states as cs
from _compile_env import compile_settings  # noqa: F401  (autouse: -O0, session cache)
from closedchain.control.compiled import _codegen, _model_cache, model_library
from closedchain.control.controller3d import TrajectoryForceController3D
from closedchain.control.reference import ConstantForce
from closedchain.errors import ParameterError
from closedchain.model import object_state_3d, urdf
from closedchain.model.assembly3d import assemble_3d
from closedchain.model.mechanism3d import RigidBody
from closedchain.model.statics3d import static_torques_3d
from closedchain.simulation.compiled_loop3d import CompiledClosedLoop3D
from closedchain.simulation.compiled_step3d import step_key_3d, step_library_3d
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d
from closedchain.trajectories3d import LineTurn3D

RTOL = 1e-9  # compiled loop vs simulate_3d (module docstring)
H, DURATION = 2e-3, 0.04
MECH = cs.pair("ur5", "ur5")
SETPOINT = np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0])
DELTA = np.array([5.0, 0.5, -0.5, 0.3, -0.3, 0.4])  # start off the set-point


@pytest.fixture(scope="module")
def case():
    q0 = assemble_3d(MECH, cs.NOMINAL, np.eye(3), [cs.SEEDS["ur5"]] * 2)
    com0 = np.asarray(object_state_3d(MECH, q0).com)
    path = LineTurn3D(com0 + [0.01, -0.01, 0.01], com0 + [0.03, 0.0, 0.03], 0.5, (0.0, 0.0, 1.0), 0.1)
    controller = TrajectoryForceController3D(MECH, path, force_setpoint=ConstantForce(tuple(SETPOINT)))
    plant = ReducedPlant3D(MECH, torque_limit=60.0, substeps=1)  # the start is within the limit
    return plant, controller, q0, static_torques_3d(MECH, q0, SETPOINT + DELTA)


@pytest.fixture(scope="module")
def runs(case):
    plant, controller, q0, tau0 = case
    loop = CompiledClosedLoop3D(plant, controller, H, backend="vm")
    compiled = loop.simulate(q0=q0, tau0=tau0, duration=DURATION, exact_condition=True)
    bound = loop.simulate(q0=q0, tau0=tau0, duration=DURATION)
    reference = simulate_3d(plant, controller, q0=q0, tau0=tau0, duration=DURATION, control_period=H)
    return loop, compiled, bound, reference


def test_compiled_loop_agrees_with_simulate_3d(runs):
    """Every array of the result within RTOL of simulate_3d's (module docstring); the
    default condition_number is the bound cond_2 <= ||Phi||_F ||Phi^-1||_F <= n cond_2."""
    _, compiled, bound, reference = runs
    assert compiled.status == reference.status == "success"
    for name in reference.__dataclass_fields__:
        if name in ("status", "message", "failure"):  # the run's verdict, not an array
            continue
        ours, theirs = getattr(compiled, name), getattr(reference, name)
        assert np.shape(ours) == np.shape(theirs), name
        if np.size(theirs):
            # the closure error (~6e-10 m, the Baumgarte-held drift) is a difference of
            # positions of the chain's size: its roundings scale with those (the com's)
            scale = np.abs(reference.com if name == "closure_error" else theirs).max()
            assert np.abs(ours - theirs).max() <= RTOL * max(scale, 1e-300), name
    assert reference.condition_number.max() < 1e4  # the budget's conditioning
    assert np.abs(reference.torque).max() < 60.0  # no sample saturated: ...
    n = MECH.joint_count
    assert np.all(bound.condition_number >= reference.condition_number * (1 - 1e-9))
    assert np.all(bound.condition_number <= n * reference.condition_number * (1 + 1e-9))


def test_saturation_is_the_plant_s(case, runs):
    """A torque limit below the start's torques (an input of the same compiled step): the
    compiled torque state is clipped where simulate_3d's is (same RTOL)."""
    plant, controller, q0, tau0 = case
    clipped = dataclasses.replace(plant, torque_limit=0.9 * np.abs(tau0).max())
    loop = CompiledClosedLoop3D(clipped, controller, H, backend="vm")
    assert loop.library is runs[0].library  # not built again
    ours = loop.simulate(
        q0=q0, tau0=np.clip(tau0, -clipped.torque_limit, clipped.torque_limit), duration=5 * H
    )
    theirs = simulate_3d(
        clipped,
        controller,
        q0=q0,
        duration=5 * H,
        control_period=H,
        tau0=np.clip(tau0, -clipped.torque_limit, clipped.torque_limit),
    )
    assert np.isclose(np.abs(theirs.torque[1:]), clipped.torque_limit).any()  # clipped in the run
    np.testing.assert_allclose(ours.torque, theirs.torque, rtol=0, atol=RTOL * 60.0)


def test_key_follows_the_description(case, tmp_path):
    """step_key_3d: equal for equal descriptions (and torque limits: an input of the step),
    changed by the object's mass and by one byte of a URDF file (same path)."""
    plant, controller, _, _ = case
    key = step_key_3d(plant, controller)
    assert (
        step_key_3d(ReducedPlant3D(cs.pair("ur5", "ur5"), torque_limit=60.0, substeps=1), controller) == key
    )
    heavier = dataclasses.replace(MECH, object=RigidBody.box(2.1, (0.1, 0.3, 0.1), com=(0.01, 0.0, -0.005)))
    assert step_key_3d(ReducedPlant3D(heavier, torque_limit=60.0, substeps=1), controller) != key
    assert step_key_3d(dataclasses.replace(plant, torque_limit=61.0), controller) == key
    copy = tmp_path / "ur5.urdf"
    shutil.copyfile(urdf.example_robot_urdf("ur5"), copy)
    arms = tuple(dataclasses.replace(arm, urdf=str(copy)) for arm in MECH.arms)
    local = ReducedPlant3D(dataclasses.replace(MECH, arms=arms), substeps=1)
    before = step_key_3d(local, controller)
    assert step_key_3d(local, controller) == before != key
    text = copy.read_bytes()
    copy.write_bytes(text.replace(b"<robot", b"<robot ", 1))  # one byte more, same model
    assert step_key_3d(local, controller) != before


def test_second_load_finds_the_serialized_graph(case, runs):
    """A later process (the in-process cache emptied) finds the step by the model's key:
    ``model_cache`` is "graph" (VM: the serialized functions, no derivation), and the
    deserialized step gives the same rollout bit for bit."""
    plant, controller, q0, tau0 = case
    loop = runs[0]
    assert loop.library.model_cache in ("miss", "graph")
    _model_cache._BY_KEY.clear()
    again = step_library_3d(plant, controller, backend="vm")
    assert again.model_cache == "graph"
    x0 = np.concatenate([q0, np.zeros(q0.size), tau0])
    references = loop.table(3).vector
    parameters = loop.layout.parameters_of(H, plant.torque_limit, 3)
    first = loop.library.fast["rollout"](x0, references, parameters)
    second = again.fast["rollout"](x0, references, parameters)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)


def test_second_load_finds_the_compiled_library(tmp_path):
    """With a C compiler: the second load of a key (in-process caches emptied) is the
    compiled library itself (``model_cache`` "library"), built by nobody; a different key
    builds again."""
    if _codegen._compiler() is None:
        pytest.skip("no C compiler")
    import casadi as ca

    built = []

    def build():
        x = ca.SX.sym("x", 2)
        built.append(1)
        return [ca.Function("twice", [x], [2 * x])]

    first = model_library("test-key", build, directory=tmp_path)
    assert (first.model_cache, first.kind, len(built)) == ("miss", "c-extension", 1)
    _model_cache._BY_KEY.clear()
    _codegen._LOADED.clear()
    second = model_library("test-key", build, directory=tmp_path)
    assert (second.model_cache, len(built)) == ("library", 1)
    np.testing.assert_array_equal(second.fast["twice"](np.array([1.0, 2.0])), [2.0, 4.0])
    assert model_library("other-key", build, directory=tmp_path).model_cache == "miss"


def test_bad_plant_is_one_line(case):
    _, controller, _, _ = case
    with pytest.raises(ParameterError, match="plant = str: the compiled 3-D loop needs a ReducedPlant3D"):
        CompiledClosedLoop3D("plant", controller)
