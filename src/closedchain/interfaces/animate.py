"""``closedchain animate``: a GIF of a run from its ``timeseries.csv``.

Draws both arms (from theta1..theta4 and the link lengths), the object, the
desired path and the forces F1, F2 of the arms on the object. The lengths come
from the run's ``metrics.json`` (``scenario.mechanism``) when it is there, the
paper's 1 m links otherwise. matplotlib with Pillow; no display needed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.figure import Figure

from ..errors import ConfigError
from ..model import FiveBar
from ..simulation import TIMESERIES_COLUMNS

__all__ = ["animate_run", "read_run"]


#: Limits of a GIF: frames per second, and frames in all (~10 MB, a few minutes to draw).
MAX_FPS = 100
MAX_FRAMES = 5000


def read_run(run_dir: Path) -> tuple[dict[str, np.ndarray], FiveBar, str]:
    """(columns by name, mechanism, note) of a run folder; ConfigError for what is missing."""
    run_dir = Path(run_dir)
    csv = run_dir / "timeseries.csv"
    if not csv.is_file():
        raise ConfigError(f"{run_dir}: no timeseries.csv (expected a run folder written by "
                          "closedchain simulate or reproduce)")
    try:
        with csv.open(encoding="utf-8") as handle:
            header = handle.readline().strip().split(",")
    except UnicodeDecodeError:
        raise ConfigError(f"{csv}: not UTF-8 text (expected the CSV closedchain writes)") from None
    missing = [c for c in TIMESERIES_COLUMNS if c not in header]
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
        mechanism = json.loads(metrics.read_text())["scenario"]["mechanism"]
        model = FiveBar(**{k: tuple(v) if isinstance(v, list) else v for k, v in mechanism.items()})
    except (OSError, KeyError, ValueError, TypeError):
        model, note = FiveBar(), "no usable metrics.json: drawn with the paper's 1 m links"
    return columns, model, note


def animate_run(run_dir: Path, out: Path, *, fps: int = 20, speed: float = 0.5) -> int:
    """Write a GIF of the run in ``run_dir`` to ``out``; returns the number of frames.

    speed: simulated seconds per real second (0.5 = half speed).
    """
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ConfigError(f"--out {out}: expected a file name ending in .gif")
    if not (1 <= fps <= MAX_FPS and speed > 0):
        raise ConfigError(f"--fps {fps} / --speed {speed}: expected 1 to {MAX_FPS} frames per "
                          "second and a positive speed")
    columns, model, _ = read_run(run_dir)
    time = columns["t"]
    count = (time[-1] - time[0]) * fps / speed
    if count > MAX_FRAMES:
        raise ConfigError(f"--fps {fps} / --speed {speed:g}: {count:.3g} frames for "
                          f"{time[-1] - time[0]:g} s of run; expected at most {MAX_FRAMES} "
                          "(raise --speed or lower --fps)")
    frame_times = np.arange(time[0], time[-1] + 1e-12, speed / fps)
    frames = np.searchsorted(time, frame_times).clip(0, len(time) - 1)
    theta = np.column_stack([columns[f"theta{i}"] for i in range(1, 5)])
    force_1 = np.column_stack([columns["F1x"], columns["F1y"]])
    force_2 = np.column_stack([columns["F2x"], columns["F2y"]])
    scale = 0.3 / max(1e-9, float(np.percentile(np.linalg.norm(force_1, axis=1), 90)))

    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot()
    ax.plot(columns["x_d"], columns["y_d"], color="0.6", lw=1.0, label="desired path")
    trace, = ax.plot([], [], color="tab:red", lw=1.2, label="object")
    left, = ax.plot([], [], "-o", color="tab:blue", lw=2.5, ms=5)
    right, = ax.plot([], [], "-o", color="tab:green", lw=2.5, ms=5)
    body, = ax.plot([], [], "o", color="black", ms=9)
    arrows = [ax.quiver([0], [0], [0], [0], angles="xy", scale_units="xy", scale=1.0,
                        color=c, width=0.006) for c in ("tab:blue", "tab:green")]
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize="small")
    points = np.concatenate([arm.joint_positions(theta[k, cols]) for k in frames
                             for arm, cols in ((model.left_arm, slice(0, 2)),
                                               (model.right_arm, slice(2, 4)))])
    low, high = points.min(axis=0) - 0.2, points.max(axis=0) + 0.4
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")

    def draw(index):
        k = frames[index]
        for line, arm, q in ((left, model.left_arm, theta[k, 0:2]),
                             (right, model.right_arm, theta[k, 2:4])):
            points = arm.joint_positions(q)
            line.set_data(points[:, 0], points[:, 1])
        p = np.array([columns["x"][k], columns["y"][k]])
        body.set_data([p[0]], [p[1]])
        trace.set_data(columns["x"][: k + 1], columns["y"][: k + 1])
        for arrow, force in zip(arrows, (force_1[k], force_2[k])):
            arrow.set_offsets(p)
            arrow.set_UVC(force[0] * scale, force[1] * scale)
        label.set_text(f"t = {time[k]:.3f} s   F_I = ({columns['FIx'][k]:.2f}, "
                       f"{columns['FIy'][k]:.2f}) N\narrows: F1 (blue), F2 (green)")
        return [left, right, body, trace, label, *arrows]

    animation = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.partial.gif")
    try:
        animation.save(partial, writer=PillowWriter(fps=fps))
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return len(frames)
