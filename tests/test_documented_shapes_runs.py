"""Documented array shapes are the shapes returned, for the scenario, the first-moment study,
the remedies' file options, the failure detector and the 3-D comparison figure (issue 12's
fourth pass; the numpydoc reader is tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of their dataclasses, are evaluated at valid inputs: the scenario's fields on
the paper's five-bar (pose_size = 2, n_int = 2), the dual-arm box (pose_size = 3, n_int =
3) and a redundant chain (n_self = 1, n_int = 1: sizes that differ, so that a swapped
symbol shows); the detector on the paper's line, stepped past its window so that its
memory holds every array (n_q = 4, n_third = 2) and its alarm fires. A documented shape that is not the
returned one, a symbol the test cannot resolve, a documented function no case evaluates,
a documented parameter that is not in the signature, or a public name without the
sections it needs fails.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import _chain, _documented, _key, check_attributes, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature

from closedchain.analysis import first_moment
from closedchain.analysis.config import load_scenario
from closedchain.analysis.scenario import Scenario
from closedchain.control import _failure_fit
from closedchain.control.failure_detection import (
    LOOK_BACK,
    DetectingFailoverController,
    ResidualDetection,
    motion_residual,
    single_joint_fit,
)
from closedchain.simulation import simulate as _simulate  # noqa: F401 - the package's init
from closedchain.trajectories import Hold

simulate_module = importlib.import_module("closedchain.simulation.simulate")
#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below.
MODULES = (
    "analysis.scenario",
    "analysis.remedy_options",
    "analysis.first_moment",
    "control.failure_detection",
    "control._failure_fit",
    "errors",
    "interfaces.comparison_plots3d",
)
SCENARIOS = resources.files("closedchain") / "scenarios"
WINDOW = 3  # samples: the detector's history fills fast


def scenarios():
    """(scenario, its sizes) on three chains of different sizes."""
    out = [load_scenario(SCENARIOS / f"{name}.toml") for name in ("paper_line", "dual_arm_box")]
    mechanism, pose, motion, _ = _chain("redundant")
    out.append(
        Scenario(
            "redundant",
            Hold(pose[:2]),
            pose,
            0.1,
            mechanism,
            force_setpoint=(2.0,),
            initial_self_motion=motion,
            self_motion_setpoint=motion,
        )
    )
    out.append(first_moment.com_offset_case("dual_arm_box", (0.04, 0.02), 1.5))
    out.append(first_moment.law_scenario(out[-1], "first_moment"))
    return [(s, sizes_of(s.mechanism)) for s in out]


def test_scenarios_have_their_documented_shapes():
    cases = scenarios()
    assert {sizes["n_self"] for _, sizes in cases} == {0, 1}  # the guard: sizes differ
    assert {sizes["n_int"] for _, sizes in cases} == {1, 2, 3}
    for scenario, sizes in cases:
        check_attributes(scenario, sizes)


@functools.cache
def _detector():
    """(detector, x, its memories over 3 WINDOW + 2 samples, sizes) at the paper line's start."""
    scenario = dataclasses.replace(load_scenario(SCENARIOS / "paper_line.toml"), duration=0.02)
    plant, controller = scenario.build()
    q, _, tau = simulate_module.start_state(plant, controller, scenario.initial_position)
    x = np.concatenate([q, np.zeros_like(q), tau])
    detector = DetectingFailoverController(
        controller, ResidualDetection(window=WINDOW, armed_after=0.0, time_constant=0.0)
    )
    memories = [detector.initial_memory(x, torque_limit=150.0, control_period=1e-3)]
    for k in range(3 * WINDOW + 2):
        memories.append(detector.evaluate(1e-3 * k, x, memories[-1]).memory)
    sizes = sizes_of(
        scenario.mechanism, n_third=len(controller.system.third_order), m=len(memories[-1].history)
    )
    return detector, x, memories, sizes


def detector_cases():
    detector, x, memories, sizes = _detector()
    last = memories[-1]
    matrix = detector.linearization.Phi(x)[detector.system.third_order]
    change = last.history - last.history[0]
    return [
        (detector.__call__, (0.0, x, last)),
        (detector.initial_memory, (x,)),
        (motion_residual, (last.rate, last.accel, last.rate, last.accel, 1e-3)),
        (single_joint_fit, (matrix, change[-1])),
        (_failure_fit.lagged, (change[:, 0], 0.5)),
        (_failure_fit.fit_onset, (change, matrix[:, 0], last.commanded[:, 0], 0.5)),
    ], sizes


def test_the_detector_returns_its_documented_shapes():
    detector, _, memories, sizes = _detector()
    assert memories[-1].history is not None and memories[-1].rate is not None  # the guard
    assert sizes["n_third"] != sizes["n_q"]
    # the measured state stands still while the law commands torque rates: the detector
    # finds a "failure" (its alarm stops the history), so its record is checked too
    detected = memories[-1].detected
    assert detected is not None
    check_attributes(detected, sizes)
    for memory in memories:  # m: the samples so far, up to LOOK_BACK windows + 1
        m = 0 if memory.history is None else len(memory.history)
        assert m <= LOOK_BACK * WINDOW + 1
        check_attributes(memory, {**sizes, "m": m})
    cases, sizes = detector_cases()
    for function, arguments in cases:
        check_returns(function, function(*arguments), sizes)


# ------------------------------------------------------------------ nothing left out
def test_every_documented_shape_is_evaluated():
    evaluated = {_key(f) for f, _ in detector_cases()[0]}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 4  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
