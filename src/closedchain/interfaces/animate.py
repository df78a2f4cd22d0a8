"""``closedchain animate``: a GIF of a run of any mechanism from its ``timeseries.csv``.

Draws every arm (from theta1..theta_n and the mechanism), the object (a dot, or the
polygon of a rigid object's grasp points), the desired path and each grasp's force on the
object as an arrow at its grasp point (scale stated in the frame; arrows at one point side
by side; an arrow longer than 0.3 of the scene or leaving the frame is shortened, and the
frame says so). The mechanism comes
from the run's ``metrics.json`` (its ``scenario``, which round-trips through the scenario
file format), the paper's five-bar otherwise. matplotlib with Pillow; no display needed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure

from ..analysis.config import parse_scenario
from ..errors import ClosedChainError, ConfigError
from ..model import FiveBar
from ..model.mechanism import Mechanism
from ..model.planar import grasp_point_terms
from .drawing import ARM_COLORS, arm_points, object_outline, scene_limits

__all__ = ["animate_run", "read_run", "run_status"]


#: Force arrows: the longest drawn, as a share of the scene's span (longer ones are
#: clipped, and the frame says so), and the sideways spacing of arrows at one grasp point.
ARROW_SHARE = 0.3
SIDE_BY_SIDE = 0.012
#: Limits of a GIF: frames per second, and frames in all (~10 MB, a few minutes to draw).
MAX_FPS = 100
MAX_FRAMES = 5000


def read_run(run_dir: Path) -> tuple[dict[str, np.ndarray], Mechanism, str]:
    """(columns by name, mechanism, note) of a run folder; ConfigError for what is missing.

    Parameters
    ----------
    run_dir : Path
        A run folder (``timeseries.csv``, and ``metrics.json`` for the mechanism).

    Returns
    -------
    columns : dict of str to ndarray
        Each column of ``timeseries.csv``, shape (n,) (SI units, as written).
    mechanism : Mechanism
        From ``metrics.json``'s scenario, else the paper's five-bar.
    note : str
        Why the five-bar was assumed ("" where the scenario was read).

    Raises
    ------
    ConfigError
        No ``timeseries.csv``, not UTF-8, a missing column, a non-numeric or non-finite
        table, fewer than two rows, t not increasing, or joint columns that do not fit the
        mechanism.
    """
    run_dir = Path(run_dir)
    csv = run_dir / "timeseries.csv"
    if not csv.is_file():
        raise ConfigError(
            f"{run_dir}: no timeseries.csv (expected a run folder written by "
            "closedchain simulate or reproduce)"
        )
    try:
        with csv.open(encoding="utf-8") as handle:
            header = handle.readline().strip().split(",")
    except UnicodeDecodeError:
        raise ConfigError(f"{csv}: not UTF-8 text (expected the CSV closedchain writes)") from None
    missing = [c for c in ("t", "x", "y", "x_d", "y_d", "theta1", "F1x", "F1y") if c not in header]
    if missing:
        raise ConfigError(f"{csv}: missing columns {', '.join(missing)}")
    try:
        table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise ConfigError(f"{csv}: not a numeric table ({error})") from None
    if table.shape[0] < 2 or not np.all(np.isfinite(table)):
        raise ConfigError(f"{csv}: expected at least two rows of finite numbers")
    if not np.all(np.diff(table[:, header.index("t")]) > 0):
        raise ConfigError(f"{csv}: column t must increase from row to row")
    columns = {name: table[:, i] for i, name in enumerate(header)}
    note = ""
    metrics = run_dir / "metrics.json"
    try:
        model = parse_scenario(json.loads(metrics.read_text())["scenario"], source=str(metrics)).mechanism
    except (OSError, KeyError, ValueError, TypeError, ClosedChainError):
        model, note = FiveBar().mechanism(), "no usable metrics.json: drawn as the paper's five-bar"
    joints = sum(1 for name in columns if name.startswith("theta"))
    if joints != model.joint_count:
        raise ConfigError(
            f"{csv}: {joints} joint columns, but the mechanism of {metrics.name} "
            f"has {model.joint_count} joints"
        )
    return columns, model, note


def animate_run(run_dir: Path, out: Path, *, fps: int = 20, speed: float = 0.5) -> int:
    """Write a GIF of the run in ``run_dir`` to ``out``; returns the number of frames (a
    3-D run folder, with its ``scenario.toml``: :func:`~.animate3d.animate_3d`).

    Parameters
    ----------
    run_dir : Path
        A run folder (planar: ``timeseries.csv``; 3-D: with ``scenario.toml``).
    out : Path
        The GIF written (its folder made).
    fps : int
        Frames per second, 1 to :data:`MAX_FPS`.
    speed : float
        Simulated seconds per real second (0.5 = half speed).

    Returns
    -------
    int
        The number of frames.

    Raises
    ------
    ConfigError
        ``out`` not a .gif, ``fps`` or ``speed`` out of range, more than :data:`MAX_FRAMES`
        frames, or a run folder :func:`read_run` refuses.
    """
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ConfigError(f"--out {out}: expected a file name ending in .gif")
    if not 1 <= fps <= MAX_FPS:
        raise ConfigError(f"--fps {fps}: expected 1 to {MAX_FPS} frames per second")
    if not (math.isfinite(speed) and speed > 0):
        raise ConfigError(
            f"--speed {speed}: expected a positive finite number (simulated seconds per second of GIF)"
        )
    if (Path(run_dir) / "scenario.toml").is_file():  # a 3-D run (analysis.run3d_files)
        from ..analysis.run3d_files import load_run_3d
        from .animate3d import animate_3d

        mechanism, result = load_run_3d(run_dir)
        return animate_3d(result, mechanism, out, fps=fps, speed=speed, status=run_status(run_dir))
    columns, model, _ = read_run(run_dir)
    time = columns["t"]
    count = (time[-1] - time[0]) * fps / speed
    if count > MAX_FRAMES:
        raise ConfigError(
            f"--fps {fps} / --speed {speed:g}: {count:.3g} frames for "
            f"{time[-1] - time[0]:g} s of run; expected at most {MAX_FRAMES} "
            "(raise --speed or lower --fps)"
        )
    frame_times = np.arange(time[0], time[-1] + 1e-12, speed / fps)
    frames = np.searchsorted(time, frame_times).clip(0, len(time) - 1)
    theta = np.column_stack([columns[f"theta{i + 1}"] for i in range(model.joint_count)])
    pose_names = ("x", "y", "angle")[: model.object.pose_size]
    pose = np.column_stack([columns[n] for n in pose_names])
    forces = [
        np.column_stack([columns[f"F{k + 1}x"], columns[f"F{k + 1}y"]]) for k in range(len(model.grasps))
    ]
    low, high = scene_limits(model, theta[frames])
    span = float(np.max(high - low))
    largest = max(1e-9, max(float(np.percentile(np.linalg.norm(f, axis=1), 95)) for f in forces))
    scale = 0.25 * span / largest  # m of arrow per N

    fig = Figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot()
    ax.plot(columns["x_d"], columns["y_d"], color="0.6", lw=1.0, label="desired path")
    (trace,) = ax.plot([], [], color="tab:red", lw=1.2, label="object")
    lines = [
        ax.plot([], [], "-o", color=ARM_COLORS[i % len(ARM_COLORS)], lw=2.5, ms=5, label=arm.name)[0]
        for i, arm in enumerate(model.arms)
    ]
    (body,) = ax.plot([], [], "-o" if model.object.pose_size == 2 else "-", color="black", ms=9, lw=2.0)
    arrows = [
        ax.quiver(
            [0],
            [0],
            [0],
            [0],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color=ARM_COLORS[i % len(ARM_COLORS)],
            width=0.006,
            zorder=5,
        )
        for i in range(len(forces))
    ]
    for i, grasp in enumerate(model.grasps):  # legend entries for the arrows
        ax.plot(
            [],
            [],
            color=ARM_COLORS[i % len(ARM_COLORS)],
            lw=1.0,
            marker=">",
            ms=5,
            label=f"F{i + 1} on the object ({grasp.arm})",
        )
    longest = ARROW_SHARE * span  # arrows are clipped to this length (m)
    # grasps at one point (a point object): side by side, not one arrow hiding the other
    shift = SIDE_BY_SIDE * span * (np.arange(len(forces)) - (len(forces) - 1) / 2.0)
    label = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize="small")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    internal = [
        name
        for name in columns
        if name.endswith("_d")
        and name[:-2] in columns
        and name[:-2] not in ("x", "y", "angle", "vx", "vy", "omega")
    ]
    status = run_status(run_dir)
    if status:
        ax.set_title(status, color="crimson", fontsize="medium")

    def draw(index):
        k = frames[index]
        for line, chain in zip(lines, arm_points(model, theta[k])):
            line.set_data(chain[:, 0], chain[:, 1])
        outline = object_outline(model, pose[k])
        body.set_data(outline[:, 0], outline[:, 1])
        trace.set_data(columns["x"][: k + 1], columns["y"][: k + 1])
        points = [
            np.array(
                grasp_point_terms(model.object, grasp, pose[k], [0.0] * len(pose[k]))[0][0:2], dtype=float
            )
            for grasp in model.grasps
        ]
        together = max(np.linalg.norm(p - points[0]) for p in points) < 1e-3 * span
        clipped = False
        for i, (arrow, point, force) in enumerate(zip(arrows, points, forces)):
            vector = force[k] * scale
            length = float(np.linalg.norm(vector))
            if length > longest:
                vector, clipped = vector * (longest / length), True
            if together and length > 0.0:  # shift across the arrow's direction
                point = point + shift[i] * np.array([-vector[1], vector[0]]) / np.linalg.norm(vector)
            inside = _inside_factor(point, vector, low, high)
            if inside < 1.0:  # the tip stays in the frame
                vector, clipped = vector * inside, True
            arrow.set_offsets(point)
            arrow.set_UVC(vector[0], vector[1])
        values = ", ".join(f"{name[:-2]} {columns[name[:-2]][k]:.2f}" for name in internal[:3])
        failing = status.startswith("FAILED") and k == len(time) - 1
        label.set_text(
            f"t = {time[k]:.3f} s{'  <- the run fails here' if failing else ''}\n"
            f"{values}\n"
            f"arrows: grasp forces on the object, 1 N = {scale * 1e3:.3g} mm"
            + ("; longer ones clipped" if clipped else "")
        )
        return [*lines, body, trace, label, *arrows]

    animation = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.partial.gif")
    try:
        animation.save(partial, writer=PillowWriter(fps=fps))
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return len(frames)


def _inside_factor(point: np.ndarray, vector: np.ndarray, low, high) -> float:
    """The largest f in [0, 1] with point + f vector inside the box [low, high] (2,) or
    (3,), m."""
    factor = 1.0
    for axis in range(len(point)):
        end = point[axis] + vector[axis]
        if end > high[axis] and vector[axis] > 0:
            factor = min(factor, (high[axis] - point[axis]) / vector[axis])
        elif end < low[axis] and vector[axis] < 0:
            factor = min(factor, (low[axis] - point[axis]) / vector[axis])
    return max(0.0, factor)


def run_status(run_dir: Path) -> str:
    """The line a GIF of an unsuccessful run carries in its title (from ``metrics.json``):
    "FAILED at t = ... s (criterion)", "out of tolerance (criterion)", "interrupted";
    "" for a success or a run folder without a readable status.

    Parameters
    ----------
    run_dir : Path
        A run folder.

    Returns
    -------
    str
    """
    try:
        metrics = json.loads((Path(run_dir) / "metrics.json").read_text())
        status, failure = metrics["status"], metrics.get("failure") or {}
    except (OSError, KeyError, ValueError, TypeError, AttributeError):
        return ""
    criterion = failure.get("criterion", "") if isinstance(failure, dict) else ""
    when = failure.get("time_s") if isinstance(failure, dict) else None
    if status == "failed":
        at = f" at t = {when:.4g} s" if isinstance(when, (int, float)) else ""
        return f"FAILED{at}" + (f" ({criterion})" if criterion else "")
    if status == "out_of_tolerance":
        return "out of tolerance" + (f" ({criterion})" if criterion else "")
    return "interrupted (Ctrl-C)" if status == "interrupted" else ""
