"""The comparison's own runs for two of its figures (issue 11, "Everywhere"): the friction
margins of the shipped ``dual_arm_box_friction`` scenario under the constant and the online
internal-force set-point, and the shipped ``paper_circle_actuator_loss`` run (joint
``right.1``, the paper's joint 3, lost at 0.8 s) with and without the switch to the reduced
output set.

Each is a module-level function of one argument, so that :func:`.study.run_comparison`
runs them in its parallel batch (:data:`EXTRA_RUNS`). :func:`extras_lines` writes their
numbers into ``comparison.md``; ``closedchain.interfaces.comparison_plots`` draws them.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from importlib import resources
from typing import Any, Callable

from ...control.friction import FrictionSetpoint
from ..friction import FrictionReport, FrictionSpec, friction_report
from ..scenario import Scenario, ScenarioRun, run_scenario

__all__ = [
    "ACTUATOR_LOSS_SCENARIO",
    "EXTRA_RUNS",
    "FRICTION_SCENARIO",
    "FrictionRun",
    "actuator_loss_run",
    "extras_lines",
    "friction_run",
]

FRICTION_SCENARIO = "dual_arm_box_friction"
ACTUATOR_LOSS_SCENARIO = "paper_circle_actuator_loss"


@functools.lru_cache(maxsize=None)
def _shipped(name: str) -> Scenario:
    """A shipped scenario file, loaded once per process."""
    from ..config import load_scenario

    return load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")


@dataclass(frozen=True)
class FrictionRun:
    """One friction run: setpoint ("online" | "constant"), the scenario's contacts
    (``spec``, with that set-point mode), the margins of the run (``report``, N, on the
    plant's grasp wrenches) and the run's status (a RunStatus value).

    Attributes
    ----------
    setpoint : str
        "online" or "constant".
    spec : FrictionSpec
        The scenario's contacts, with that set-point mode.
    report : FrictionReport
        The run's friction margins, N, on the plant's grasp wrenches.
    status : str
        A :class:`~closedchain.simulation.RunStatus` value.
    """

    setpoint: str
    spec: FrictionSpec
    report: FrictionReport
    status: str


def friction_run(setpoint: str) -> FrictionRun:
    """:data:`FRICTION_SCENARIO` run on the reduced plant with the internal-force set-point
    ``setpoint`` ("online": the least squeeze solved at every sample; "constant": the
    file's ``force_setpoint``); its friction margins at every sample.

    Parameters
    ----------
    setpoint : str
        "online" or "constant".

    Returns
    -------
    FrictionRun
    """
    base = _shipped(FRICTION_SCENARIO)
    assert base.friction is not None  # the shipped file has its [friction]
    spec = dataclasses.replace(base.friction, setpoint=setpoint)
    scenario = dataclasses.replace(base, friction=spec)
    run = run_scenario(scenario)
    online = run.scenario.controller().force_setpoint
    report = friction_report(
        run.result,
        scenario.mechanism,
        spec,
        setpoint=online if isinstance(online, FrictionSetpoint) else None,
    )
    return FrictionRun(setpoint, spec, report, str(run.result.status.value))


def actuator_loss_run(switch: bool) -> ScenarioRun:
    """:data:`ACTUATOR_LOSS_SCENARIO` on the reduced plant, the controller switching to the
    reduced output set at the failure (``switch``) or commanding the dead joint as before.

    Parameters
    ----------
    switch : bool

    Returns
    -------
    ScenarioRun
        Its metrics hold ``actuator_failure`` (the errors before and after the failure).
    """
    base = _shipped(ACTUATOR_LOSS_SCENARIO)
    assert base.actuator_failure is not None  # the shipped file has its failure
    failure = dataclasses.replace(base.actuator_failure, switch=switch)
    return run_scenario(dataclasses.replace(base, actuator_failure=failure))


#: name -> (function, argument): the figures' runs, for :func:`~closedchain.analysis.batch.
#: run_many_calls`.
EXTRA_RUNS: dict[str, tuple[Callable[..., Any], object]] = {
    "friction_constant": (friction_run, "constant"),
    "friction_online": (friction_run, "online"),
    "actuator_loss_switched": (actuator_loss_run, True),
    "actuator_loss_unswitched": (actuator_loss_run, False),
}


def _fmt(value, scale: float = 1.0) -> str:
    return "n/a" if value is None else f"{value * scale:.3g}"


def extras_lines(extras: dict) -> list[str]:
    """comparison.md's section on the figures' runs (empty without them): the minimum
    friction margin per set-point mode and contact, and the actuator-loss run's errors
    before and after the failure, with and without the switch.

    Parameters
    ----------
    extras : dict
        :attr:`~.study.Comparison.extras`: name (of :data:`EXTRA_RUNS`) -> its run.

    Returns
    -------
    list of str
        Markdown lines (N; mm and N for the actuator loss).
    """
    lines = []
    friction = {k: extras[f"friction_{k}"] for k in ("constant", "online") if f"friction_{k}" in extras}
    if friction:
        contacts = next(iter(friction.values())).report.contacts
        lines += [
            "",
            f"## Friction margins (`{FRICTION_SCENARIO}`)",
            "",
            "Minimum over the run of mu f_n - |f_t| (N; negative: the contact slips) on "
            "the plant's grasp forces, constant set-point against the online squeeze "
            "(figure `friction_margin.png`):",
            "",
            "| set-point | status | " + " | ".join(f"{c} N" for c in contacts) + " | infeasible samples |",
            "|---|---|" + "---|" * (len(contacts) + 1),
        ]
        for mode, run in friction.items():
            metrics = run.report.metrics()
            lines.append(
                f"| {mode} | {run.status} | "
                + " | ".join(_fmt(metrics["contacts"][c]["min_friction_margin_N"]) for c in contacts)
                + f" | {len(metrics['infeasible'])} |"
            )
    lost = {
        k: extras[f"actuator_loss_{k}"] for k in ("switched", "unswitched") if f"actuator_loss_{k}" in extras
    }
    if lost:
        first = next(iter(lost.values())).metrics["actuator_failure"]
        lines += [
            "",
            f"## One actuator lost (`{ACTUATOR_LOSS_SCENARIO}`)",
            "",
            f"Joint {first['joint']} lost at {first['time_s']:g} s ({first['mode']}); "
            "max tracking error mm / max controlled force error N, before the failure "
            f"and from {first['settle_s']:g} s after it (figure `actuator_loss.png`):",
            "",
            "| controller | status | kept internal | before | after |",
            "|---|---|---|---|---|",
        ]
        for mode, run in lost.items():
            m = run.metrics["actuator_failure"]
            lines.append(
                f"| {mode} | {run.result.status.value} | {', '.join(m['kept_internal']) or '-'} | "
                f"{_fmt(m['before']['tracking_max_m'], 1e3)} / "
                f"{_fmt(m['before']['force_error_max_N'])} | "
                f"{_fmt(m['after']['tracking_max_m'], 1e3)} / "
                f"{_fmt(m['after']['force_error_max_N'])} |"
            )
    return lines
