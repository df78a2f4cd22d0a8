"""Documented array shapes are the shapes returned, for the engines' planar plants, the
run checks, the 3-D path checks, the drawing and animation helpers and the URDF reader
(issue 12; the planar core is tests/test_documented_shapes.py, whose numpydoc reader this
uses, the 3-D model tests/test_documented_shapes3d.py).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of their dataclasses and NamedTuples, are evaluated at valid inputs: the MuJoCo
and Pinocchio plants at the closed start of the paper's five-bar (a point object, n_q =
4, n_c = 4) and of the dual-arm box (a rigid object, n_q = 6, n_c = 6: sizes that differ,
so that a swapped symbol shows); the 3-D path checks on the three-finger ball, shortened
to 10 ms (n_q = n_c = 9, n_int = 3: k = 11 samples); the 3-D scene of a result made of
those samples. The documented shapes are compared with the returned ones after the size
symbols are given their values; a documented function that no case evaluates fails, and
so does a documented parameter that is not in the signature.
"""

from __future__ import annotations

import dataclasses
import types
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import (
    _chain,
    _documented,
    _expected,
    _key,
    check_attributes,
    check_returns,
    sections,
    shape_of,
    sizes_of,
)
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature

from closedchain.analysis import path_checks as pc
from closedchain.analysis import path_checks3d as pc3
from closedchain.analysis.config3d import load_scenario_3d
from closedchain.interfaces import _draw3d, animate3d, drawing
from closedchain.model import _urdf_parse
from closedchain.model._urdf_robots import shipped_urdf
from closedchain.model.statics import assemble
from closedchain.simulation.noise import SensorNoise

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below (:func:`evaluated_keys`).
MODULES = (
    "analysis.reproduction.claims",
    "analysis.reproduction.study",
    "analysis.reproduction.report",
    "analysis.validation.study",
    "analysis.validation.study3d",
    "analysis.validation.report",
    "analysis.validation.report3d",
    "analysis.metrics",
    "analysis.path_checks",
    "analysis.path_checks3d",
    "analysis.batch",
    "analysis.schema",
    "interfaces.plots",
    "interfaces.run_plots",
    "interfaces.run_plots3d",
    "interfaces.drawing",
    "interfaces.animate",
    "interfaces.animate3d",
    "interfaces._draw3d",
    "interfaces.output",
    "interfaces.progress",
    "interfaces.interrupts",
    "model._urdf_parse",
    "model._urdf_xml",
    "model._urdf_robots",
    "simulation.mujoco_plant",
    "simulation.pinocchio_plant",
    "simulation.noise",
    "simulation.limits",
)
FINGERS = resources.files("closedchain") / "scenarios" / "three_finger_ball.toml"
PLANAR = ("paper_line", "dual_arm_box")


def check_fields(instance, sizes: dict) -> None:
    """A NamedTuple's array fields have the shapes of its class's Attributes section."""
    cls = type(instance)
    entries = {name: kind for names, kind in sections(cls.__doc__).get("Attributes", ()) for name in names}
    assert set(cls._fields) <= set(entries), f"{cls.__name__}: undocumented fields"
    for name in cls._fields:
        value, expected = getattr(instance, name), _expected(entries[name], sizes)
        if expected is not None and value is not None:
            assert shape_of(value) == expected, (
                f"{cls.__name__}.{name}: shape {shape_of(value)}, documented {entries[name]}"
            )


# ------------------------------------------------------------------ planar, no engine
def outline_size(mechanism) -> int:
    """k of :func:`drawing.object_outline` as its docstring states it."""
    if mechanism.object.pose_size == 2:
        return 1
    return 5 if len(mechanism.grasps) == 2 else len(mechanism.grasps) + 1


def planar_cases(name: str):
    """(function, arguments, extra sizes) of the drawing, noise and unstack functions on
    one planar chain at its closed start."""
    mechanism, pose0, motion, _ = _chain(name)
    q, pose = assemble(mechanism, pose0, motion)
    count, rows, columns = 3, 2, 4
    mapped = np.arange(rows * count * columns, dtype=float).reshape(rows, count * columns)
    return (
        mechanism,
        q,
        pose,
        [
            (drawing.object_outline, (mechanism, pose), {"k": outline_size(mechanism)}),
            (drawing.scene_limits, (mechanism, [q, q + 0.1]), {}),
            (SensorNoise(0.01, 0.1, seed=3).samples, (5, mechanism.joint_count), {"count": 5}),
            (pc.unstack, (mapped, count), {"count": count, "r": rows, "c": columns}),
            (_urdf_parse.rpy_matrix, ((0.1, -0.2, 0.3),), {}),
            (_urdf_parse.axis_rotation, (np.array([0.0, 0.6, 0.8]), 0.4), {}),
        ],
    )


@pytest.mark.parametrize("name", PLANAR)
def test_planar_helpers_return_their_documented_shapes(name):
    mechanism, q, _, cases = planar_cases(name)
    for function, arguments, extra in cases:
        check_returns(function, function(*arguments), sizes_of(mechanism, **extra))
    # arm_points returns one array per arm (a list: its shape is per arm, in the prose)
    points = drawing.arm_points(mechanism, q)
    assert [p.shape for p in points] == [(arm.joint_count + 1, 2) for arm in mechanism.arms]


def test_the_urdf_reader_records_have_their_documented_shapes():
    chain = _urdf_parse.parse_chain(shipped_urdf("finger"), "palm", "fingertip", {})
    assert len(chain.bodies) == 3  # the guard: a finger of three joints
    check_attributes(chain, {})
    for body in chain.bodies:
        check_attributes(body, {})


# ------------------------------------------------------------------ the engines' plants
def plant_cases(kind: str, name: str):
    """(plant, data, cases) of one engine's plant at the chain's closed start."""
    pytest.importorskip(kind)
    from closedchain.simulation.mujoco_plant import MujocoPlant
    from closedchain.simulation.pinocchio_plant import PinocchioPlant

    mechanism, pose0, motion, _ = _chain(name)
    q, pose = assemble(mechanism, pose0, motion)
    plant = (MujocoPlant if kind == "mujoco" else PinocchioPlant)(mechanism)
    data = plant.reset(q, pose, np.linspace(1.0, 2.0, mechanism.joint_count))
    return plant, data, [(plant.accelerations, (data,), {})]


@pytest.mark.parametrize("name", PLANAR)
@pytest.mark.parametrize("kind", ["mujoco", "pinocchio"])
def test_engine_plants_return_their_documented_shapes(kind, name):
    plant, data, cases = plant_cases(kind, name)
    sizes = sizes_of(plant.model)
    for function, arguments, extra in cases:
        check_returns(function, function(*arguments), {**sizes, **extra})
    check_attributes(data, sizes)
    check_attributes(plant.observe(data), sizes)


# ------------------------------------------------------------------ 3-D checks and scene
@pytest.fixture(scope="module")
def fingers():
    """(scenario, its PathCheck3D, sizes): the three-finger ball's first 10 ms."""
    scenario = dataclasses.replace(load_scenario_3d(FINGERS), duration=0.01)
    path = pc3.check_scenario_3d(scenario)
    mechanism = scenario.mechanism
    sizes = {
        "k": len(path.time),
        "n_q": mechanism.joint_count,
        "n_int": mechanism.internal_count,
        "n_c": mechanism.constraint_count,
        "g": len(mechanism.grasps),
    }
    return scenario, path, sizes


def finger_result(scenario, path):
    """A SimulationResult3D-like record of the path's samples (the fields the scene reads)."""
    mechanism, k = scenario.mechanism, len(path.time)
    com = np.tile(np.asarray(scenario.trajectory.sample(0.0).position, float), (k, 1))
    rotation = np.tile(np.asarray(scenario.trajectory.sample(0.0).rotation, float), (k, 1, 1))
    internal = np.tile(np.asarray(scenario.internal_setpoint, float), (k, 1))
    return types.SimpleNamespace(
        time=path.time,
        theta=path.q,
        com=com,
        com_desired=com,
        rotation=rotation,
        internal=internal,
        internal_desired=internal,
        wrenches=np.ones((k, mechanism.constraint_count)),
    )


def finger_cases(scenario, path):
    """(function, arguments, extra sizes) of the 3-D checks, the scene and the frames."""
    mechanism = scenario.mechanism
    internal = np.tile(np.asarray(scenario.internal_setpoint, float), (len(path.time), 1))
    samples = np.array([0, 4, len(path.time) - 1])
    scene = _draw3d.scene_3d(finger_result(scenario, path), mechanism, samples=samples)
    fps, speed = 20.0, 0.004  # 10 ms of run at 4 ms per s: 50 frames and one
    frames = int(np.floor((path.time[-1] - path.time[0]) * fps / speed)) + 1
    return (
        scene,
        [
            (pc3.check_torques_3d, (mechanism, path.q, internal, scenario.torque_limits(), path.time), {}),
            (pc3.check_conditioning_3d, (scenario.controller(), path.q, path.tau, path.time), {}),
            (scene.bounds, (), {}),
            (_draw3d.equivalent_box, (mechanism,), {}),
            (animate3d.frame_samples, (path.time,), {"n_frames": frames}),
        ],
        {"s": len(samples)},
    )


def test_3d_checks_and_scene_return_their_documented_shapes(fingers):
    scenario, path, sizes = fingers
    check_fields(path, sizes)
    scene, cases, extra = finger_cases(scenario, path)
    check_attributes(scene, {**sizes, **extra})
    for arm, positions in zip(scenario.mechanism.arms, scene.frame_positions):
        assert positions.shape == (extra["s"], len(arm.joint_names) + 2, 3)
    for function, arguments, more in cases:
        keywords = {"fps": 20.0, "speed": 0.004} if function is animate3d.frame_samples else {}
        check_returns(function, function(*arguments, **keywords), {**sizes, **extra, **more})


# ------------------------------------------------------------------ nothing left out
def test_every_documented_shape_is_evaluated(fingers):
    evaluated = {_key(f) for f, _, _ in planar_cases("paper_line")[3]}
    evaluated |= {_key(f) for f, _, _ in finger_cases(*fingers[:2])[1]}
    from closedchain.simulation.mujoco_plant import MujocoPlant
    from closedchain.simulation.pinocchio_plant import PinocchioPlant

    evaluated |= {_key(MujocoPlant.accelerations), _key(PinocchioPlant.accelerations)}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 12  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
