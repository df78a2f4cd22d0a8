"""Documented array shapes are the shapes returned, for the Monte Carlo sweep's spec,
sampling and summary windows, and the sweep's command line and figures (issue 12; the
numpydoc reader is tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of their dataclasses, are evaluated at valid inputs on two sweep files of
different sizes: sweep_line.toml (the paper's five-bar: n_q = 4, pose_size = 2, n_int =
2) and the dual-arm box with a ``[sweep]`` table added (a rigid object: n_q = 6,
pose_size = 3, n_int = 3, so that a swapped symbol shows). No rollout is compiled: the
documented shapes are those of the draws and the window table. A documented shape that is
not the returned one, a symbol the test cannot resolve, a documented function no case
evaluates, a documented parameter that is not in the signature, or a public name without
the sections it needs fails.
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import _documented, _key, check_attributes, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature

from closedchain.analysis import sweep_summary
from closedchain.analysis.config import read_toml
from closedchain.analysis.metrics import FORCE_AFTER, TRACKING_AFTER
from closedchain.analysis.sweep_spec import Distribution, load_sweep, parse_sweep, sample_run

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below.
MODULES = (
    "analysis.sweep",
    "analysis.sweep_engine",
    "analysis.sweep_spec",
    "analysis.sweep_summary",
    "interfaces.sweep_cli",
    "interfaces.sweep_plots",
    "interfaces.comparison_plots",
    "interfaces.cli",
)
SCENARIOS = resources.files("closedchain") / "scenarios"
#: The dual-arm box's sweep: vectors of pose_size = 3 and n_int = 3 entries, a rigid
#: object's inertia, noise on every measured joint.
BOX_SWEEP = {
    "object_mass": {"uniform": [1.5, 2.5]},
    "object_inertia": {"uniform": [0.01, 0.03]},
    "initial_position": {"normal": [[-0.01, 0.59, 0.02], [0.005, 0.005, 0.01]]},
    "force_setpoint": {"uniform": [[-25.0, -0.1, -0.1], [-15.0, 0.1, 0.1]]},  # N, N m, N m
    "control_period": {"choice": [0.001, 0.002]},
    "sensor_noise": {"angle_std": 1e-4, "rate_std": {"uniform": [5e-4, 2e-3]}},
}


@functools.cache
def sweep_files():
    """{name: (scenario, spec)} of the two sweep files."""
    box = read_toml(SCENARIOS / "dual_arm_box.toml", "scenario file")
    return {
        "sweep_line": load_sweep(SCENARIOS / "sweep_line.toml"),
        "dual_arm_box": parse_sweep({**box, "sweep": BOX_SWEEP}, source="dual_arm_box+sweep"),
    }


def sample_cases(spec):
    """(function, arguments, extra sizes) of the draws of a spec's two vectors."""
    rng = np.random.default_rng(7)
    return [
        (Distribution.sample, (spec.initial_position, rng), {"size": spec.initial_position.size}),
        (Distribution.sample, (spec.force_setpoint, rng), {"size": spec.force_setpoint.size}),
    ]


def window_cases(scenario):
    k = 7  # samples: a stand-in run's times, across the metrics' windows
    time = np.linspace(0.0, 1.0, k)
    return [(sweep_summary.windows, (time, (TRACKING_AFTER, FORCE_AFTER[0]), scenario.limits), {"n": k})]


@pytest.mark.parametrize("name", ["sweep_line", "dual_arm_box"])
def test_sweep_draws_and_windows_have_their_documented_shapes(name):
    scenario, spec = sweep_files()[name]
    sizes = sizes_of(scenario.mechanism)
    # the guard: the vectors are the chain's (sizes that differ between the two files)
    assert spec.initial_position.size == sizes["pose_size"] and spec.force_setpoint.size == sizes["n_int"]
    for function, arguments, extra in sample_cases(spec) + window_cases(scenario):
        check_returns(function, function(*arguments), {**sizes, **extra})
    for index in (0, 1):
        run = sample_run(spec, scenario, 3, index)
        samples = int(round(scenario.duration / run.control_period)) + 1  # the docstring's rule
        check_attributes(run, {**sizes, "samples": samples})
        assert (run.object_inertia is None) == (name == "sweep_line")  # a rigid object's only


def test_every_documented_shape_is_evaluated():
    scenario, spec = sweep_files()["sweep_line"]
    evaluated = {_key(f) for f, _, _ in sample_cases(spec) + window_cases(scenario)}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 2  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
