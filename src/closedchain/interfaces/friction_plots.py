"""The friction figure: each contact's friction margin and normal force against time, for
the online squeeze and the constant set-point (matplotlib Axes, no pyplot state)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

import dataclasses

from ..analysis.friction import FrictionReport, FrictionSpec, friction_report
from ..analysis.scenario import ScenarioRun, run_scenario
from ..control.friction import FrictionSetpoint
from ..errors import ClosedChainError

__all__ = ["STYLES", "friction_figure", "friction_reports", "plot_friction_margin", "plot_normal_force"]

#: Line style per set-point mode.
STYLES = {
    "online": dict(color="tab:blue", lw=1.4, label="online squeeze (QP)"),
    "constant": dict(color="tab:red", lw=1.4, ls="--", label="constant set-point"),
}


def plot_friction_margin(ax, reports: dict, k: int, spec: FrictionSpec) -> None:
    """Contact k's margin mu f_n - |f_t| (N) against time, one line per report (by mode),
    with the cone's edge (0) and the required margin.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    reports : dict of str to FrictionReport
        By set-point mode.
    k : int
        The contact's index.
    spec : FrictionSpec
        The contacts (mu, crush limit N) and the required margin (N).
    """
    for mode, report in reports.items():
        ax.plot(report.time, report.margin[:, k], **STYLES.get(mode, dict(label=mode)))
    ax.axhline(0.0, color="black", lw=0.8, label="cone edge (slip below)")
    ax.axhline(spec.margin, color="gray", lw=0.8, ls=":", label=f"required {spec.margin:g} N")
    contact = spec.contacts[k]
    ax.set_title(f"contact {contact.grasp!r} (mu = {contact.mu:g})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mu f_n - |f_t| [N]")
    ax.grid(alpha=0.3)


def plot_normal_force(ax, reports: dict, k: int, spec: FrictionSpec) -> None:
    """Contact k's normal force (N) against time with its crush limit.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    reports : dict of str to FrictionReport
        By set-point mode.
    k : int
        The contact's index.
    spec : FrictionSpec
        The contacts (mu, crush limit N) and the required margin (N).
    """
    for mode, report in reports.items():
        ax.plot(report.time, report.normal_force[:, k], **STYLES.get(mode, dict(label=mode)))
    limit = spec.contacts[k].crush_limit
    ax.axhline(limit, color="black", lw=0.8, label=f"crush limit {limit:g} N")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f_n [N]")
    ax.grid(alpha=0.3)


def friction_figure(reports: dict[str, FrictionReport], spec: FrictionSpec, path: Path, name: str) -> None:
    """Write the figure (PNG) titled with the scenario file's ``name``: per contact a
    column, margins above, normal forces below; ``reports`` by set-point mode ("online",
    "constant").

    Parameters
    ----------
    reports : dict of str to FrictionReport
        By set-point mode.
    spec : FrictionSpec
    path : Path
        The PNG to write.
    name : str
        The scenario file's name (the title).
    """
    count = len(spec.contacts)
    fig = Figure(figsize=(4.8 * count, 6.4), layout="constrained")
    axes = fig.subplots(2, count, squeeze=False)
    for k in range(count):
        plot_friction_margin(axes[0, k], reports, k, spec)
        plot_normal_force(axes[1, k], reports, k, spec)
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[1, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{name}: friction margins on the plant's grasp forces")
    fig.savefig(path, dpi=110)


def _report(run: ScenarioRun) -> FrictionReport:
    online = run.scenario.controller().force_setpoint
    return friction_report(
        run.result,
        run.scenario.mechanism,
        run.scenario.friction,  # type: ignore[arg-type]
        setpoint=online if isinstance(online, FrictionSetpoint) else None,
    )


def friction_reports(
    run: ScenarioRun, *, plant: str = "reduced", link_mass: float = 1e-3
) -> dict[str, FrictionReport] | None:
    """The friction reports of ``run`` and of the same scenario with the other set-point
    mode, run on the same plant, by mode; the other run's summary goes into
    ``run.metrics["friction"]["other_setpoint"]`` (its error message where it cannot run:
    an infeasible online squeeze, a failed start). None for a scenario without
    ``[friction]`` or an interrupted run.

    Parameters
    ----------
    run : ScenarioRun
        A planar run with ``[friction]`` (its metrics are updated).
    plant : str
        The plant the other run uses (the run's own).
    link_mass : float
        kg, the engines' mass for massless links.

    Returns
    -------
    dict of str to FrictionReport, or None
        By set-point mode.
    """
    spec = run.scenario.friction
    if spec is None or run.result.status == "interrupted":
        return None
    reports = {spec.setpoint: _report(run)}
    other = "constant" if spec.setpoint == "online" else "online"
    scenario = dataclasses.replace(run.scenario, friction=dataclasses.replace(spec, setpoint=other))
    try:
        other_run = run_scenario(scenario, plant=plant, link_mass=link_mass)
    except ClosedChainError as error:
        run.metrics["friction"]["other_setpoint"] = {"setpoint": other, "error": str(error)}
        return reports
    reports[other] = _report(other_run)
    run.metrics["friction"]["other_setpoint"] = {
        "setpoint": other,
        "status": other_run.result.status.value,
        **{k: v for k, v in reports[other].metrics().items() if k != "infeasible"},
    }
    return reports
