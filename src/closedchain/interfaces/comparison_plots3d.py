"""The figure of a 3-D comparison (:mod:`closedchain.analysis.comparison.study3d`):
errors against time, log scale, one curve per controller (matplotlib, no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.comparison.study3d import Comparison3D

__all__ = ["comparison_figures_3d"]

#: Floor (each panel's unit) of the log axes: an error of exactly 0 would vanish.
FLOOR = 1e-12


def comparison_figures_3d(comparison: Comparison3D, folder: Path) -> list[tuple[str, str]]:
    """Write ``errors.png``: |com - com_d| (m), the angle of R_d^T R (rad) and |t - t_d|
    (N, N m) against time (s), one curve per controller.

    Parameters
    ----------
    comparison : Comparison3D
        The runs of one 3-D scenario.
    folder : Path
        Where the figure is written (it exists).

    Returns
    -------
    list of tuple of str
        [(file name, caption)] of the figure written.
    """
    fig = Figure(figsize=(14, 4))
    axes = fig.subplots(1, 3)
    panels = (
        ("position_error", "|com - com_d| (m)"),
        ("angle_error", "angle of R_d^T R (rad)"),
        ("force_error", "|t - t_d| (N, N m)"),
    )
    for name, run in comparison.runs.items():
        for ax, (key, _) in zip(axes, panels):
            ax.semilogy(run.result.time, np.maximum(getattr(run.result, key), FLOOR), label=name)
    for ax, (_, label) in zip(axes, panels):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{comparison.scenario.name}: errors on the reduced plant")
    fig.tight_layout()
    fig.savefig(Path(folder) / "errors.png", dpi=100)
    return [
        (
            "errors.png",
            f"{comparison.scenario.name}: tracking, angle and internal-wrench "
            "errors against time, one curve per controller (log scale)",
        )
    ]
