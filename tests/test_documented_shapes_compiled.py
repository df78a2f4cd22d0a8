"""Documented array shapes are the shapes returned, for the compiled law, the compiled
steps and loops and their checks (issue 12, the compiled pass; the numpydoc reader is
tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape is evaluated at a
valid input: the compiled law, controller and closed loops (the paper's law and the
minimum-norm baseline) of the paper's five-bar (n_q = 4, mobility 2, pose_size 2, n_int =
2, on CasADi's virtual machine: the same graphs the C evaluates, no compile), with an
input delay of 1.5 periods (two pending commands in the state: n_x = 2 mobility + 3 n_q,
not the undelayed 2 mobility + n_q), the checks' suspects on a crafted rollout whose
flagged rows are known (a NaN, a bound at the limit), and the 3-D step's parameters of a
two-UR5-sized layout (n_q = 12, so 1 + n_q differs from the other sizes). A documented
shape that is not the returned one, a symbol the test cannot resolve, a documented
function no case evaluates, or a documented parameter that is not in the signature fails.
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import _documented, _key, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature

from _compile_env import compile_settings  # noqa: F401  (autouse: a session cache folder)
from closedchain.analysis.comparison.study import build_controller
from closedchain.analysis.config import load_scenario
from closedchain.control.compiled import CompiledController
from closedchain.simulation import compiled_checks, compiled_loop, compiled_step
from closedchain.simulation.compiled_loop import CompiledClosedLoop
from closedchain.simulation.compiled_step3d import StepLayout3D
from closedchain.simulation.compiled_torque import CompiledTorqueLoop

#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below (:func:`test_every_documented_shape_is_evaluated`).
MODULES = (
    "control.compiled",
    "simulation.compiled_checks",
    "simulation.compiled_step3d",
    "simulation.compiled_loop3d",
    "simulation.compiled_loop",
    "simulation.compiled_torque",
    "simulation.compiled_step",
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


H, DELAY = 1e-3, 1.5e-3  # two pending commands: 1 whole period + 1


@pytest.fixture(scope="module")
def loops():
    """(scenario, the paper's compiled loop, the minimum-norm baseline's), on the VM."""
    scenario = load_scenario(SCENARIOS / "paper_line.toml")
    plant, controller = scenario.build()
    paper = CompiledClosedLoop(plant, controller, H, "vm", DELAY)
    baseline = CompiledTorqueLoop(plant, build_controller("minimum_norm", scenario), H, "vm", DELAY)
    return scenario, paper, baseline


def loop_cases(scenario, loop):
    """(function, arguments, extra sizes) of a compiled loop's documented methods."""
    layout = loop.layout
    assert layout.slots == 2  # the guard: the delayed state
    extra = {"n_x": layout.state, "n_p": layout.parameters, "samples": 3}
    return [
        (type(loop).initial_state, (loop, scenario.initial_position), extra),
        (type(loop).parameters, (loop, 3), extra),
    ]


def test_compiled_loops_return_their_documented_shapes(loops):
    scenario, paper, baseline = loops
    mechanism = paper.plant.model
    sizes = sizes_of(mechanism)
    assert paper.layout.state == 2 * sizes["mobility"] + 3 * sizes["n_q"]  # the documented layout
    for loop in (paper, baseline):
        for function, arguments, extra in loop_cases(scenario, loop):
            check_returns(function, function(*arguments), {**sizes, **extra})
    times = np.arange(5) * H
    table = compiled_loop.reference_table(paper.controller, times)
    system = paper.controller.system
    width = 4 * len(system.third_order) + 2 * len(system.internal)  # the default's, documented
    check_returns(compiled_loop.reference_table, table, {**sizes, "k": 5, "width": width})
    assert table[3] is None  # the guard: the whole path is reachable


def test_compiled_start_returns_its_documented_shape(loops):
    scenario, paper, _ = loops
    mechanism = paper.plant.model
    force = paper.controller.force_setpoint(0.0)[0]
    x0 = compiled_step.compiled_start(
        paper.library.fast["start"],
        paper.plant,
        lambda: paper.controller,
        scenario.initial_position,
        scenario.initial_self_motion,
        force,
    )
    check_returns(compiled_step.compiled_start, x0, sizes_of(mechanism))


def test_every_documented_shape_is_evaluated(loops):
    scenario, paper, baseline = loops
    evaluated = {_key(f) for f, _ in law_cases()[1]}
    evaluated |= {_key(f) for loop in (paper, baseline) for f, _, _ in loop_cases(scenario, loop)}
    evaluated |= {_key(compiled_loop.reference_table), _key(compiled_step.compiled_start)}
    evaluated |= {_key(compiled_checks.suspect_samples), _key(StepLayout3D.parameters_of)}
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 11  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)
