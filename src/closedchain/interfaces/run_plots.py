"""Panels of one run (matplotlib Axes, no pyplot state) and its overview page.

Conventions every panel follows: the desired signal is a thick light band and the actual
one a thin line on top of it, so that both stay visible where they coincide; a sample's
desired value holds over [t_k, t_k + h) (the trajectories' jump convention), so desired
signals are drawn as held steps ending at the run's last instant; full ranges are shown
(a zoom is a second panel, labelled as such); a failed run is marked where it failed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.metrics import POSITION_TOLERANCE
from ..analysis.scenario import ScenarioRun
from ..trajectories import path_distances
from ._panel_style import ACTUAL, COLORS, DESIRED, FAILED, _held, mark_failure, time_ticks
from ._panel_style import LOST as LOST  # re-exported, with the others
from .drawing import arm_points, object_outline

__all__ = [
    "ACTUAL",
    "DESIRED",
    "mark_failure",
    "plot_errors",
    "plot_force_error",
    "plot_forces",
    "plot_path",
    "plot_torques",
    "plot_tracking_error",
    "plot_velocity",
    "run_overview",
    "time_ticks",
]


def plot_path(ax, run: ScenarioRun, *, draw_linkage: bool = True) -> None:
    """Desired path p_d(t) and actual path p(t) in the plane, both marked at the same
    round times (with a connector: how far the point trails its desired one), and the
    linkage at t = 0 and at the end, each pose labelled with its time.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    draw_linkage : bool
        Draw the linkage at the start and the end.
    """
    result = run.result
    desired, actual = result.position_desired, result.position
    ax.plot(desired[:, 0], desired[:, 1], **{**DESIRED, "label": "desired p_d(t)"})
    ax.plot(actual[:, 0], actual[:, 1], **{**ACTUAL, "label": "actual p(t)"})
    if len(result.time):
        step = time_ticks(float(result.time[-1]) or 1.0)
        ticks = np.arange(0.0, result.time[-1] + 0.5 * result.control_period, step)
        marks = np.searchsorted(result.time, ticks - 0.5 * result.control_period)
        marks = marks[marks < len(result.time)]  # the samples nearest the round times
        for k in marks:
            ax.plot(
                [desired[k, 0], actual[k, 0]], [desired[k, 1], actual[k, 1]], color="0.5", lw=0.6, zorder=2
            )
        ax.plot(
            desired[marks, 0],
            desired[marks, 1],
            "o",
            mfc="white",
            mec="black",
            ms=4.5,
            zorder=3,
            label=f"p_d(t) every {step:g} s",
        )
        ax.plot(
            actual[marks, 0],
            actual[marks, 1],
            "x",
            color="tab:red",
            ms=4.5,
            zorder=3,
            label=f"p(t) every {step:g} s",
        )
    if draw_linkage and len(result.time):
        model = run.scenario.mechanism
        for index, shade, when, offset in (
            (0, 0.7, "t = 0", (6, -12)),
            (-1, 0.4, f"t = {result.time[-1]:g} s", (-6, 8)),
        ):
            for k, points in enumerate(arm_points(model, result.theta[index])):
                ax.plot(
                    points[:, 0],
                    points[:, 1],
                    "-o",
                    color=str(shade),
                    lw=1.0,
                    ms=3,
                    zorder=0,
                    label=f"linkage at {when}" if k == 0 else None,
                )
            outline = object_outline(model, result.pose[index])
            ax.plot(outline[:, 0], outline[:, 1], "-", color=str(shade), lw=1.6, zorder=0)
            ax.annotate(
                f"linkage at {when}",
                xy=result.pose[index][0:2],
                xytext=offset,
                textcoords="offset points",
                fontsize="x-small",
                color=str(shade - 0.3),
                ha="left" if offset[0] > 0 else "right",
            )
    if not result.completed and len(result.time):
        ax.plot(
            *actual[-1],
            "X",
            color=FAILED["color"],
            ms=9,
            zorder=4,
            label=f"FAILED: last sample before it (t = {result.time[-1]:.3g} s)",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize="x-small")


def plot_velocity(ax, run: ScenarioRun, component: int) -> None:
    """Desired (held) and actual object velocity along x (component 0) or y (1).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    component : int
        0 (x) or 1 (y).
    """
    result = run.result
    ax.step(*_held(result.time, result.velocity_desired[:, component]), where="post", **DESIRED)
    ax.plot(result.time, result.velocity[:, component], **ACTUAL)
    mark_failure(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"v{'xy'[component]} (m/s)")
    ax.legend(loc="best", fontsize="small")


def plot_torques(ax, run: ScenarioRun, arm: str | None = None) -> None:
    """Joint torques of one arm (by name; None: every joint), with the limits.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    arm : str, optional
        The arm's name (None: every joint).
    """
    result, mechanism = run.result, run.scenario.mechanism
    sl = mechanism.joint_slice(arm) if arm is not None else slice(0, mechanism.joint_count)
    for joint in range(sl.start, sl.stop):
        ax.plot(
            result.time,
            result.torque[:, joint],
            color=COLORS[joint % len(COLORS)],
            lw=1.2,
            label=f"tau{joint + 1} ({mechanism.joint_names[joint]})",
        )
    limit = float(np.max(result.torque_limit))
    if limit < 1e6:
        for sign in (1, -1):
            ax.axhline(sign * limit, color="gray", ls="--", lw=0.8)
    mark_failure(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("torque (N m)")
    ax.legend(loc="best", fontsize="small")


def _zoom_window(run: ScenarioRun) -> tuple[float, float]:
    desired = run.result.interaction_force_desired
    span = max(1.0, float(np.ptp(desired)) + 1.0)
    return float(desired.min()) - span, float(desired.max()) + span


def plot_forces(ax, run: ScenarioRun, *, zoom_ax=None) -> None:
    """Internal-force coordinates (the paper's F_Ix, F_Iy) against their set-points over
    their full range (transients included); ``zoom_ax``: a second panel with the same
    curves cut to the set-points, labelled as a zoom (its window shaded on ``ax``).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    zoom_ax : matplotlib.axes.Axes, optional
        The zoom panel.
    """
    result = run.result
    for target in (ax,) if zoom_ax is None else (ax, zoom_ax):
        for axis, name in enumerate(result.layout.internal):
            color = COLORS[axis % len(COLORS)]
            target.step(
                *_held(result.time, result.interaction_force_desired[:, axis]),
                where="post",
                **{**DESIRED, "color": color, "label": f"{name} desired"},
            )
            target.plot(result.time, result.interaction_force[:, axis], color=color, lw=1.1, label=name)
        mark_failure(target, run)
        target.set_xlabel("t (s)")
    ax.set_ylabel("internal force (N, N m)")
    ax.legend(loc="best", fontsize="small")
    if zoom_ax is not None and len(result.time):
        low, high = _zoom_window(run)
        ax.axhspan(low, high, color="gold", alpha=0.25, lw=0, label="zoom window (below)")
        ax.legend(loc="best", fontsize="small")
        zoom_ax.set_ylim(low, high)
        zoom_ax.set_ylabel("zoom (N, N m)")
        zoom_ax.set_title(
            f"zoom to the set-points: {low:g} to {high:g} (the panel above: full range)", fontsize="small"
        )


def plot_tracking_error(ax, run: ScenarioRun) -> None:
    """|p - p_d| (to the desired point) and the distance to the geometric path against
    time, log scale, with the 1 mm line of the paper's claims.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    """
    result = run.result
    ax.semilogy(
        result.time,
        np.maximum(result.position_error, 1e-12),
        color="tab:red",
        label="|p - p_d| (to the trajectory)",
    )
    trajectory, duration = run.scenario.trajectory, run.scenario.duration
    path = path_distances(trajectory, result.position, duration)
    ax.semilogy(
        result.time, np.maximum(path, 1e-12), color="tab:blue", lw=1.0, ls="--", label="distance to the path"
    )
    ax.axhline(POSITION_TOLERANCE, color="black", ls=":", lw=1.0, label="1 mm")
    mark_failure(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tracking error (m)")
    ax.legend(loc="best", fontsize="small")


def plot_force_error(ax, run: ScenarioRun) -> None:
    """|t - t_d| of the internal-force coordinates against time, log scale.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    """
    result = run.result
    ax.semilogy(
        result.time,
        np.maximum(result.force_error, 1e-12),
        color="tab:blue",
        label="|F_I - F_I,d|" if len(result.layout.internal) == 2 else "|t - t_d|",
    )
    ax.axvline(0.1, color="gray", ls=":", lw=0.8, label="t = 0.1 s")
    mark_failure(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("internal-force error (N, N m)")
    ax.legend(loc="best", fontsize="small")


def plot_errors(ax, run: ScenarioRun) -> None:
    """Tracking error |p - p_d| and internal-force error |t - t_d| against time (log).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    """
    result = run.result
    ax.semilogy(result.time, np.maximum(result.position_error, 1e-12), color="tab:red", label="|p - p_d| (m)")
    ax.semilogy(result.time, np.maximum(result.force_error, 1e-12), color="tab:blue", label="|t - t_d| (N)")
    ax.axhline(POSITION_TOLERANCE, color="gray", ls=":", lw=0.8, label="1 mm")
    mark_failure(ax, run)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error")
    ax.legend(loc="best", fontsize="small")


def run_overview(run: ScenarioRun, path: Path, title: str) -> Figure:
    """One page per run: path, velocities, torques, forces (full range), errors; a failed
    run says so in red in its title and on every panel. Returns the figure it wrote.

    Parameters
    ----------
    run : ScenarioRun
        The run.
    path : Path
        The image file written.
    title : str
        The page's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(13, 7.5))
    axes = fig.subplots(2, 3)
    plot_path(axes[0, 0], run)
    plot_velocity(axes[0, 1], run, 0)
    plot_velocity(axes[0, 2], run, 1)
    plot_torques(axes[1, 0], run)
    plot_forces(axes[1, 1], run)
    plot_errors(axes[1, 2], run)
    color = "black"
    if not run.result.completed:
        title, color = f"{title} - FAILED: {run.result.message[:90]}", FAILED["color"]
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title, color=color)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return fig
