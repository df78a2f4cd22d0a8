"""Figures of the controller comparison (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ..analysis.comparison.study import NO_MASS_SWEEP, TIMING_ONLY, Comparison
from .friction_plots import plot_friction_margin

__all__ = ["comparison_figures"]

PATHS = ("line", "circle", "figure_eight")


def _save(fig: Figure, folder: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=100)
    return name


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:  # a path or mass with no runs has none
        ax.legend(fontsize="x-small")


def _force_label(internal) -> str:
    """|t - t_d| of the run's internal coordinates, named from its layout."""
    names = ", ".join(internal) or "t"
    unit = "N, N m" if any(n.startswith(("MI", "moment.")) for n in internal) else "N"
    return f"|({names}) - set-point| ({unit})"


def comparison_figures(comparison: Comparison, folder: Path) -> list[tuple[str, str]]:
    """Errors over time per path (where the comparison holds the runs' arrays), the
    stability map, mass robustness and, with the comparison's extras, the friction margins
    and the actuator loss; (file, caption) pairs.

    Parameters
    ----------
    comparison : Comparison
        The controller comparison (:mod:`closedchain.analysis.comparison.study`).
    folder : Path
        Where the PNGs are written (it exists).

    Returns
    -------
    list of tuple of str
        (file name in ``folder``, caption) of each figure written.
    """
    folder = Path(folder)
    figures = []
    names = comparison.controllers
    for path in PATHS:
        rows = [r for r in comparison.results if r.case.path == path]
        if rows and all(r.result is None for r in rows):
            continue  # metrics only (the docs' committed study)
        fig = Figure(figsize=(12, 4))
        track, force = fig.subplots(1, 2)
        internal = ()
        for name in names:
            try:
                result = comparison.find(name, path).result
            except KeyError:
                continue
            if result is None:  # metrics only (the docs' committed study)
                continue
            internal = result.layout.internal  # type: ignore[attr-defined]  # comparison run (object there)
            track.semilogy(result.time, np.maximum(result.position_error, 1e-9), label=name)  # type: ignore[attr-defined]
            force.semilogy(result.time, np.maximum(result.force_error, 1e-6), label=name)  # type: ignore[attr-defined]
        track.set_ylabel("|p - p_d| (m)")
        force.set_ylabel(_force_label(internal))
        for ax in (track, force):
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3, which="both")
            _legend(ax)
        fig.suptitle(f"All controllers on the {path.replace('_', '-')}")
        figures.append(
            (
                _save(fig, folder, f"errors_{path}.png"),
                f"Tracking and interaction-force errors, {path.replace('_', '-')}",
            )
        )
    swept = [name for name in names if name not in NO_MASS_SWEEP]
    columns = min(len(names), 4)  # a grid, not one row of 11 panels
    panel_rows = -(-len(names) // columns)
    fig = Figure(figsize=(3.2 * columns, 3.0 * panel_rows + 0.6))
    grid_axes = fig.subplots(nrows=panel_rows, ncols=columns, squeeze=False).ravel()
    for spare in grid_axes[len(names) :]:
        spare.set_visible(False)
    axes = grid_axes[: len(names)]
    cmap = matplotlib.colormaps["RdYlGn"].with_extremes(bad="lightgray")
    for ax, name in zip(axes, names):  # every controller has its panel
        periods, delays, grid = comparison.stability(name)
        ax.set_title(name, fontsize="small")
        if grid.size == 0:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes, fontsize="small")
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        shown = np.where(comparison.ran(name), grid.astype(float), np.nan)  # gray: not run
        ax.imshow(shown, cmap=cmap, vmin=0, vmax=1, origin="lower", aspect="auto")
        ax.set_xticks(range(len(delays)), [f"{1e3 * d:g}" for d in delays])
        ax.set_yticks(range(len(periods)), [f"{1e3 * p:g}" for p in periods])
        ax.set_xlabel("input delay (ms)")
    for ax in axes[::columns]:
        ax.set_ylabel("control period (ms)")
    fig.suptitle("Stability map on the circle (green: stable, gray: not run)")
    figures.append(
        (
            _save(fig, folder, "stability_map.png"),
            "Stability map: control period x input delay (green: stable, gray: not run)",
        )
    )
    masses = sorted({r.case.plant_mass for r in comparison.results})
    fig = Figure(figsize=(12, 7))
    axes = fig.subplots(2, len(PATHS))
    for column, path in enumerate(PATHS):
        for name in [n for n in swept if n not in TIMING_ONLY]:
            track, force = [], []
            for mass in masses:
                try:
                    m = comparison.find(name, path, plant_mass=mass).metrics
                except KeyError:
                    track.append(np.nan)
                    force.append(np.nan)
                    continue
                track.append(m["tracking_max_after_0.5s_m"] or np.nan)
                force.append(m["force_error_max_after_0.5s_N"] or np.nan)
            axes[0, column].semilogy(masses, track, "o-", label=name)
            axes[1, column].semilogy(masses, force, "o-", label=name)
        axes[0, column].set_title(path.replace("_", "-"))
        axes[0, column].set_ylabel("max tracking error after 0.5 s (m)")
        axes[1, column].set_ylabel("max force error after 0.5 s (N)")
        for ax in axes[:, column]:
            ax.set_xlabel("plant object mass (kg); controllers assume 10 kg")
            ax.grid(alpha=0.3, which="both")
    _legend(axes[0, 0])
    figures.append((_save(fig, folder, "mass_robustness.png"), "Robustness to the object mass"))
    return figures + _extra_figures(comparison.extras, folder)


def _extra_figures(extras: dict, folder: Path) -> list[tuple[str, str]]:
    """The friction-margin and actuator-loss figures of the comparison's own runs
    (:mod:`closedchain.analysis.comparison.extras`), where it has them."""
    figures = []
    friction = {
        mode: extras[f"friction_{mode}"] for mode in ("constant", "online") if f"friction_{mode}" in extras
    }
    if friction:
        spec = next(iter(friction.values())).spec
        fig = Figure(figsize=(4.8 * len(spec.contacts), 3.8))
        axes = np.atleast_1d(fig.subplots(1, len(spec.contacts)))
        reports = {mode: run.report for mode, run in friction.items()}
        for k, ax in enumerate(axes):
            plot_friction_margin(ax, reports, k, spec)
        axes[0].legend(fontsize="x-small")
        fig.suptitle("dual_arm_box_friction: friction margin, constant set-point vs online squeeze")
        figures.append(
            (
                _save(fig, folder, "friction_margin.png"),
                "Friction margin mu f_n - |f_t| per contact: constant internal-force "
                "set-point against the online squeeze (below 0: slip)",
            )
        )
    lost = {
        mode: extras[f"actuator_loss_{mode}"]
        for mode in ("switched", "unswitched")
        if f"actuator_loss_{mode}" in extras
    }
    if lost:
        fig = Figure(figsize=(12, 4))
        track, force = fig.subplots(1, 2)
        for mode, run in lost.items():
            result = run.result
            track.semilogy(result.time, np.maximum(result.position_error, 1e-9), label=mode)
            force.semilogy(result.time, np.maximum(result.force_error, 1e-6), label=mode)
        failure = next(iter(lost.values())).scenario.actuator_failure
        track.set_ylabel("|p - p_d| (m)")
        force.set_ylabel("controlled |t - t_d| (N)")
        for ax in (track, force):
            ax.axvline(failure.time, color="black", lw=0.8, ls="--", label=f"joint {failure.joint} lost")
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3, which="both")
            _legend(ax)
        fig.suptitle("paper_circle_actuator_loss: switched to the reduced output set vs not")
        figures.append(
            (
                _save(fig, folder, "actuator_loss.png"),
                f"One actuator lost at {failure.time:g} s: tracking and force errors, "
                "switched vs unswitched controller",
            )
        )
    return figures
