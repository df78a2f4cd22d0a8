"""The overview page of a 3-D run (matplotlib Figure, no pyplot state): the pose error,
the internal-wrench error and the torques, each over the full run; a failed run is marked
where it failed (the planar :mod:`.run_plots` conventions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .run_plots import COLORS, FAILED, mark_failure

__all__ = ["run_overview_3d"]


def _lines(ax, time, values, labels) -> None:
    for k, label in enumerate(labels):
        ax.plot(time, values[:, k], lw=1.0, color=COLORS[k % len(COLORS)], label=label)


def run_overview_3d(run, path: Path, title: str) -> Figure:
    """One page per 3-D run (a :class:`~closedchain.analysis.scenario3d.ScenarioRun3D`):
    the centre of mass's error (mm, per axis and its norm), the rotation's error (the
    angle of R_d^T R, mrad), the internal wrench's error t - t_d per coordinate (N, N m)
    and the torques as fractions of their limits. Returns the figure it wrote.

    Parameters
    ----------
    run : ScenarioRun3D
        The run.
    path : Path
        The image file written.
    title : str
        The page's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..model.internal3d import internal_names_3d

    result, scenario = run.result, run.scenario
    time = result.time
    fig = Figure(figsize=(13, 7.5))
    axes = fig.subplots(2, 2)
    error = (result.com - result.com_desired) * 1e3
    _lines(axes[0, 0], time, error, ["x", "y", "z"])
    axes[0, 0].plot(time, np.linalg.norm(error, axis=1), color="black", lw=1.4, label="|e|")
    axes[0, 0].set(title="centre-of-mass error com - com_d", xlabel="t [s]", ylabel="mm")
    axes[0, 1].plot(time, result.angle_error * 1e3, color="tab:red", lw=1.2, label="angle of R_d^T R")
    axes[0, 1].set(title="rotation error", xlabel="t [s]", ylabel="mrad")
    _lines(axes[1, 0], time, result.internal - result.internal_desired, internal_names_3d(scenario.mechanism))
    axes[1, 0].set(title="internal-wrench error t - t_d", xlabel="t [s]", ylabel="N (tension), N m (moments)")
    axes[1, 0].ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    limits = scenario.torque_limits()
    _lines(axes[1, 1], time, result.torque / limits, scenario.mechanism.joint_names)
    for bound in (-1.0, 1.0):
        axes[1, 1].axhline(bound, color="black", lw=0.8, ls=":")
    axes[1, 1].set(title="torques / torque limits", xlabel="t [s]", ylabel="tau / limit")
    for ax in axes.flat:
        mark_failure(ax, run)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=2 if len(ax.get_lines()) > 6 else 1, loc="best")
    color = "black"
    if not result.completed:
        title, color = f"{title} - FAILED: {result.message[:90]}", FAILED["color"]
    fig.suptitle(title, color=color)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return fig
