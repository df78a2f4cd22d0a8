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

from .._checks import is_real
from ..errors import ParameterError
from ._draw3d import ArrowKind, scene_3d
from .animate import MAX_FPS
from ._frames3d import _Frames

# the figure's constants, re-exported (viewer3d imports TRIAD_SHARE and _shortened from here)
from ._frames3d import DPI as DPI
from ._frames3d import FIGURE_SIZE as FIGURE_SIZE
from ._frames3d import TRIAD_COLORS as TRIAD_COLORS
from ._frames3d import TRIAD_SHARE as TRIAD_SHARE
from ._frames3d import _shortened as _shortened

__all__ = ["ArrowKind", "animate_3d", "frame_figure_3d", "frame_samples"]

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
