"""Documented array shapes are the shapes returned, for the compiled law, the compiled
steps and loops and their checks (issue 12, the compiled pass; the numpydoc reader is
tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape is evaluated at a
valid input: the compiled law and controller of the paper's five-bar (n_q = 4, on CasADi's
virtual machine: the same graph the C evaluates, no compile), the checks' suspects on a
crafted rollout whose flagged rows are known (a NaN, a bound at the limit), and the 3-D
step's parameters of a two-UR5-sized layout (n_q = 12, so 1 + n_q differs from the other
sizes). A documented shape that is not the returned one, a symbol the test cannot resolve,
a documented function no case evaluates, or a documented parameter that is not in the
signature fails.
"""

from __future__ import annotations

import functools
import importlib
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import _documented, _key, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature
from test_documented_shapes_analysis import _coverage

from closedchain.analysis.config import load_scenario
from closedchain.control.compiled import CompiledController
from closedchain.simulation import compiled_checks
from closedchain.simulation.compiled_step3d import StepLayout3D

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below (:func:`test_every_documented_shape_is_evaluated`).
MODULES = (
    "control.compiled",
    "simulation.compiled_checks",
    "simulation.compiled_step3d",
    "simulation.compiled_loop3d",
)
SCENARIOS = resources.files("closedchain") / "scenarios"


@functools.cache
def _paper():
    """(mechanism, controller, compiled controller on the VM, x, reference vector at t = 0)."""
    scenario = load_scenario(SCENARIOS / "paper_line.toml")
    _, controller = scenario.build()
    compiled = CompiledController(controller, backend="vm")
    mechanism = controller.system.mechanism
    n = mechanism.joint_count
    # a state near the start (q of the scenario's chain at rest, a small torque): any x
    # where Phi is regular serves, the shapes do not depend on it
    from closedchain.model.statics import assemble

    q, _ = assemble(mechanism, scenario.initial_position, scenario.initial_self_motion)
    x = np.concatenate([np.asarray(q, float), np.zeros(n), np.linspace(0.5, 1.0, n)])
    return mechanism, controller, compiled, x, controller.reference.sample(0.0).vector()


def law_cases():
    mechanism, _, compiled, x, vector = _paper()
    return mechanism, [
        (compiled.law.evaluate, (x, vector)),
        (compiled.law.__call__, (x, vector)),
        (compiled.__call__, (0.0, x)),
    ]


def test_compiled_law_returns_its_documented_shapes():
    mechanism, cases = law_cases()
    assert mechanism.joint_count == 4  # the guard: the paper's five-bar
    for function, arguments in cases:
        check_returns(function, function(*arguments), sizes_of(mechanism))


def test_suspect_samples_returns_its_documented_shape():
    """A crafted rollout of 6 samples: a NaN in u at sample 2 and the bound at the limit at
    sample 4 are the suspects (the documented (n_suspect,) is their count)."""
    _, controller, _, _, _ = _paper()
    n, n_q = 6, 4
    u, cond = np.zeros((n, n_q)), np.ones(n)
    u[2, 1] = np.nan
    cond[4] = controller.cond_limit
    states, observed = np.zeros((n, 11)), np.zeros((n, 7))
    suspects = compiled_checks.suspect_samples(controller, u, cond, states, observed)
    assert suspects.tolist() == [2, 4]
    check_returns(compiled_checks.suspect_samples, suspects, {"n_suspect": 2})


def test_3d_step_parameters_have_their_documented_shape():
    layout = StepLayout3D(12, 12)
    p = layout.parameters_of(1e-3, 60.0, 5)
    check_returns(StepLayout3D.parameters_of, p, {"samples": 5, "n_q": 12})
    assert np.all(p[:, 0] == 1e-3) and np.all(p[:, 1:] == 60.0)


def test_every_documented_shape_is_evaluated():
    evaluated = {_key(f) for f, _ in law_cases()[1]}
    evaluated |= {_key(compiled_checks.suspect_samples), _key(StepLayout3D.parameters_of)}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 5  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)


def test_this_pass_leaves_no_public_name_without_its_sections():
    """docs/_gen/numpydoc_coverage.py (the README's count) finds nothing missing in
    :data:`MODULES`."""
    coverage = _coverage()
    lacking = [
        (name, lacks)
        for module in MODULES
        for name, lacks in coverage.public(importlib.import_module(f"closedchain.{module}"))
        if lacks
    ]
    assert not lacking, f"public names lacking numpydoc sections: {lacking}"
