"""Documented array shapes are the shapes returned, for the 3-D modules (issue 12; the
planar core is tests/test_documented_shapes.py, whose numpydoc reader this uses).

Every function of the 3-D modules with a documented ``Returns`` shape, and the array
attributes of their NamedTuples and dataclasses, are evaluated at one closure-consistent
state of two UR5s holding a box (tests/_closed3d_states.py): two rigid grasps (n_q =
n_c = 12, n_int = 6, no self-motion) and a rigid and a point grasp (n_c = 9, n_int = 3,
three self-motion joints: sizes that differ, so that a swapped symbol shows), compared
with their docstrings' ``shape (...)`` after the size symbols (n_q, n_c, n_int, n_arm,
...) are given their values (the UR5's square 6 x 6 Jacobian cannot tell (6, n_arm) from
(n_arm, 6)). The controller's
methods and the run's result need the controller's linearization (seconds to derive):
they are checked in tests/test_control3d.py on its module's controller
(:func:`controller_cases`, ``test_result_arrays_have_their_documented_shapes``).
Symbolic (CasADi) results are compared with their documented ``(k, 1)`` columns.
"""

from __future__ import annotations

import functools
import importlib

import casadi as ca
import numpy as np
import pytest

pytest.importorskip("pinocchio")  # example-robot-data (the UR5 URDF) comes with it
pytest.importorskip("scipy")

import _closed3d_states as cs  # noqa: E402
from test_documented_shapes import (  # noqa: E402
    _documented,
    _expected,
    _key,
    check_attributes,
    check_returns,
    sections,
    shape_of,
)

from closedchain import trajectories3d as t3
from closedchain.control import outputs3d
from closedchain.control.controller3d import TrajectoryForceController3D, rotation_jet
from closedchain.model import assembly3d, closure3d, dynamics3d, internal3d, statics3d
from closedchain.model import urdf as u
from closedchain.simulation.plant3d import ReducedPlant3D

#: The 3-D modules whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated here or by :func:`controller_cases`.
MODULES = (
    "model.urdf",
    "model._urdf_records",
    "model.mechanism3d",
    "model.closure3d",
    "model._closure3d_records",
    "model.dynamics3d",
    "model.internal3d",
    "model.assembly3d",
    "model.statics3d",
    "trajectories3d",
    "simulation.plant3d",
    "simulation.loop3d",
    "simulation.mujoco3d",
    "simulation.pinocchio_plant3d",
    "control.outputs3d",
    "control.controller3d",
    "control._reference3d",
)
#: Those evaluated by test_control3d's controller (:func:`controller_cases`).
CONTROLLER_METHODS = (
    TrajectoryForceController3D.check_conditioning,
    TrajectoryForceController3D.law,
    TrajectoryForceController3D.evaluate,
    TrajectoryForceController3D.__call__,
)
MECH = cs.pair("ur5", "ur5")
SIZES = {"n_q": 12, "n_c": 12, "n_int": 6, "n_self": 0, "n_arm": 6}
#: The point-grasped arm's self-motion outputs (n_arm - c = 3 of them).
WRISTS = tuple(f"right.wrist_{k}_joint" for k in (1, 2, 3))


def check_fields(instance, sizes: dict) -> None:
    """A NamedTuple's array fields have the shapes of its class's Attributes section."""
    cls = type(instance)
    entries = {name: kind for names, kind in sections(cls.__doc__).get("Attributes", ()) for name in names}
    assert set(cls._fields) <= set(entries), (
        f"{cls.__name__}: undocumented {sorted(set(cls._fields) - set(entries))}"
    )
    for name in cls._fields:
        value, expected = getattr(instance, name), _expected(entries[name], sizes)
        if expected is not None and value is not None:
            assert shape_of(value) == expected, (
                f"{cls.__name__}.{name}: shape {shape_of(value)}, documented {entries[name]}"
            )


@functools.cache
def _chain(kind: str):
    """(mechanism, one closure-consistent state, sizes, self-motion joints)."""
    if kind == "rigid":
        mech, sizes, joints = MECH, SIZES, ()
    else:
        mech = cs.pair("ur5", "ur5", kinds=("rigid", "point"))
        sizes, joints = {**SIZES, "n_c": 9, "n_int": 3, "n_self": 3}, WRISTS
    state = cs.states(mech, [cs.SEEDS["ur5"]] * 2, 1, np.random.default_rng(3))[0]
    return mech, state, sizes, joints


@pytest.fixture(scope="module", params=["rigid", "point"])
def chain(request):
    return _chain(request.param)


def model_cases(mech, s, joints=()):
    """(function, arguments, extra sizes) at the state s; and the tuples and dataclasses
    whose fields are checked."""
    MECH = mech  # noqa: N806
    arm, q_arm, v_arm = MECH.arms[0], s.q[:6], s.q_dot[:6]
    rotation = closure3d.object_state_3d(MECH, s.q).rotation
    q_sym, v_sym = ca.SX.sym("q", 12), ca.SX.sym("v", 12)
    sample = t3.LineTurn3D((0.0, 0.0, 0.45), (0.05, 0.0, 0.45), 1.0, angle=0.3).sample(0.4)
    system = outputs3d.ExtendedSystem3D(MECH, joints)
    wrenches = [ca.SX.sym(f"w{k}", g.kind.constraints) for k, g in enumerate(MECH.grasps)]
    cases = [
        (u.quaternion_matrix, (MECH.grasps[0].orientation,), {}),
        (u.mass_matrix, (arm, q_arm), {}),
        (u.bias_forces, (arm, q_arm, v_arm), {}),
        (u.inverse_dynamics, (arm, q_arm, v_arm, v_arm), {}),
        (u.tip_jacobian, (arm, q_arm), {}),
        (u.tip_drift, (arm, q_arm, v_arm), {}),
        (closure3d.vee, (np.arange(9.0).reshape(3, 3),), {}),
        (closure3d.closure_errors_3d, (MECH, s.q), {}),
        (closure3d.closure_rate_errors_3d, (MECH, s.q, s.q_dot), {}),
        (internal3d.grasp_matrix_3d, (MECH, rotation), {}),
        (internal3d.internal_matrix_3d, (MECH, rotation), {}),
        (internal3d.internal_basis_3d, (MECH, rotation), {}),
        (internal3d.line_frame, (MECH,), {}),
        (assembly3d.assemble_3d, (MECH, s.position, s.rotation, (s.q[:6], s.q[6:])), {}),
        (statics3d.static_torques_3d, (MECH, s.q, np.ones(MECH.internal_count)), {}),
        (sample.position_jet, (), {}),
        (t3.axis_rotation, ((0.0, 0.0, 1.0), 0.3), {}),
        (t3.plane_axes, ((1.0, 1.0, 0.0),), {}),
        (outputs3d.gibbs_chart, (rotation, np.eye(3)), {}),
        (system.pose_outputs, (q_sym,), {}),
        (system.dynamics, (ca.SX.sym("x", 36),), {}),
        (system.outputs, (q_sym, ca.SX(rotation), wrenches), {}),
        (rotation_jet, (sample,), {}),
    ]
    records = [
        u.tip_pose(arm, q_arm),
        u.link_frames(arm, q_arm),
        arm.limits,
        closure3d.object_state_3d(MECH, s.q, s.q_dot),
        closure3d.tip_terms(MECH, q_sym, v_sym)[0],
        dynamics3d.constrained_dynamics_3d(MECH, s.q, s.q_dot, s.tau),
    ]
    return cases, records, [sample]


def plant_cases(mech, s):
    plant = ReducedPlant3D(mech, substeps=1)
    data = plant.reset(s.q, s.tau)
    x, tau = ca.SX.sym("s", 24), ca.SX.sym("tau", 12)
    still = ca.Function("still", [x, tau], [ca.SX.zeros(24)])  # any s' will do for shapes
    cases = [
        (plant.derivative, (x, tau), {}),
        (plant.period_graph, (x, tau, ca.SX.sym("u", 12), 1e-3, still), {}),
    ]
    return cases, [plant.observe(data)], [data]


def controller_cases(controller, x):
    """(function, arguments) of the controller's methods at the state x (used by
    tests/test_control3d.py on its controller)."""
    phi, drift, z = controller.linearization.evaluate(x)
    reference = controller.reference(0.01)
    cases = [
        (controller.check_conditioning, (0.01, x, phi)),
        (controller.law, (reference, phi, drift, z)),
        (controller.evaluate, (0.01, x)),
        (controller.__call__, (0.01, x)),
    ]
    assert {_key(f) for f, _ in cases} == {_key(f) for f in CONTROLLER_METHODS}
    return cases, {"n_z": len(z)}


def check_cases(cases, records, instances, sizes=SIZES):
    for function, arguments, extra in cases:
        check_returns(function, function(*arguments), {**sizes, **extra})
    for record in records:
        check_fields(record, sizes)
    for instance in instances:
        check_attributes(instance, sizes)


@functools.cache
def _cases(kind: str):
    """The model's and the plant's cases of one chain (built once: the CasADi graphs)."""
    mech, state, _, joints = _chain(kind)
    return model_cases(mech, state, joints), plant_cases(mech, state)


def test_model_functions_return_their_documented_shapes(chain, request):
    check_cases(*_cases(request.node.callspec.params["chain"])[0], chain[2])


def test_plant_functions_return_their_documented_shapes(chain, request):
    check_cases(*_cases(request.node.callspec.params["chain"])[1], chain[2])


def test_mujoco_accelerations_have_their_documented_shapes(chain):
    pytest.importorskip("mujoco")
    from closedchain.simulation.mujoco3d import MujocoPlant3D

    mech, state, sizes, _ = chain
    plant = MujocoPlant3D(mech)
    data = plant.reset(state.q, state.tau)
    check_returns(MujocoPlant3D.accelerations, plant.accelerations(data), sizes)
    check_fields(plant.observe(data), sizes)
    check_attributes(data, sizes)


def test_every_documented_shape_is_evaluated():
    (cases, _, _), (plant, _, _) = _cases("rigid")
    evaluated = {_key(f) for f, _, _ in cases + plant}
    evaluated |= {_key(f) for f in CONTROLLER_METHODS} | {
        _key(importlib.import_module("closedchain.simulation.mujoco3d").MujocoPlant3D.accelerations)
    }
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) > 25  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    from test_documented_shapes import test_documented_parameters_are_in_the_signature as check

    check(module_name)
