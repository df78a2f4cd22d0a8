"""A GIF of a 3-D run (:class:`~closedchain.simulation.plant3d.SimulationResult3D`).

Left, the scene in 3-D (equal scaling on the three axes, orthographic): each arm as the
segments between its frames (base, every joint after its motion, tip; from the model's
own kinematics, :func:`closedchain.model.urdf.link_frames`) with a small x/y/z triad
(red/green/blue) at each frame; the object as a box (by default the homogeneous box of its
mass and inertia, centred at its centre of mass; or a given size at the object frame's
origin; the legend says which); the desired path (dashed) and the centre of mass's trace;
each grasp's force on the object as an arrow at its grasp point, in its arm's colour, the
scale stated in the legend ("10 N per 0.1 m"); an arrow longer than 0.3 of the scene or
leaving the axes is shortened to fit, and the frame says so. Right, the internal wrench
coordinates against time (tensions in N, moments in N m, desired dashed) and the centre
of mass's tracking error (mm), with a cursor at the frame's time. The title gives the time
and the status; a failed run's title is crimson, the figure framed in crimson, and its
last frame says where it fails. matplotlib (Agg) with Pillow: no display needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from .._checks import is_real
from ..errors import ParameterError
from ._draw3d import BOX_FACES, ArrowKind, Scene3D, arrow_scale, box_corners, scene_3d
from .animate import ARROW_SHARE, MAX_FPS, _inside_factor
from .drawing import ARM_COLORS

__all__ = ["ArrowKind", "animate_3d", "frame_figure_3d", "frame_samples"]

#: The GIF's size (inches at 100 dpi: 1000 x 560 pixels) and the triads' length (share of
#: the scene's span).
FIGURE_SIZE = (10.0, 5.6)
DPI = 100
TRIAD_SHARE = 0.035
TRIAD_COLORS = ("tab:red", "tab:green", "tab:blue")
#: The default view: (elevation, azimuth) degrees (the arms' bases along y, seen from +x).
VIEW = (18.0, -28.0)
#: At most this many frames: the planar GIF's budget (its MAX_FRAMES) scaled to the cost
#: of a 3-D frame, 0.15-0.25 s to draw on a loaded 2-core machine and 0.56 MB (paletted
#: 1000 x 560) held by Pillow until the GIF is written: ~5 minutes and 0.85 GB at the
#: limit, a 75 s GIF at 20 frames per second.
MAX_FRAMES = 1500


def frame_samples(time, *, fps: float, speed: float) -> np.ndarray:
    """The run's row drawn in each GIF frame (at ``speed`` simulated s per real s and
    ``fps`` frames per s): frame j shows the first row at or after t_0 + j speed / fps.
    One-line ParameterError for options out of range or more than MAX_FRAMES frames.

    Parameters
    ----------
    time : array_like, shape (n,)
        The run's sample times, s (increasing).
    fps : float
        Frames per second, 1 to :data:`~.animate.MAX_FPS`.
    speed : float
        Simulated seconds per real second (> 0).

    Returns
    -------
    ndarray of int, shape (n_frames,)
        The row of each frame, n_frames = floor((t_n - t_0) fps / speed) + 1.

    Raises
    ------
    ParameterError
        ``fps`` or ``speed`` not a positive number or out of range, or more than
        :data:`MAX_FRAMES` frames.
    """
    for name, value in (("fps", fps), ("speed", speed)):
        if not is_real(value) or not math.isfinite(value) or value <= 0:
            raise ParameterError(f"{name} = {value!r}: expected a positive number")
    if not 1 <= fps <= MAX_FPS:
        raise ParameterError(f"fps = {fps!r}: expected 1 to {MAX_FPS} frames per second")
    time = np.asarray(time, dtype=float)
    count = (time[-1] - time[0]) * fps / speed
    if count > MAX_FRAMES:
        raise ParameterError(
            f"fps {fps} / speed {speed:g}: {count:.3g} frames for "
            f"{time[-1] - time[0]:g} s of run; expected at most {MAX_FRAMES} "
            "(raise speed or lower fps)"
        )
    frame_times = np.arange(time[0], time[-1] + 1e-12, speed / fps)
    return np.searchsorted(time, frame_times - 1e-12).clip(0, len(time) - 1)


class _Frames:
    """The figure of one scene and the update that draws its drawn sample ``index``."""

    def __init__(self, scene: Scene3D, mechanism, status: str, view):
        self.scene, self.status, self.blitting = scene, status, False
        self.failed = status.upper().startswith("FAILED")
        self.fig = Figure(figsize=FIGURE_SIZE, dpi=DPI)
        names = scene.internal_names
        groups = [
            [i for i, n in enumerate(names) if n.startswith("tension")],
            [i for i, n in enumerate(names) if not n.startswith("tension")],
        ]
        groups = [g for g in groups if g]
        grid = self.fig.add_gridspec(
            len(groups) + 1, 1, left=0.655, right=0.98, top=0.91, bottom=0.08, hspace=0.45
        )
        self.ax = self.fig.add_axes((-0.03, 0.14, 0.64, 0.8), projection="3d")
        low, high = scene.bounds()
        self.span = float(np.max(high - low)) or 1.0
        self.scale, phrase = arrow_scale(scene, self.span)
        tips = scene.grasp_points + _shortened(scene.arrows * self.scale, ARROW_SHARE * self.span)
        low = np.minimum(low, tips.reshape(-1, 3).min(axis=0))  # room for the arrows
        high = np.maximum(high, tips.reshape(-1, 3).max(axis=0))
        centre, half = (low + high) / 2, np.maximum((high - low) / 2, 0.05 * self.span) * 1.05
        self.low, self.high = centre - half, centre + half
        self._scene_axes(mechanism, view, phrase)
        self.cursors = [self._panel(grid[i, 0], group) for i, group in enumerate(groups)]
        self.cursors.append(self._error_panel(grid[len(groups), 0]))
        self.title = self.fig.text(
            0.01, 0.965, "", fontsize="large", va="center", color="crimson" if self.failed else "black"
        )
        if self.failed:
            self.fig.patch.set_edgecolor("crimson")
            self.fig.patch.set_linewidth(6)

    def _scene_axes(self, mechanism, view, phrase):
        ax, scene = self.ax, self.scene
        ax.set_proj_type("ortho")
        ax.computed_zorder = False  # drawn in the order of animated(): arrows on top
        for axis, lo, hi in zip("xyz", self.low, self.high):
            getattr(ax, f"set_{axis}lim")(lo, hi)
            getattr(ax, f"set_{axis}label")(f"{axis} (m)", fontsize="small", labelpad=-4)
        ax.set_box_aspect(self.high - self.low, zoom=1.12)  # equal scaling on x, y, z
        ax.view_init(*view)
        ax.tick_params(labelsize="x-small", pad=-2)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(3))
        ax.plot(*scene.path_desired.T, "--", color="0.45", lw=1.2)
        (self.trace,) = ax.plot([], [], [], color="tab:red", lw=1.5, zorder=2)
        colours = [ARM_COLORS[i % len(ARM_COLORS)] for i in range(len(mechanism.arms))]
        self.arms = [ax.plot([], [], [], "-o", color=c, lw=2.5, ms=3.5, zorder=3)[0] for c in colours]
        self.triads = Line3DCollection([], lw=1.2, zorder=4)
        ax.add_collection3d(self.triads, autolim=False)
        self.box = Poly3DCollection([], facecolor="0.6", edgecolor="0.15", alpha=0.35, lw=0.8, zorder=1)
        ax.add_collection3d(self.box, autolim=False)
        self.quivers = []
        handles = [
            Line2D([], [], color=c, lw=2.5, marker="o", ms=3.5, label=f"arm {a.name}")
            for c, a in zip(colours, mechanism.arms)
        ]
        handles += [
            Line2D([], [], color="0.45", ls="--", label="desired path (com)"),
            Line2D([], [], color="tab:red", label="centre of mass"),
            Patch(facecolor="0.6", edgecolor="0.15", alpha=0.5, label=scene.box_source),
        ]
        what = "force on the object" if scene.arrow_kind is ArrowKind.FORCE else "internal force"
        handles += [
            Line2D([], [], color=c, lw=1.5, marker=">", ms=5, label=f"{what} ({a.name})")
            for c, a in zip(colours, mechanism.arms)
        ]
        self.legend = self.fig.legend(
            handles=handles,
            loc="lower left",
            fontsize="x-small",
            ncol=3,
            title=f"arrows (from the grasp point): {phrase}",
            title_fontsize="small",
            bbox_to_anchor=(0.005, 0.0),
        )
        self.note = ax.text2D(0.02, 0.02, "", transform=ax.transAxes, fontsize="small", color="crimson")

    def _panel(self, cell, group):
        ax = self.fig.add_subplot(cell)
        scene, time = self.scene, self.scene.all_time
        for i in group:
            (line,) = ax.plot(time, scene.internal[:, i], lw=1.3, label=scene.internal_names[i])
            ax.plot(time, scene.internal_desired[:, i], "--", lw=0.9, color=line.get_color())
        tension = scene.internal_names[group[0]].startswith("tension")
        ax.set_ylabel("tension (N)" if tension else "moment (N m)", fontsize="small")
        ax.set_title(
            "internal wrench (dashed: desired)" if tension or len(self.fig.axes) == 2 else "",
            fontsize="small",
        )
        return self._finish(ax)

    def _error_panel(self, cell):
        ax = self.fig.add_subplot(cell)
        scene = self.scene
        error = 1e3 * np.linalg.norm(scene.path - scene.path_desired, axis=1)
        ax.plot(scene.all_time, error, color="tab:red", lw=1.3, label="|com - com_d|")
        ax.set_ylabel("error (mm)", fontsize="small")
        ax.set_xlabel("t (s)", fontsize="small")
        return self._finish(ax)

    def _finish(self, ax):
        ax.tick_params(labelsize="x-small")
        ax.grid(alpha=0.3)
        ax.set_xlim(self.scene.all_time[0], max(self.scene.all_time[-1], self.scene.all_time[0] + 1e-9))
        ax.legend(fontsize="xx-small", ncol=3, loc="best", framealpha=0.7)
        return ax.axvline(self.scene.all_time[0], color="k", lw=0.9)

    def animated(self) -> list:
        """The artists a frame changes, in drawing order (the arrows on top, never hidden
        by the box): everything else is drawn once."""
        return [
            self.trace,
            self.box,
            *self.arms,
            self.triads,
            *self.quivers,
            self.note,
            *self.cursors,
            self.title,
        ]

    def draw(self, index: int):
        scene = self.scene
        k = int(scene.samples[index])
        for line, positions in zip(self.arms, scene.frame_positions):
            line.set_data_3d(*positions[index].T)
        length = TRIAD_SHARE * self.span
        segments, colours = [], []
        for positions, rotations in zip(scene.frame_positions, scene.frame_rotations):
            for p, r in zip(positions[index], rotations[index]):
                for axis in range(3):
                    segments.append([p, p + length * r[:, axis]])
                    colours.append(TRIAD_COLORS[axis])
        self.triads.set_segments(segments)
        self.triads.set_color(colours)
        corners = box_corners(scene.box_centre[index], scene.box_rotation[index], scene.box_size)
        self.box.set_verts([corners[list(face)] for face in BOX_FACES])
        self.trace.set_data_3d(*scene.path[: k + 1].T)
        clipped = self._arrows(index)
        self.note.set_text("arrows shortened to fit" if clipped else "")
        t = scene.all_time[k]
        for cursor in self.cursors:
            cursor.set_xdata([t, t])
        failing = self.failed and k == len(scene.all_time) - 1
        self.title.set_text(
            f"t = {t:.3f} s of {scene.all_time[-1]:.3f} s   "
            f"{self.status or 'completed'}" + ("   <- the run fails here" if failing else "")
        )
        return []

    def _arrows(self, index) -> bool:
        for quiver in self.quivers:
            quiver.remove()
        self.quivers, clipped = [], False
        longest = ARROW_SHARE * self.span
        for i, (point, force) in enumerate(zip(self.scene.grasp_points[index], self.scene.arrows[index])):
            vector = _shortened(force * self.scale, longest)
            clipped |= bool(np.linalg.norm(vector) < np.linalg.norm(force * self.scale))
            inside = _inside_factor(point, vector, self.low, self.high)
            if inside < 1.0:  # the tip stays in the axes
                vector, clipped = vector * inside, True
            if np.linalg.norm(vector) > 1e-12:
                self.quivers.append(
                    self.ax.quiver(
                        *point,
                        *vector,
                        color=ARM_COLORS[i % len(ARM_COLORS)],
                        lw=2.5,
                        arrow_length_ratio=0.3,
                        normalize=False,
                        animated=self.blitting,
                        zorder=5,
                    )
                )
        return clipped


def _shortened(vectors, longest: float) -> np.ndarray:
    """Vectors (..., 3) m longer than ``longest`` m scaled down to that length."""
    norms = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors * np.minimum(1.0, longest / np.maximum(norms, 1e-300))


def _options(status, view):
    if not isinstance(status, str) or "\n" in status:
        raise ParameterError(
            f"status = {status!r}: expected one line of text ('' for a "
            "completed run, e.g. 'FAILED at t = 0.4 s (closure)')"
        )
    view = np.asarray(view)
    if view.shape != (2,) or view.dtype.kind not in "iuf" or not np.all(np.isfinite(view)):
        raise ParameterError(f"view = {view.tolist()!r}: expected (elevation, azimuth) in degrees")
    return status, tuple(float(v) for v in view)


def frame_figure_3d(
    result,
    mechanism,
    *,
    time: float | None = None,
    status: str = "",
    object_size=None,
    arrows: ArrowKind = ArrowKind.FORCE,
    view=VIEW,
) -> Figure:
    """One frame of :func:`animate_3d` as a matplotlib Figure (1000 x 560 px), at the
    first sample at or after ``time`` s (default the last). Options as there.

    Parameters
    ----------
    result : SimulationResult3D
        The run.
    mechanism : Mechanism3D
        Its chain.
    time : float, optional
        s (default the last sample).
    status, object_size, arrows, view
        As :func:`animate_3d`'s.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ParameterError
        A bad time, status, view, object size or arrow kind.
    ShapeError
        A result whose arrays do not fit the mechanism.
    """
    status, view = _options(status, view)
    all_time = np.asarray(getattr(result, "time", []), dtype=float)
    if time is not None and not (is_real(time) and math.isfinite(time)):
        raise ParameterError(f"time = {time!r}: expected a number (s)")
    row = (
        len(all_time) - 1
        if time is None
        else int(
            min(
                np.searchsorted(all_time, time),  # type: ignore[call-overload]
                len(all_time) - 1,
            )
        )
    )
    scene = scene_3d(
        result, mechanism, samples=np.array([max(row, 0)]), object_size=object_size, arrows=arrows
    )
    frames = _Frames(scene, mechanism, status, view)
    frames.draw(0)
    return frames.fig


def animate_3d(
    result,
    mechanism,
    out,
    *,
    fps: float = 20,
    speed: float = 0.5,
    status: str = "",
    object_size=None,
    arrows: ArrowKind = ArrowKind.FORCE,
    view=VIEW,
) -> int:
    """Write a GIF of the 3-D run ``result`` (a SimulationResult3D of ``mechanism``, a
    Mechanism3D) to ``out`` (a ``.gif`` path); returns the number of frames (the module
    doc says what is drawn).

    fps: frames per second (1 to 100); speed: simulated seconds per real second (0.5 =
    half speed; at most MAX_FRAMES = 1500 frames); status: '' for a completed run, or the
    one line of a failed or stopped one ("FAILED at t = 0.4 s (closure)", as
    :func:`~closedchain.interfaces.animate.run_status` writes it), shown in the title;
    object_size: (3,) m edges of the drawn box along the object's axes (default: the box
    of the object's mass and inertia); arrows: :class:`ArrowKind` ("force" or
    "internal"); view: (elevation, azimuth) degrees. Bad input: one ParameterError or
    ShapeError line, and nothing written.

    Parameters
    ----------
    result : SimulationResult3D
        The run.
    mechanism : Mechanism3D
        Its chain.
    out : Path
        The ``.gif`` written (its folder made).
    fps : float
        Frames per second (1 to 100).
    speed : float
        Simulated seconds per real second.
    status : str
        One line shown in the title ('' for a completed run).
    object_size : array_like, shape (3,), optional
        m, the drawn box's edges along the object's axes.
    arrows : ArrowKind
        ``"force"`` or ``"internal"``.
    view : array_like, shape (2,)
        (elevation, azimuth), degrees.

    Returns
    -------
    int
        The number of frames.

    Raises
    ------
    ParameterError
        ``out`` not a .gif, or a bad option (see :func:`frame_samples`).
    ShapeError
        A result whose arrays do not fit the mechanism.
    """
    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ParameterError(f"out = {str(out)!r}: expected a file name ending in .gif")
    status, view = _options(status, view)
    time = np.asarray(getattr(result, "time", []), dtype=float)
    scene = scene_3d(
        result, mechanism, samples=np.array([0]), object_size=object_size, arrows=arrows
    )  # checks before any drawing
    scene = scene_3d(
        result,
        mechanism,
        samples=frame_samples(time, fps=fps, speed=speed),
        object_size=object_size,
        arrows=arrows,
    )
    frames = _Frames(scene, mechanism, status, view)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.name}.partial.gif")
    images = _images(frames)
    try:
        next(images).save(partial, save_all=True, append_images=images, loop=0, duration=round(1000.0 / fps))
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return len(scene.samples)


def _images(frames: _Frames):
    """Each frame as a paletted Pillow image: the figure is drawn once without what
    changes (panels, legend, axes), and each frame restores that background and draws
    only the changing artists on it (matplotlib's blitting; one full draw per frame
    would cost ~1 s, mostly text layout)."""
    from PIL import Image

    canvas = FigureCanvasAgg(frames.fig)
    frames.blitting = True
    frames.draw(0)
    for artist in frames.animated():
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(frames.fig.bbox)
    for index in range(len(frames.scene.samples)):
        canvas.restore_region(background)
        frames.draw(index)
        for artist in frames.animated():
            if hasattr(artist, "do_3d_projection"):
                artist.do_3d_projection()
            frames.fig.draw_artist(artist)
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
        yield image.convert("RGB").convert("P", palette=Image.Palette.ADAPTIVE)
