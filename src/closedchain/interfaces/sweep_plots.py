"""Summary figure of a Monte Carlo sweep: histograms with percentile marks, failure rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.sweep import METRICS

__all__ = ["sweep_figure"]

_LABELS = {
    "tracking_rms_after_0.5s_m": ("tracking RMS after 0.5 s", "mm", 1e3),
    "tracking_max_after_0.5s_m": ("tracking max after 0.5 s", "mm", 1e3),
    "force_error_max_after_0.1s_N": ("force error max after 0.1 s", "N", 1.0),
    "peak_torque_Nm": ("peak |torque|", "N m", 1.0),
}
_MARKS = (50, 95, 99)


def sweep_figure(rows: list[dict], summary: dict, path: Path, title: str = "sweep") -> Path:
    """Write a 2x2 PNG: one histogram per metric over the successful runs, with the
    50th/95th/99th percentiles marked; the title gives the failure rate and the
    first failing run indices."""
    figure = Figure(figsize=(11, 7.5), layout="constrained")
    axes = figure.subplots(2, 2).ravel()
    good = [row for row in rows if row["status"] == "success"]
    for ax, name in zip(axes, METRICS):
        label, unit, scale = _LABELS[name]
        values = np.array([row[name] for row in good], float) * scale
        values = values[np.isfinite(values)]
        if len(values):
            ax.hist(values, bins=min(60, max(10, int(np.sqrt(len(values))))), color="#4c72b0",
                    alpha=0.85)
            for q, style in zip(_MARKS, ("-", "--", ":")):
                value = np.percentile(values, q)
                ax.axvline(value, color="#c44e52", linestyle=style,
                           label=f"p{q} = {value:.4g} {unit}")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no successful runs", ha="center", va="center",
                    transform=ax.transAxes)
        ax.set_xlabel(f"{label} ({unit})")
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    failing = summary["failing_runs"]
    listed = ", ".join(map(str, failing[:12])) + (" ..." if len(failing) > 12 else "")
    figure.suptitle(f"{title}: {summary['runs']} runs, failure rate "
                    f"{100 * summary['failure_rate']:.2f} % ({summary['failures']})"
                    + (f"; failing runs {listed}" if failing else ""), fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path
