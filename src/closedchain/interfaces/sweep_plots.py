"""Figures of a Monte Carlo sweep: histograms with percentile marks and the failure rate
(:func:`sweep_figure`); first-order sensitivities and the strongest dependences
(:func:`sensitivity_figure`); both at once (:func:`sweep_figures`)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from .._children import ignore_sigint
from ..analysis.sweep import COMPLETED, METRICS, THRESHOLD_SIGMAS

__all__ = ["sensitivity_figure", "sweep_figure", "sweep_figures"]

_LABELS = {
    "tracking_rms_after_0.5s_m": ("tracking RMS after 0.5 s", "mm", 1e3),
    "tracking_max_after_0.5s_m": ("tracking max after 0.5 s", "mm", 1e3),
    "force_error_max_after_0.1s_N": ("force error max after 0.1 s", "N", 1.0),
    "peak_torque_Nm": ("peak |torque|", "N m", 1.0),
}
_MARKS = (50, 95, 99)
_PARAMETER_LABELS = {
    "object_mass_kg": ("object mass", "kg", 1.0),
    "object_inertia_kg_m2": ("object inertia", "kg m^2", 1.0),
    "control_period_s": ("control period", "ms", 1e3),
    "input_delay_s": ("input delay", "ms", 1e3),
    "angle_noise_std_rad": ("angle noise std", "mrad", 1e3),
    "rate_noise_std_rad_s": ("rate noise std", "mrad/s", 1e3),
}
#: Display unit and scale of the per-scenario columns' SI units.
_UNITS = {"m": ("mm", 1e3), "rad": ("mrad", 1e3), "N": ("N", 1.0), "Nm": ("N m", 1.0)}


def _parameter_label(column: str) -> tuple[str, str, float]:
    """(label, unit, scale) of a sampled parameter column of
    :func:`closedchain.analysis.sweep.parameter_columns`: the fixed ones, the initial pose
    (``initial_<coordinate>_<unit>``) and the internal set-points
    (``force_setpoint_<channel>_<unit>``)."""
    if column in _PARAMETER_LABELS:
        return _PARAMETER_LABELS[column]
    for prefix, what in (("initial_", "initial"), ("force_setpoint_", "set-point")):
        if column.startswith(prefix):
            name, unit = column[len(prefix) :].rsplit("_", 1)
            shown, scale = _UNITS.get(unit, (unit, 1.0))
            return f"{what} {name}", shown, scale
    return column, "", 1.0


def sweep_figure(rows: list[dict], summary: dict, path: Path, title: str = "sweep") -> Path:
    """Write a 2x2 PNG: one histogram per metric over the completed runs, with the
    50th/95th/99th percentiles marked; the title gives the failure rate and the
    first failing run indices.

    Parameters
    ----------
    rows : list of dict
        :func:`~closedchain.analysis.sweep.run_sweep`'s rows.
    summary : dict
        :func:`~closedchain.analysis.sweep.summarize`'s.
    path : Path
        The PNG written (its folder made).
    title : str
        The figure's title (the scenario's name).

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib.figure import Figure  # here: importing this module stays light

    figure = Figure(figsize=(11, 7.5), layout="constrained")
    axes = figure.subplots(2, 2).ravel()
    good = [row for row in rows if row["status"] in COMPLETED]
    for ax, name in zip(axes, METRICS):
        label, unit, scale = _LABELS[name]
        values = np.array([row[name] for row in good], float) * scale
        values = values[np.isfinite(values)]
        if len(values) and np.ptp(values) == 0.0:  # no histogram of a constant
            ax.text(
                0.5,
                0.5,
                f"{values[0]:.4g} {unit} in every completed run",
                ha="center",
                va="center",
                transform=ax.transAxes,
            )
            ax.set_xticks([])
            ax.set_yticks([])
        elif len(values):
            # one filled outline, not a patch per bar (ax.hist: ~0.1 s a panel at 60 bins)
            counts, edges = np.histogram(values, bins=min(60, max(10, int(np.sqrt(len(values))))))
            ax.stairs(counts, edges, fill=True, color="#4c72b0", alpha=0.85)
            for q, style in zip(_MARKS, ("-", "--", ":")):
                value = np.percentile(values, q)
                ax.axvline(value, color="#c44e52", linestyle=style, label=f"p{q} = {value:.4g} {unit}")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no completed runs", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(f"{label} ({unit})")
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    failing = summary["failing_runs"]
    listed = ", ".join(map(str, failing[:12])) + (" ..." if len(failing) > 12 else "")
    figure.suptitle(
        f"{title}: {summary['runs']} runs, failure rate "
        f"{100 * summary['failure_rate']:.2f} % ({summary['failures']})"
        + (f"; failing runs {listed}" if failing else ""),
        fontsize=11,
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path


def sensitivity_figure(rows: list[dict], summary: dict, path: Path, title: str = "sweep") -> Path:
    """Write a PNG: left, the first-order sensitivity S1 (share of the variance explained)
    of each metric (rows) to each sampled parameter (columns;
    ``summary["sensitivity_over_completed_runs"]``), with each row's sum over the cells
    above the noise floor (at most 1 up to that bias; the rest is interactions), the cells
    at the floor greyed out;
    right, each metric against the parameter that explains most of it, completed runs.

    Parameters
    ----------
    rows : list of dict
        :func:`~closedchain.analysis.sweep.run_sweep`'s rows.
    summary : dict
        :func:`~closedchain.analysis.sweep.summarize`'s.
    path : Path
        The PNG written (its folder made).
    title : str
        The figure's title (the scenario's name).

    Returns
    -------
    Path
        ``path``.
    """
    correlation = summary["sensitivity_over_completed_runs"]
    parameters = list(correlation)
    from matplotlib.figure import Figure  # here: importing this module stays light

    figure = Figure(figsize=(14, 7), layout="constrained")
    axes = figure.subplot_mosaic([["heat", "m0", "m1"], ["heat", "m2", "m3"]], width_ratios=[1.1, 1, 1])
    heat = axes["heat"]
    if parameters:
        # rows: metrics, columns: parameters, then their sum. Each row is one metric's
        # variance shared out over the parameters: it sums to at most 1 (the rest is
        # interactions) but for each estimate's noise; a cell below the noise threshold
        # (analysis.sweep.noise_threshold) is no evidence of an effect: greyed, not summed.
        s1 = np.array(
            [
                [np.nan if correlation[p][m] is None else correlation[p][m] for p in parameters]
                for m in METRICS
            ]
        )
        threshold = np.array([correlation[p].get("threshold", 0.0) for p in parameters])
        effect = s1 > threshold
        sums = np.where(np.all(np.isnan(s1), axis=1), np.nan, np.sum(np.where(effect, s1, 0.0), axis=1))
        table = np.column_stack([s1, sums])
        shown = np.column_stack([np.where(effect, s1, np.nan), table[:, -1]])
        image = heat.imshow(shown, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
        for (i, j), value in np.ndenumerate(table):
            noise = j < len(parameters) and not np.isnan(value) and not effect[i, j]
            heat.text(
                j,
                i,
                "-" if np.isnan(value) else f"{value:.2f}",
                ha="center",
                va="center",
                fontsize=9,
                color="0.55" if noise or np.isnan(value) else ("black" if value > 0.6 else "white"),
            )
        heat.axvline(len(parameters) - 0.5, color="white", linewidth=3)
        heat.set_yticks(range(len(METRICS)), [_LABELS[m][0] for m in METRICS], fontsize=8)
        heat.set_xticks(
            range(len(parameters) + 1),
            [_parameter_label(p)[0] for p in parameters] + ["sum of effects"],
            rotation=30,
            ha="right",
            fontsize=9,
        )
        figure.colorbar(image, ax=heat, shrink=0.6, label="S1, share of the metric's variance explained")
        heat.set_xlabel(
            f"grey: below the noise threshold ({THRESHOLD_SIGMAS:g} sigma above "
            f"the floor; at most {max(threshold):.3f}): no evidence of an effect",
            fontsize=8,
        )
    else:
        heat.text(0.5, 0.5, "no parameter varies", ha="center", va="center", transform=heat.transAxes)
    heat.set_title("first-order sensitivity, completed runs", fontsize=10)
    good = [row for row in rows if row["status"] in COMPLETED]
    for k, metric in enumerate(METRICS):
        ax = axes[f"m{k}"]
        label, unit, scale = _LABELS[metric]
        ranked = [(correlation[p][metric], p) for p in parameters if correlation[p][metric] is not None]
        if not ranked or not good:
            values = np.array([row[metric] for row in good], float) * scale
            values = values[np.isfinite(values)]
            text = (
                f"constant over the runs:\n{values[0]:.4g} {unit}"
                if len(values) and np.ptp(values) == 0.0
                else "no varying parameter"
            )
            ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            ax.set_title(label, fontsize=9)
            continue
        strength, parameter = max(ranked)
        p_label, p_unit, p_scale = _parameter_label(parameter)
        x = np.array([row[parameter] for row in good], float) * p_scale
        y = np.array([row[metric] for row in good], float) * scale
        ax.scatter(x, y, s=4, alpha=0.35, color="#4c72b0", rasterized=True, linewidths=0)
        ax.set_xlabel(f"{p_label} ({p_unit})")
        ax.set_ylabel(f"{label} ({unit})")
        ax.set_title(f"S1 = {strength:.2f}", fontsize=9)
        ax.grid(alpha=0.3)
    figure.suptitle(f"{title}: what the metrics depend on ({len(good)} completed runs)", fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path


def _fork(draw, *args, group: bool = False) -> int | None:
    """``draw(*args)`` in a forked child (its process id), or None where this system does
    not fork or this process runs other threads. The child ignores Ctrl-C (this process
    stops it), dies with this process (:func:`closedchain._children.die_with_parent`), is
    the leader of a process group of its own where ``group`` (its children then die with
    it by ``killpg``) and leaves with os._exit: status 0 once ``draw`` has returned, 1 if
    it raised (this process then draws again, and raises what it raises)."""
    # only from a single-threaded process: a fork copies the locks other threads hold (a
    # local cluster's event loop, a progress bar's monitor), which the child could wait on
    if not hasattr(os, "fork") or not sys.platform.startswith("linux") or threading.active_count() > 1:
        return None
    parent = os.getpid()
    pid = os.fork()
    if pid:
        if group:  # here too: the group exists before the child has run a line
            with contextlib.suppress(OSError):
                os.setpgid(pid, pid)
        return pid
    code = 1
    try:
        if group:
            os.setpgid(0, 0)
        ignore_sigint(parent)
        draw(*args)
        code = 0
    except BaseException:  # noqa: BLE001 - drawn again by the parent
        pass
    finally:
        os._exit(code)


@contextlib.contextmanager
def sweep_figures(rows: list[dict], summary: dict, folder: Path, title: str = "sweep"):
    """Write ``folder/sweep.png`` (:func:`sweep_figure`) and ``folder/sensitivity.png``
    (:func:`sensitivity_figure`) around the ``with`` block (it gets their paths). Where
    processes fork (Linux) the second is drawn in a child process from the start of the
    block, while the block runs and this process then draws the first (each takes
    ~0.5 s: on two cores both take the time of one). An error in the block or the first
    figure stops the child.

    Parameters
    ----------
    rows : list of dict
        :func:`~closedchain.analysis.sweep.run_sweep`'s rows.
    summary : dict
        :func:`~closedchain.analysis.sweep.summarize`'s.
    folder : Path
        Where the two PNGs are written (made).
    title : str
        The figure's title (the scenario's name).

    Yields
    ------
    sweep, sensitivity : Path
        The two figures' paths (written once the block has run).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    first, second = folder / "sweep.png", folder / "sensitivity.png"
    child = _fork(sensitivity_figure, rows, summary, second, title)
    drawn = False
    try:
        yield first, second
        sweep_figure(rows, summary, first, title)
        if child is not None:
            status, child = _wait(child, CHILD_DEADLINE), None
            drawn = status == 0
    except BaseException:
        if child is not None:  # a Ctrl-C or an error: no orphan left
            _kill(child)
        raise
    if not drawn:
        sensitivity_figure(rows, summary, second, title)


#: s: the longest the command waits for the child's figure (~0.5 s of work; a child stuck
#: on a lock it inherited at the fork is killed and the figure drawn here instead)
CHILD_DEADLINE = 30.0


def _wait(child: int, seconds: float) -> int | None:
    """The child's exit code, or None where it was still running after ``seconds`` s
    (then killed and reaped)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            done, status = os.waitpid(child, os.WNOHANG)
        except ChildProcessError:  # reaped by another (a library's child watcher): unknown
            return None
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.01)
    _kill(child)
    return None


def _kill(child: int) -> None:
    """Kill and reap ``child`` (where another has not reaped it already)."""
    with contextlib.suppress(ProcessLookupError, ChildProcessError):
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
