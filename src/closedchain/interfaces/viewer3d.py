"""An interactive, local web view of a 3-D run (viser; the optional extra ``viewer``).

:func:`view_3d` serves the scene of :mod:`._draw3d` - the same numbers the GIF draws
(:mod:`.animate3d`) - at ``http://host:port``: each arm as the segments between its frames
with a small triad at each frame, the object's box, each grasp's force on the object as an
arrow from its grasp point (the scale is stated in the panel), the desired path (grey) and
the centre of mass's path (red), and a time slider with a play checkbox. Without viser
installed it raises one line naming ``pip install 'closedchain[viewer]'``.
:func:`viewer_items` is the data one slider position shows (numpy only: tested without
viser).
"""

from __future__ import annotations

import time as _time
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from .._checks import positive_integer
from ..errors import MissingDependencyError, ParameterError
from ._draw3d import ArrowKind, Scene3D, arrow_scale, scene_3d
from .animate import ARROW_SHARE
from .animate3d import TRIAD_SHARE, VIEW, _shortened

__all__ = ["Viewer3D", "ViewerItems", "view_3d", "viewer_items"]

#: At most this many slider positions (rows are drawn evenly spaced across the run).
MAX_POSITIONS = 1000
INSTALL = "pip install 'closedchain[viewer]'"
_COLOURS = ((31, 119, 180), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75))


class ViewerItems(NamedTuple):
    """What one slider position shows (m, world frame).

    Attributes
    ----------
    segments : tuple of ndarray
        Per arm, shape (n_arm + 1, 2, 3): consecutive frames' origins, m.
    frame_positions : ndarray, shape (n_q + 2 n_arms, 3)
        Every arm's frames' origins (n_arm + 2 per arm), m.
    frame_wxyz : ndarray, shape (n_q + 2 n_arms, 4)
        Their rotations as quaternions (w, x, y, z: viser's order).
    box_position : ndarray, shape (3,)
        m.
    box_wxyz : ndarray, shape (4,)
    arrows : ndarray, shape (g, 2, 3)
        Tail and head of each grasp's arrow, m (already scaled and shortened to 0.3 of
        the scene).
    time : float
        s.
    """

    segments: tuple
    frame_positions: np.ndarray
    frame_wxyz: np.ndarray
    box_position: np.ndarray
    box_wxyz: np.ndarray
    arrows: np.ndarray
    time: float


class Viewer3D(NamedTuple):
    """A served run.

    Attributes
    ----------
    server : viser.ViserServer
    slider : viser.GuiSliderHandle
        The time slider (s; setting its ``value`` moves the scene).
    play : viser.GuiCheckboxHandle
        The play checkbox.
    """

    server: object
    slider: object
    play: object


def _wxyz(rotations) -> np.ndarray:
    """Quaternions (..., 4) in viser's (w, x, y, z) order of rotations (..., 3, 3)."""
    rotations = np.asarray(rotations, dtype=float)
    xyzw = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat()
    return np.roll(xyzw, 1, axis=-1).reshape(*rotations.shape[:-2], 4)


def viewer_items(scene: Scene3D, index: int, *, scale: float, longest: float) -> ViewerItems:
    """The items of the drawn sample ``index`` of ``scene``: arrows ``scale`` m per N,
    shortened to ``longest`` m.

    Parameters
    ----------
    scene : Scene3D
        :func:`~._draw3d.scene_3d` of a run.
    index : int
        A drawn sample (0 to s - 1).
    scale : float
        m per N.
    longest : float
        m.

    Returns
    -------
    ViewerItems
    """
    segments = tuple(np.stack([p[index][:-1], p[index][1:]], axis=1) for p in scene.frame_positions)
    positions = np.concatenate([p[index] for p in scene.frame_positions])
    rotations = np.concatenate([r[index] for r in scene.frame_rotations])
    tails = scene.grasp_points[index]
    heads = tails + _shortened(scene.arrows[index] * scale, longest)
    return ViewerItems(
        segments,
        positions,
        _wxyz(rotations),
        scene.box_centre[index].copy(),
        _wxyz(scene.box_rotation[index]),
        np.stack([tails, heads], axis=1),
        float(scene.time[index]),
    )


def _import_viser():
    try:
        import viser
    except ImportError:
        raise MissingDependencyError(
            f"the interactive viewer needs viser, which is not installed: {INSTALL}"
        ) from None
    return viser


def view_3d(
    result,
    mechanism,
    *,
    port: int = 8080,
    host: str = "127.0.0.1",
    object_size=None,
    arrows: ArrowKind = ArrowKind.FORCE,
    status: str = "",
    block: bool = True,
):
    """Serve the run ``result`` (a SimulationResult3D of ``mechanism``) at
    ``http://host:port`` with a time slider; ``block`` (default) serves until Ctrl-C, else
    returns at once; either way a :class:`Viewer3D` (``.server.stop()`` ends it).

    Parameters
    ----------
    result : SimulationResult3D
    mechanism : Mechanism3D
    port : int
        1 to 65535.
    host : str
    object_size, arrows, status
        As :func:`~closedchain.interfaces.animate3d.animate_3d` (box size m, the arrows'
        kind, a one-line status).
    block : bool
        Serve until Ctrl-C.

    Returns
    -------
    Viewer3D

    Raises
    ------
    ParameterError
        A bad port or status (one line).
    MissingDependencyError
        viser is not installed (``pip install 'closedchain[viewer]'``).
    """
    viser = _import_viser()
    port = positive_integer(port, "port")
    if port > 65535:
        raise ParameterError(f"port = {port}: expected 1 to 65535")
    if not isinstance(status, str) or "\n" in status:
        raise ParameterError(f"status = {status!r}: expected one line of text")
    rows = len(np.atleast_1d(getattr(result, "time", [])))
    samples = np.unique(
        np.linspace(0, max(rows - 1, 0), min(max(rows, 1), MAX_POSITIONS)).round().astype(int)
    )
    scene = scene_3d(result, mechanism, samples=samples, object_size=object_size, arrows=arrows)
    low, high = scene.bounds()
    span = float(np.max(high - low)) or 1.0
    scale, phrase = arrow_scale(scene, span)
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.scene.set_up_direction("+z")
    centre = (low + high) / 2
    elevation, azimuth = np.radians(VIEW)  # the GIF's default view
    server.initial_camera.look_at = tuple(centre)
    server.initial_camera.position = tuple(
        centre
        + 1.8
        * span
        * np.array(
            [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
        )
    )
    server.scene.add_grid(
        "/floor",
        2 * span,
        2 * span,
        cell_size=0.1,
        section_size=0.5,
        position=(centre[0], centre[1], min(low[2], 0.0)),
    )
    show = _build(server, scene, mechanism, scale=scale, span=span)
    what = "force on the object" if scene.arrow_kind is ArrowKind.FORCE else "internal force"
    server.gui.add_markdown(
        f"**{status or 'completed'}**  \narrows: {what} from the grasp point, {phrase}  \n{scene.box_source}"
    )
    times = scene.time
    step = float(np.min(np.diff(times))) if len(times) > 1 else 1.0
    slider = server.gui.add_slider(
        "time (s)",
        min=float(times[0]),
        max=float(max(times[-1], times[0] + step)),
        step=step,
        initial_value=float(times[0]),
    )
    play = server.gui.add_checkbox("play", initial_value=False)

    def nearest() -> int:
        return int(np.clip(np.searchsorted(times, slider.value - 0.5 * step), 0, len(times) - 1))

    slider.on_update(lambda _: show(nearest()))
    show(0)
    viewer = Viewer3D(server, slider, play)
    if not block:
        return viewer
    try:
        while True:
            _time.sleep(0.05)
            if play.value:  # the slider's callback moves the scene
                slider.value = float(times[(nearest() + 1) % len(times)])
    except KeyboardInterrupt:
        server.stop()
    return viewer


def _build(server, scene: Scene3D, mechanism, *, scale: float, span: float):
    """Add the scene's nodes; returns show(index), which moves them to a drawn sample."""
    add = server.scene
    add.add_line_segments(
        "/path/desired",
        np.stack([scene.path_desired[:-1], scene.path_desired[1:]], axis=1),
        (128, 128, 128),
        thickness=0.003,
    )
    add.add_line_segments(
        "/path/com", np.stack([scene.path[:-1], scene.path[1:]], axis=1), (214, 39, 40), thickness=0.003
    )
    first = viewer_items(scene, 0, scale=scale, longest=ARROW_SHARE * span)
    arms = [
        add.add_line_segments(
            f"/arms/{arm.name}", first.segments[i], _COLOURS[i % len(_COLOURS)], thickness=0.012
        )
        for i, arm in enumerate(mechanism.arms)
    ]
    length = TRIAD_SHARE * span
    frames = add.add_batched_axes(
        "/arms/frames", first.frame_wxyz, first.frame_positions, axes_length=length, axes_radius=0.06 * length
    )
    box = add.add_box("/object/box", (160, 160, 160), tuple(scene.box_size), opacity=0.5)
    colours = np.array([_COLOURS[i % len(_COLOURS)] for i in range(len(mechanism.grasps))], dtype=np.uint8)
    arrows = add.add_arrows(
        "/object/arrows", first.arrows, colours, shaft_radius=0.004, head_radius=0.012, head_length=0.03
    )

    def show(index: int) -> None:
        items = viewer_items(scene, index, scale=scale, longest=ARROW_SHARE * span)
        for handle, segments in zip(arms, items.segments):
            handle.points = segments
        frames.batched_positions, frames.batched_wxyzs = items.frame_positions, items.frame_wxyz
        box.position, box.wxyz = items.box_position, items.box_wxyz
        arrows.points = items.arrows

    return show
