"""Documented array shapes are the shapes returned (issue 12: a docstring once said
``theta_dot (n, 2)`` where the array was (n, 4)).

The shapes are read from the docstrings themselves, as written for a reader (``name, name
(n, n_q) unit; ...``), and each symbol is given its value for the mechanism at hand; a
shape the docstring does not state, or a field it forgets, fails the test.
"""

from __future__ import annotations

import dataclasses
import re
from importlib import resources

import numpy as np
import pytest

from closedchain import SimulationResult
from closedchain.analysis.config import load_scenario
from closedchain.analysis.scenario import run_scenario
from closedchain.model.dynamics import constrained_dynamics
from closedchain.model.statics import assemble

SCENARIOS = resources.files("closedchain") / "scenarios"
#: "names (shape)": one or more comma-separated names, then a parenthesized shape
_ENTRY = re.compile(r"((?:\w+, )*\w+) \(([^()]*)\)")


def documented_shapes(doc: str) -> dict[str, tuple[str, ...]]:
    """{name: (symbol, ...)} of every ``names (n, symbol)`` entry of a docstring."""
    shapes = {}
    for names, shape in _ENTRY.findall(" ".join(doc.split())):
        parts = tuple(p.strip() for p in shape.split(",") if p.strip())
        if not parts or parts[0] != "n" and not all(re.fullmatch(r"[\w ]+", p) for p in parts):
            continue
        for name in names.split(", "):
            shapes[name] = parts
    return shapes


def _value(symbol: str, sizes: dict[str, int]) -> int:
    if symbol.isdigit():
        return int(symbol)
    if symbol not in sizes:
        pytest.fail(f"docstring shape symbol {symbol!r}: not one of {sorted(sizes)}")
    return sizes[symbol]


@pytest.mark.parametrize("name", ["paper_line", "dual_arm_box", "three_finger_disc"])
def test_simulation_result_arrays_have_their_documented_shapes(name):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    scenario = dataclasses.replace(scenario, duration=0.02)
    result = run_scenario(scenario).result
    mech = scenario.mechanism
    sizes = {"n": len(result.time), "pose size": mech.object.pose_size,
             "n_q": mech.joint_count, "n_c": mech.constraint_count,
             "n_int": mech.internal_count}
    shapes = documented_shapes(SimulationResult.__doc__)
    arrays = {f.name for f in dataclasses.fields(SimulationResult)
              if isinstance(getattr(result, f.name), np.ndarray)}
    assert arrays <= set(shapes), f"arrays without a documented shape: {arrays - set(shapes)}"
    for field_name in sorted(arrays):
        expected = tuple(_value(s, sizes) for s in shapes[field_name])
        assert getattr(result, field_name).shape == expected, field_name


@pytest.mark.parametrize("name", ["paper_line", "dual_arm_box"])
def test_constrained_dynamics_returns_its_documented_shapes(name):
    """q, q_dot, tau and q_ddot (n_q,); one wrench per grasp (2 or 3 entries)."""
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    mech = scenario.mechanism
    shapes = documented_shapes(constrained_dynamics.__doc__)
    q, _ = assemble(mech, scenario.initial_position, scenario.initial_self_motion)
    q = np.asarray(q, float)
    q_ddot, wrenches = constrained_dynamics(mech, q, np.zeros_like(q), np.zeros_like(q))
    for argument in ("q", "q_dot", "tau", "q_ddot"):
        assert tuple(_value(s, {"n_q": mech.joint_count}) for s in shapes[argument]) == \
            (mech.joint_count,)
    assert np.shape(np.ravel(q_ddot)) == (mech.joint_count,)
    assert [np.size(w) for w in wrenches] == [g.kind.constraints for g in mech.grasps]
