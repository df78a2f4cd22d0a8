"""The figure of a 3-D GIF and its per-frame update (private: :mod:`.animate3d` is the API).

:class:`_Frames` lays out one scene (:class:`~._draw3d.Scene3D`): the 3-D axes (arms,
triads, object box, paths, grasp-force arrows, legend) and the panels of the internal
wrench and the tracking error, and redraws only what a frame changes (matplotlib's
blitting, driven by :func:`~.animate3d.animate_3d`). Units: m, N, N m, s.
"""

from __future__ import annotations

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from mpl_toolkits.mplot3d.axes3d import Axes3D

from ._draw3d import BOX_FACES, ArrowKind, Scene3D, arrow_scale, box_corners
from .animate import ARROW_SHARE, _inside_factor
from .drawing import ARM_COLORS

__all__: list[str] = []

#: The GIF's size (inches at 100 dpi: 1000 x 560 pixels) and the triads' length (share of
#: the scene's span).
FIGURE_SIZE = (10.0, 5.6)
DPI = 100
TRIAD_SHARE = 0.035
TRIAD_COLORS = ("tab:red", "tab:green", "tab:blue")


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
        self.ax: Axes3D = self.fig.add_axes((-0.03, 0.14, 0.64, 0.8), projection="3d")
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
        for name, lo, hi in zip("xyz", self.low, self.high):
            getattr(ax, f"set_{name}lim")(lo, hi)
            getattr(ax, f"set_{name}label")(f"{name} (m)", fontsize="small", labelpad=-4)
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
        handles: list[Artist] = [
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
