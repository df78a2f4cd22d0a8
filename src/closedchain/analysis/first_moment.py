"""The first-moment study (issue 11, part 1): a rigid object whose mass, centre of mass and
inertia are all wrong in the controller's model.

The plant is a scenario file's object with its centre of mass moved to ``com`` (m, object
frame); the controller's model has the plant's mass m, com c and inertia I_c (about the
com) times ``factor`` (1.5 or 0.5: each +/-50 % off). Four laws run on the same case
(:data:`FIRST_MOMENT_LAWS`): the paper's law on the wrong model; the least squares on
(m, I_c) with c left wrong (``mass_inertia``); the least squares on pi = (m, m c, I_o)
(``first_moment``, :mod:`closedchain.control.inertial`); and the paper's law on the exact
model (``exact``, the reference of the issue's force target). :func:`first_moment_rows`
gives the issue's measures per run; ``render_table`` their Markdown table.

Measured by ``python -c "from closedchain.analysis.first_moment import *;
print(render_table(first_moment_rows(first_moment_runs())))"`` (README, "Mass and inertia
adaptation").
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np

from ..control.adaptive import MassAdaptation
from ..errors import ParameterError
from .config import load_scenario
from .scenario import Scenario, ScenarioRun, run_scenario

__all__ = ["FIRST_MOMENT_LAWS", "LAW_LABELS", "STUDY_COMS", "com_offset_case", "first_moment_rows",
           "first_moment_runs", "law_scenario", "render_table"]

#: The laws compared, in the table's order.
FIRST_MOMENT_LAWS = ("paper", "mass_inertia", "first_moment", "exact")
#: The plant's centre of mass (m, object frame) per scenario file: inside the 0.4 x 0.1 m
#: box and the 0.05 m disc.
STUDY_COMS = {"dual_arm_box": (0.04, 0.02), "three_finger_disc": (0.01, 0.005)}
#: The laws' labels in the table.
LAW_LABELS = {"paper": "paper", "mass_inertia": "mass + inertia", "first_moment": "+ first moment",
              "exact": "exact"}
#: The issue's measuring times (s): tracking after 1 s, internal force after 0.1 s.
TRACKING_AFTER, FORCE_AFTER = 1.0, 0.1


def com_offset_case(name: str, com, factor: float, *, duration: float = 1.2) -> Scenario:
    """The scenario file ``name`` (bundled) with the plant's com at ``com`` (2,) m and the
    controller's mass, com and inertia the plant's times ``factor`` (> 0), for ``duration``
    s."""
    if not factor > 0:
        raise ParameterError(f"factor = {factor!r}: expected a positive number (-)")
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    obj = dataclasses.replace(scenario.mechanism.object, com=tuple(com))
    plant = dataclasses.replace(scenario.mechanism, object=obj)
    return dataclasses.replace(scenario, name=f"{name}_x{factor:g}", mechanism=plant,
                               nominal_mass=obj.mass * factor, nominal_inertia=obj.inertia * factor,
                               nominal_com=tuple(factor * np.asarray(obj.com)), duration=duration)


def law_scenario(case: Scenario, law: str) -> Scenario:
    """``case`` run by ``law`` (one of :data:`FIRST_MOMENT_LAWS`)."""
    if law == "exact":
        return dataclasses.replace(case, nominal_mass=None, nominal_inertia=None, nominal_com=None)
    parameters = {"paper": None, "mass_inertia": ("mass", "inertia"),
                  "first_moment": ("mass", "first_moment", "inertia")}
    if law not in parameters:
        raise ParameterError(f"law = {law!r}: expected one of "
                             f"{', '.join(map(repr, FIRST_MOMENT_LAWS))}")
    chosen = parameters[law]
    return dataclasses.replace(case, adaptation=None if chosen is None else
                               MassAdaptation(parameters=chosen))


def first_moment_runs(names=tuple(STUDY_COMS), factors=(1.5, 0.5), *,
                      duration: float = 1.2) -> dict:
    """``{(name, factor, law): ScenarioRun}`` for every case and law."""
    runs = {}
    for name in names:
        for factor in factors:
            case = com_offset_case(name, STUDY_COMS[name], factor, duration=duration)
            for law in FIRST_MOMENT_LAWS:
                runs[name, factor, law] = run_scenario(law_scenario(case, law))
    return runs


def _estimate_errors(run: ScenarioRun) -> tuple:
    """Relative errors of the final estimates in use (m, |c - c_true| / |c_true|, I_c);
    None where not estimated."""
    memory = run.result.controller_memory
    last = memory[-1] if memory else None
    if last is None or last.parameters is None:
        return None, None, None
    obj = run.scenario.mechanism.object
    com = (None if last.com is None else
           float(np.hypot(*np.subtract(last.com, obj.com)) / np.hypot(*obj.com)))
    return last.mass / obj.mass - 1.0, com, last.inertia / obj.inertia - 1.0


def first_moment_rows(runs: dict) -> list[dict]:
    """One row per run of :func:`first_moment_runs`: status, max tracking error after 1 s
    (mm), max internal-force error after 0.1 s (N) and its ratio to the exact run's, final
    estimate errors (relative, None where not estimated)."""
    rows = []
    for (name, factor, law), run in runs.items():
        result = run.result
        late, after = (result.time >= t - 1e-12 for t in (TRACKING_AFTER, FORCE_AFTER))
        force = float(result.force_error[after].max())
        exact = runs[name, factor, "exact"].result
        reference = float(exact.force_error[exact.time >= FORCE_AFTER - 1e-12].max())
        mass, com, inertia = _estimate_errors(run)
        rows.append({"scenario": name, "factor": factor, "law": law,
                     "status": str(result.status),
                     "tracking_mm": 1e3 * float(result.position_error[late].max()),
                     "force_N": force, "force_ratio": force / reference,
                     "mass_error": mass, "com_error": com, "inertia_error": inertia})
    return rows


def _percent(value) -> str:
    return "-" if value is None else f"{100.0 * value:+.2g} %"


def render_table(rows: list[dict]) -> str:
    """The rows as a Markdown table (tracking mm, force N with its ratio to the exact
    run's, the final estimates' relative errors)."""
    lines = ["| scenario | model | law | max err after 1 s mm | force err after 0.1 s N (x exact) "
             "| m, c, I_c final error |", "|---|---|---|---|---|---|"]
    for row in rows:
        estimates = ", ".join(_percent(row[k]) for k in ("mass_error", "com_error", "inertia_error"))
        lines.append(f"| `{row['scenario']}` | x{row['factor']:g} | {LAW_LABELS[row['law']]} | "
                     f"{row['tracking_mm']:.2g} | {row['force_N']:.2g} ({row['force_ratio']:.3g}) | "
                     f"{estimates} |")
    return "\n".join(lines)
