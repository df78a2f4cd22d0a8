"""Figures of runs and of the reproduction (matplotlib, no display needed).

Uses ``matplotlib.figure.Figure`` directly (no pyplot state). Each ``plot_*``
(:mod:`.run_plots`) draws on a given Axes; :func:`paper_figures` writes the files that
mirror the paper's Figs. 4-17 (force figures at full range with a zoom panel below),
the tracking and force errors of each path against time (what the mm-level claims rest
on), an overview per path and the mass-study summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.reproduction import PAPER_MASSES, Reproduction, early_force_error
from ..analysis.scenario import ScenarioRun
from .run_plots import (
    plot_errors,
    plot_force_error,
    plot_forces,
    plot_path,
    plot_torques,
    plot_tracking_error,
    plot_velocity,
    run_overview,
)

__all__ = [
    "error_figure",
    "force_figure",
    "paper_figures",
    "plot_errors",
    "plot_forces",
    "plot_path",
    "plot_torques",
    "plot_velocity",
    "run_overview",
    "validation_figures",
]


def _save(fig: Figure, folder: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=110)
    return name


def _single(folder: Path, name: str, draw, title: str, size=(6.0, 4.0)) -> str:
    fig = Figure(figsize=size)
    ax = fig.add_subplot()
    draw(ax)
    ax.set_title(title, fontsize="medium")
    ax.grid(alpha=0.3)
    return _save(fig, folder, name)


def force_figure(run: ScenarioRun, folder: Path, name: str, title: str) -> Figure:
    """The internal forces at full range (top) and zoomed to the set-points (bottom,
    labelled as a zoom); writes ``folder/name`` and returns the figure.

    Parameters
    ----------
    run : ScenarioRun
        The run.
    folder : Path
        Where the figure is written.
    name : str
        Its file name (``.png``).
    title : str
        Its title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(6.0, 6.4))
    full, zoom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    plot_forces(full, run, zoom_ax=zoom)
    full.set_title(f"{title} (full range)", fontsize="medium")
    for ax in (full, zoom):
        ax.grid(alpha=0.3)
    _save(fig, folder, name)
    return fig


def error_figure(run: ScenarioRun, folder: Path, name: str, title: str) -> Figure:
    """Tracking error (to the trajectory and to the path, log, with the 1 mm line) and
    internal-force error against time; writes ``folder/name`` and returns the figure.

    Parameters
    ----------
    run : ScenarioRun
        The run.
    folder : Path
        Where the figure is written.
    name : str
        Its file name (``.png``).
    title : str
        Its title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(11, 4))
    track, force = fig.subplots(1, 2)
    plot_tracking_error(track, run)
    plot_force_error(force, run)
    for ax in (track, force):
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    _save(fig, folder, name)
    return fig


def _mass_summary(rep: Reproduction, folder: Path) -> str:
    """Tracking and the early force transient against the plant's object mass, with and
    without the torque limit, the nominal 10 kg run included (the limited curves; the
    study has no unlimited nominal run). Colours are paths; solid filled: 150 N m limit,
    dashed open: no limit (drawn larger, so that a curve under the other stays visible);
    the force panel is logarithmic so that the no-limit transients (< 1 N) show."""
    fig = Figure(figsize=(11, 4.2))
    left, right = fig.subplots(1, 2)
    for path, marker, color in (("line", "o", "tab:blue"), ("circle", "s", "tab:green")):
        rows = rep.mass_rows(path)
        nominal = rep.runs[path]
        mass = [r["plant_mass_kg"] for r in rows]
        with_nominal = sorted(
            [*zip(mass, rows), (nominal.scenario.nominal_mass, None)],
            key=lambda pair: pair[0],  # type: ignore[arg-type, return-value]
        )
        masses = [m for m, _ in with_nominal]
        track = [
            1e3 * (r["tracking_max_after_0.5s_m"] if r else nominal.metrics["tracking_max_after_0.5s_m"])
            for _, r in with_nominal
        ]
        early = [
            r["force_error_max_first_0.1s_N"] if r else early_force_error(nominal) for _, r in with_nominal
        ]
        limited = dict(color=color, marker=marker, ls="-", label=f"{path}, 150 N m limit")
        free = dict(color=color, marker=marker, ls="--", mfc="none", ms=9, lw=1.0, label=f"{path}, no limit")
        left.semilogy(masses, track, **limited)
        left.semilogy(mass, [1e3 * r["unlimited_tracking_max_after_0.5s_m"] for r in rows], **free)
        right.semilogy(masses, early, **limited)
        right.semilogy(mass, [r["unlimited_force_error_max_N"] for r in rows], **free)
    left.set_ylabel("max |p - p_d| after 0.5 s (mm)")
    right.set_ylabel("max |F_I - F_I,d| (N)")
    left.set_title("tracking error after 0.5 s", fontsize="medium")
    right.set_title("force error: t < 0.1 s (limit), whole run (no limit)", fontsize="medium")
    for ax in (left, right):
        ax.axvline(10.0, color="gray", lw=0.8, ls=":")
        ax.text(
            10.0,
            1.0,
            " nominal",
            transform=ax.get_xaxis_transform(),
            va="top",
            fontsize="small",
            color="gray",
        )
        ax.set_xlabel("plant object mass (kg); controller assumes 10 kg")
        ax.set_xticks(sorted({*PAPER_MASSES, 10.0}))
        ax.set_xticklabels(
            [f"{m:g}" if m not in (9.0, 11.0) else "" for m in sorted({*PAPER_MASSES, 10.0})]
        )  # 9 and 11 crowd the 10
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize="small")
    fig.suptitle("Mass-error study")
    return _save(fig, folder, "mass_study.png")


def paper_figures(rep: Reproduction, folder: Path) -> list[tuple[str, str]]:
    """Write the figures mirroring Figs. 4-17 and summaries; returns (file name, caption) pairs.

    Parameters
    ----------
    rep : Reproduction
        The reproduction's runs.
    folder : Path
        Where the figures are written (an existing folder).

    Returns
    -------
    list of (str, str)
        (file name, caption) of each figure, in report order.
    """
    folder = Path(folder)
    figures = []
    numbers = {"line": 4, "circle": 10}
    for path, first in numbers.items():
        run = rep.runs[path]
        label = "straight line" if path == "line" else "circle"
        specs = [
            ("path", lambda ax, r=run: plot_path(ax, r), f"Actual and desired {label}"),
            ("vx", lambda ax, r=run: plot_velocity(ax, r, 0), f"Velocity in x, {label}"),
            ("vy", lambda ax, r=run: plot_velocity(ax, r, 1), f"Velocity in y, {label}"),
            (
                "torques_left",
                lambda ax, r=run: plot_torques(ax, r, "left"),
                f"Joint torques of the left arm, {label}",
            ),
            (
                "torques_right",
                lambda ax, r=run: plot_torques(ax, r, "right"),
                f"Joint torques of the right arm, {label}",
            ),
        ]
        for offset, (key, draw, caption) in enumerate(specs):
            number = first + offset
            name = _single(folder, f"fig{number:02d}_{path}_{key}.png", draw, f"Fig. {number}: {caption}")
            figures.append((name, f"Fig. {number} (reproduced): {caption}"))
        number, caption = first + len(specs), f"Interaction forces, {label}"
        name = f"fig{number:02d}_{path}_forces.png"
        force_figure(run, folder, name, f"Fig. {number}: {caption}")
        figures.append(
            (
                name,
                f"Fig. {number} (reproduced): {caption}, full range (the paper's "
                "axis, -0.5 to 3 N, hides the saturation transient) and zoomed",
            )
        )
        name = f"{path}_errors.png"
        error_figure(run, folder, name, f"Paper's {path}: tracking and internal-force errors")
        figures.append(
            (name, f"The {path}'s tracking error (log, 1 mm line) and internal-force error against time")
        )
    heavy = rep.runs["circle_mass_20kg"]
    figures.append(
        (
            _single(
                folder,
                "fig16_circle_mass_100pct_path.png",
                lambda ax: plot_path(ax, heavy),
                "Fig. 16: circle with 100 % mass error (plant 20 kg)",
            ),
            "Fig. 16 (reproduced): circle with 100 % error in the load mass",
        )
    )
    force_figure(
        heavy, folder, "fig17_circle_mass_100pct_forces.png", "Fig. 17: interaction forces, 100 % mass error"
    )
    figures.append(
        (
            "fig17_circle_mass_100pct_forces.png",
            "Fig. 17 (reproduced): interaction "
            "forces with 100 % error in the load mass, full range and zoomed (as "
            "Figs. 9 and 15)",
        )
    )
    figures.append((_mass_summary(rep, folder), "Mass-error study: tracking and force errors"))
    for path in numbers:
        name = f"{path}_overview.png"
        run_overview(rep.runs[path], folder / name, f"Paper's {path}: overview")
        figures.append((name, f"The {path} at a glance"))
    return figures


def validation_figures(validation, folder: Path) -> list[tuple[str, str]]:
    """Overlay of the plants per path and the link-mass study; returns (file name, caption).

    Parameters
    ----------
    validation : Validation
        The runs of :func:`~closedchain.analysis.validation.run_validation`.
    folder : Path
        Where the figures are written (an existing folder).

    Returns
    -------
    list of (str, str)
        (file name, caption) of each figure.
    """
    folder = Path(folder)
    figures = []
    for path in validation.names:
        fig = Figure(figsize=(13, 4))
        track, force, closure = fig.subplots(1, 3)
        reference = validation.runs[f"{path}_reduced"].result
        for plant in validation.plants:
            result = validation.runs[f"{path}_{plant}"].result
            n = min(len(result.time), len(reference.time))
            track.semilogy(result.time, np.maximum(result.position_error, 1e-12), label=plant)
            for axis, name in enumerate(result.layout.internal[:2]):
                force.plot(
                    result.time,
                    result.interaction_force[:, axis],
                    ls="-" if axis == 0 else "--",
                    label=f"{plant} {name}",
                )
            if plant != "reduced":
                closure.semilogy(
                    result.time[:n],
                    np.maximum(np.linalg.norm(result.position[:n] - reference.position[:n], axis=1), 1e-15),
                    label=f"{plant}: |p - p_reduced|",
                )
                closure.semilogy(
                    result.time,
                    np.maximum(result.closure_error, 1e-15),
                    ls=":",
                    label=f"{plant}: closure error",
                )
        track.set_ylabel("|p - p_d| (m)")
        force.set_ylabel("internal force (N)")
        closure.set_ylabel("m")
        for ax in (track, force, closure):
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="x-small")
        fig.suptitle(f"{path} on every plant")
        figures.append(
            (
                _save(fig, folder, f"overlay_{path}.png"),
                f"{path}: tracking error, internal forces and engine differences",
            )
        )
    if validation.link_masses:
        rows = validation.link_mass_rows()
        fig = Figure(figsize=(11, 4))
        left, right = fig.subplots(1, 2)
        for path, marker in (("line", "o"), ("circle", "s")):
            mine = [r for r in rows if r["path"] == path]
            mass = [r["link_mass_kg"] for r in mine]
            left.loglog(mass, [r["tracking_rms_after_0.5s_m"] for r in mine], marker + "-", label=path)
            right.loglog(mass, [r["force_error_max_after_0.5s_N"] for r in mine], marker + "-", label=path)
        left.set_ylabel("RMS |p - p_d| after 0.5 s (m)")
        right.set_ylabel("max |F_I - F_I,d| after 0.5 s (N)")
        for ax in (left, right):
            ax.set_xlabel("mass of each link in MuJoCo (kg); the controller assumes 0")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize="small")
        fig.suptitle("How far the massless-link assumption carries")
        figures.append(
            (
                _save(fig, folder, "link_mass_study.png"),
                "Tracking and force errors against link mass (MuJoCo)",
            )
        )
    return figures
