"""Figures of the controller comparison (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.comparison.study import NOMINAL_ONLY, TIMING_ONLY, Comparison

__all__ = ["comparison_figures"]

PATHS = ("line", "circle", "figure_eight")


def _save(fig: Figure, folder: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=100)
    return name


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:        # a path or mass with no runs has none
        ax.legend(fontsize="x-small")


def _force_label(internal) -> str:
    """|t - t_d| of the run's internal coordinates, named from its layout."""
    names = ", ".join(internal) or "t"
    unit = "N, N m" if any(n.startswith(("MI", "moment.")) for n in internal) else "N"
    return f"|({names}) - set-point| ({unit})"


def comparison_figures(comparison: Comparison, folder: Path) -> list[tuple[str, str]]:
    """Errors over time per path, the stability map, mass robustness; (file, caption) pairs."""
    folder = Path(folder)
    figures = []
    names = comparison.controllers
    for path in PATHS:
        fig = Figure(figsize=(12, 4))
        track, force = fig.subplots(1, 2)
        internal = ()
        for name in names:
            try:
                result = comparison.find(name, path).result
            except KeyError:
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
        figures.append((_save(fig, folder, f"errors_{path}.png"),
                        f"Tracking and interaction-force errors, {path.replace('_', '-')}"))
    swept = [name for name in names if name not in NOMINAL_ONLY]
    fig = Figure(figsize=(3.0 * len(names), 3.4))
    axes = np.atleast_1d(fig.subplots(1, len(names)))
    for ax, name in zip(axes, names):             # every controller has its panel
        periods, delays, grid = comparison.stability(name)
        ax.set_title(name, fontsize="small")
        if name in NOMINAL_ONLY or grid.size == 0:
            ax.text(0.5, 0.5, "nominal runs only:\nnot on the timing grid" if name in
                    NOMINAL_ONLY else "no runs", ha="center", va="center",
                    transform=ax.transAxes, fontsize="small")
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, origin="lower", aspect="auto")
        ax.set_xticks(range(len(delays)), [f"{1e3 * d:g}" for d in delays])
        ax.set_yticks(range(len(periods)), [f"{1e3 * p:g}" for p in periods])
        ax.set_xlabel("input delay (ms)")
    axes[0].set_ylabel("control period (ms)")
    fig.suptitle("Stability map on the circle (green: stable)")
    figures.append((_save(fig, folder, "stability_map.png"),
                    "Stability map: control period x input delay (green: stable)"))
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
    figures.append((_save(fig, folder, "mass_robustness.png"),
                    "Robustness to the object mass"))
    return figures
