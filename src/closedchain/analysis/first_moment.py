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
from typing import cast

import numpy as np

from ..control.adaptive import MassAdaptation
from ..errors import ParameterError
from ..model.mechanism import RigidObject
from .config import load_scenario
from .scenario import Scenario, ScenarioRun, run_scenario

__all__ = [
    "FIRST_MOMENT_LAWS",
    "LAW_LABELS",
    "STUDY_COMS",
    "com_offset_case",
    "first_moment_rows",
    "first_moment_runs",
    "law_scenario",
    "render_table",
]

#: The laws compared, in the table's order.
FIRST_MOMENT_LAWS = ("paper", "mass_inertia", "first_moment", "exact")
#: The plant's centre of mass (m, object frame) per scenario file: inside the 0.4 x 0.1 m
#: box and the 0.05 m disc.
STUDY_COMS = {"dual_arm_box": (0.04, 0.02), "three_finger_disc": (0.01, 0.005)}
#: The laws' labels in the table.
LAW_LABELS = {
    "paper": "paper",
    "mass_inertia": "mass + inertia",
    "first_moment": "+ first moment",
    "exact": "exact",
}
#: The issue's measuring times (s): tracking after 1 s, internal force after 0.1 s.
TRACKING_AFTER, FORCE_AFTER = 1.0, 0.1


def com_offset_case(name: str, com, factor: float, *, duration: float = 1.2) -> Scenario:
    """A bundled scenario with the plant's com moved and the controller's model scaled.

    Parameters
    ----------
    name : str
        A bundled scenario file's stem with a rigid object (``dual_arm_box``, ...).
    com : array_like, shape (2,)
        The plant's centre of mass, m, object frame.
    factor : float
        > 0: the controller's mass, com and inertia are the plant's times ``factor``.
    duration : float
        s.

    Returns
    -------
    Scenario
        Named ``{name}_x{factor}``.

    Raises
    ------
    ParameterError
        A non-positive ``factor``.
    """
    if not factor > 0:
        raise ParameterError(f"factor = {factor!r}: expected a positive number (-)")
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
    # the shipped rigid-box and disc scenarios (a com offset needs a rigid object)
    obj = dataclasses.replace(cast(RigidObject, scenario.mechanism.object), com=tuple(com))
    plant = dataclasses.replace(scenario.mechanism, object=obj)
    return dataclasses.replace(
        scenario,
        name=f"{name}_x{factor:g}",
        mechanism=plant,
        nominal_mass=obj.mass * factor,
        nominal_inertia=obj.inertia * factor,
        nominal_com=tuple(factor * np.asarray(obj.com)),
        duration=duration,
    )


def law_scenario(case: Scenario, law: str) -> Scenario:
    """``case`` run by one law of the study.

    Parameters
    ----------
    case : Scenario
        From :func:`com_offset_case`.
    law : str
        One of :data:`FIRST_MOMENT_LAWS`.

    Returns
    -------
    Scenario
        ``exact``: the nominal model removed (the plant's); ``paper``: no adaptation; else
        a MassAdaptation of the law's parameters.

    Raises
    ------
    ParameterError
        An unknown law.
    """
    if law == "exact":
        return dataclasses.replace(case, nominal_mass=None, nominal_inertia=None, nominal_com=None)
    parameters = {
        "paper": None,
        "mass_inertia": ("mass", "inertia"),
        "first_moment": ("mass", "first_moment", "inertia"),
    }
    if law not in parameters:
        raise ParameterError(f"law = {law!r}: expected one of {', '.join(map(repr, FIRST_MOMENT_LAWS))}")
    chosen = parameters[law]
    return dataclasses.replace(case, adaptation=None if chosen is None else MassAdaptation(parameters=chosen))


def first_moment_runs(names=tuple(STUDY_COMS), factors=(1.5, 0.5), *, duration: float = 1.2) -> dict:
    """Every case of the study run by every law.

    Parameters
    ----------
    names : tuple of str
        Keys of :data:`STUDY_COMS`.
    factors : tuple of float
        The model's scale factors (> 0).
    duration : float
        s, per run.

    Returns
    -------
    dict
        ``{(name, factor, law): ScenarioRun}``.
    """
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
    obj = cast(RigidObject, run.scenario.mechanism.object)  # the study's rigid objects
    com = None if last.com is None else float(np.hypot(*np.subtract(last.com, obj.com)) / np.hypot(*obj.com))
    return last.mass / obj.mass - 1.0, com, last.inertia / obj.inertia - 1.0


def first_moment_rows(runs: dict) -> list[dict]:
    """The issue's measures, one row per run.

    Parameters
    ----------
    runs : dict
        :func:`first_moment_runs`'s (each case's ``exact`` run included).

    Returns
    -------
    list of dict
        Keys ``scenario``, ``factor``, ``law``, ``status``; ``tracking_mm`` (the max
        tracking error after 1 s, mm), ``force_N`` (the max internal-force error after
        0.1 s, N) and ``force_ratio`` (to the exact run's, 1); ``mass_error``,
        ``com_error``, ``inertia_error`` (final estimates, relative; None where not
        estimated).
    """
    rows = []
    for (name, factor, law), run in runs.items():
        result = run.result
        late, after = (result.time >= t - 1e-12 for t in (TRACKING_AFTER, FORCE_AFTER))
        force = float(result.force_error[after].max())
        exact = runs[name, factor, "exact"].result
        reference = float(exact.force_error[exact.time >= FORCE_AFTER - 1e-12].max())
        mass, com, inertia = _estimate_errors(run)
        rows.append(
            {
                "scenario": name,
                "factor": factor,
                "law": law,
                "status": str(result.status),
                "tracking_mm": 1e3 * float(result.position_error[late].max()),
                "force_N": force,
                "force_ratio": force / reference,
                "mass_error": mass,
                "com_error": com,
                "inertia_error": inertia,
            }
        )
    return rows


def _percent(value) -> str:
    return "-" if value is None else f"{100.0 * value:+.2g} %"


def render_table(rows: list[dict]) -> str:
    """The rows as a Markdown table.

    Parameters
    ----------
    rows : list of dict
        :func:`first_moment_rows`'s.

    Returns
    -------
    str
        One line per row: tracking mm, force N with its ratio to the exact run's, the final
        estimates' relative errors (%).
    """
    lines = [
        "| scenario | model | law | max err after 1 s mm | force err after 0.1 s N (x exact) "
        "| m, c, I_c final error |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        estimates = ", ".join(_percent(row[k]) for k in ("mass_error", "com_error", "inertia_error"))
        lines.append(
            f"| `{row['scenario']}` | x{row['factor']:g} | {LAW_LABELS[row['law']]} | "
            f"{row['tracking_mm']:.2g} | {row['force_N']:.2g} ({row['force_ratio']:.3g}) | "
            f"{estimates} |"
        )
    return "\n".join(lines)
