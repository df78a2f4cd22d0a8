"""Figures of runs and of the reproduction (matplotlib, no display needed).

Uses ``matplotlib.figure.Figure`` directly (no pyplot state). Each ``plot_*``
draws on a given Axes; :func:`paper_figures` writes the files that mirror the
paper's Figs. 4-17 plus an overview per path and the mass-study summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.reproduction import PAPER_MASSES, Reproduction
from ..analysis.scenario import ScenarioRun
from ..analysis.metrics import POSITION_TOLERANCE
from .drawing import arm_points, object_outline

__all__ = ["paper_figures", "plot_errors", "plot_forces", "plot_path", "plot_torques",
           "plot_velocity", "run_overview", "validation_figures"]

DESIRED = dict(color="black", lw=1.4, label="desired")
ACTUAL = dict(color="tab:red", lw=1.4, ls=":", label="actual")


def plot_path(ax, run: ScenarioRun, *, draw_linkage: bool = True) -> None:
    """Desired and actual object paths in the plane, with the linkage at start and end."""
    result = run.result
    ax.plot(result.position_desired[:, 0], result.position_desired[:, 1], **DESIRED)
    ax.plot(result.position[:, 0], result.position[:, 1], **ACTUAL)
    ax.plot(*result.position[0], "o", color="tab:red", ms=4, label="start")
    if draw_linkage:
        model = run.scenario.mechanism
        for index, shade, when in ((0, 0.75, "t = 0"), (-1, 0.45, f"t = {result.time[-1]:g} s")):
            for k, points in enumerate(arm_points(model, result.theta[index])):
                ax.plot(points[:, 0], points[:, 1], "-o", color=str(shade), lw=1.0, ms=3,
                        zorder=0, label=f"linkage at {when}" if k == 0 else None)
            outline = object_outline(model, result.pose[index])
            ax.plot(outline[:, 0], outline[:, 1], "-", color=str(shade), lw=1.6, zorder=0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize="small")


def plot_velocity(ax, run: ScenarioRun, component: int) -> None:
    """Desired and actual object velocity along x (component 0) or y (1)."""
    result = run.result
    ax.plot(result.time, result.velocity_desired[:, component], **DESIRED)
    ax.plot(result.time, result.velocity[:, component], **ACTUAL)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"v{'xy'[component]} (m/s)")
    ax.legend(loc="best", fontsize="small")


def plot_torques(ax, run: ScenarioRun, arm: str | None = None) -> None:
    """Joint torques of one arm (by name; None: every joint), with the limits."""
    result, mechanism = run.result, run.scenario.mechanism
    sl = mechanism.joint_slice(arm) if arm is not None else slice(0, mechanism.joint_count)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
              "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
    for joint in range(sl.start, sl.stop):
        ax.plot(result.time, result.torque[:, joint], color=colors[joint % len(colors)], lw=1.2,
                label=f"tau{joint + 1} ({mechanism.joint_names[joint]})")
    limit = float(np.max(result.torque_limit))
    if limit < 1e6:
        for sign in (1, -1):
            ax.axhline(sign * limit, color="gray", ls="--", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("torque (N m)")
    ax.legend(loc="best", fontsize="small")


def plot_forces(ax, run: ScenarioRun, *, zoom: bool = True) -> None:
    """Internal-force coordinates (the paper's F_Ix, F_Iy) against their set-points; with
    ``zoom`` the axis is cut to the set-points and says so in its label."""
    result = run.result
    colors = ("tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:red", "tab:brown")
    for axis, name in enumerate(result.layout.internal):
        color = colors[axis % len(colors)]
        ax.plot(result.time, result.interaction_force_desired[:, axis], color=color, lw=1.0,
                ls="--", label=f"{name} desired")
        ax.plot(result.time, result.interaction_force[:, axis], color=color, lw=1.2, label=name)
    label = "internal force (N, N m)"
    if zoom and len(result.time):
        desired = result.interaction_force_desired
        span = max(1.0, float(np.ptp(desired)) + 1.0)
        ax.set_ylim(float(desired.min()) - span, float(desired.max()) + span)
        label += " - zoomed to the set-points"
    ax.set_xlabel("t (s)")
    ax.set_ylabel(label)
    ax.legend(loc="best", fontsize="small")


def plot_errors(ax, run: ScenarioRun) -> None:
    """Tracking error |p - p_d| and internal-force error |t - t_d| against time (log)."""
    result = run.result
    ax.semilogy(result.time, np.maximum(result.position_error, 1e-12), color="tab:red",
                label="|p - p_d| (m)")
    ax.semilogy(result.time, np.maximum(result.force_error, 1e-12), color="tab:blue",
                label="|t - t_d| (N)")
    ax.axhline(POSITION_TOLERANCE, color="gray", ls=":", lw=0.8, label="1 mm")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error")
    ax.legend(loc="best", fontsize="small")


def _save(fig: Figure, folder: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=110)
    return name


def _single(folder: Path, name: str, draw, title: str, size=(6.0, 4.0)) -> str:
    fig = Figure(figsize=size)
    ax = fig.add_subplot()
    draw(ax)
    ax.set_title(title, fontsize="medium")
    ax.grid(alpha=0.3)
    return _save(fig, folder, name)


def run_overview(run: ScenarioRun, path: Path, title: str) -> None:
    """One page per run: path, velocities, torques of both arms, forces, tracking error."""
    fig = Figure(figsize=(13, 7.5))
    axes = fig.subplots(2, 3)
    plot_path(axes[0, 0], run)
    plot_velocity(axes[0, 1], run, 0)
    plot_velocity(axes[0, 2], run, 1)
    plot_torques(axes[1, 0], run)
    plot_forces(axes[1, 1], run, zoom=False)
    plot_errors(axes[1, 2], run)
    if not run.result.completed:
        title = f"{title} - FAILED: {run.result.message[:90]}"
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _mass_summary(rep: Reproduction, folder: Path) -> str:
    fig = Figure(figsize=(11, 4))
    left, right = fig.subplots(1, 2)
    for path, marker in (("line", "o"), ("circle", "s")):
        rows = rep.mass_rows(path)
        mass = [r["plant_mass_kg"] for r in rows]
        left.semilogy(mass, [1e3 * r["tracking_max_after_0.5s_m"] for r in rows], marker + "-",
                      label=f"{path}, 150 N m limit")
        left.semilogy(mass, [1e3 * r["unlimited_tracking_max_after_0.5s_m"] for r in rows],
                      marker + "--", label=f"{path}, no limit")
        right.plot(mass, [r["force_error_max_first_0.1s_N"] for r in rows], marker + "-",
                   label=f"{path}, 150 N m limit")
        right.plot(mass, [r["unlimited_force_error_max_N"] for r in rows], marker + "--",
                   label=f"{path}, no limit")
    left.set_ylabel("max |p - p_d| after 0.5 s (mm)")
    right.set_ylabel("max |F_I - F_I,d| for t < 0.1 s (N)")
    for ax in (left, right):
        ax.axvline(10.0, color="gray", lw=0.8, ls=":")
        ax.set_xlabel("plant object mass (kg); controller assumes 10 kg")
        ax.set_xticks(list(PAPER_MASSES))
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Mass-error study")
    return _save(fig, folder, "mass_study.png")


def paper_figures(rep: Reproduction, folder: Path) -> list[tuple[str, str]]:
    """Write the figures mirroring Figs. 4-17 and summaries; returns (file name, caption) pairs."""
    folder = Path(folder)
    figures = []
    numbers = {"line": 4, "circle": 10}
    for path, first in numbers.items():
        run = rep.runs[path]
        label = "straight line" if path == "line" else "circle"
        specs = [
            ("path", lambda ax, r=run: plot_path(ax, r), f"Actual and desired {label}"),
            ("vx", lambda ax, r=run: plot_velocity(ax, r, 0), f"Velocity in x, {label}"),
            ("vy", lambda ax, r=run: plot_velocity(ax, r, 1), f"Velocity in y, {label}"),
            ("torques_left", lambda ax, r=run: plot_torques(ax, r, "left"),
             f"Joint torques of the left arm, {label}"),
            ("torques_right", lambda ax, r=run: plot_torques(ax, r, "right"),
             f"Joint torques of the right arm, {label}"),
            ("forces", lambda ax, r=run: plot_forces(ax, r), f"Interaction forces, {label}"),
        ]
        for offset, (key, draw, caption) in enumerate(specs):
            number = first + offset
            name = _single(folder, f"fig{number:02d}_{path}_{key}.png", draw,
                           f"Fig. {number}: {caption}")
            figures.append((name, f"Fig. {number} (reproduced): {caption}"))
    heavy = rep.runs["circle_mass_20kg"]
    figures.append((_single(folder, "fig16_circle_mass_100pct_path.png",
                            lambda ax: plot_path(ax, heavy),
                            "Fig. 16: circle with 100 % mass error (plant 20 kg)"),
                    "Fig. 16 (reproduced): circle with 100 % error in the load mass"))
    figures.append((_single(folder, "fig17_circle_mass_100pct_forces.png",
                            lambda ax: plot_forces(ax, heavy, zoom=False),
                            "Fig. 17: interaction forces, 100 % mass error"),
                    "Fig. 17 (reproduced): interaction forces with 100 % error in the load mass"))
    figures.append((_mass_summary(rep, folder), "Mass-error study: tracking and force errors"))
    for path in numbers:
        name = f"{path}_overview.png"
        run_overview(rep.runs[path], folder / name, f"Paper's {path}: overview")
        figures.append((name, f"The {path} at a glance"))
    return figures


def validation_figures(validation, folder: Path) -> list[tuple[str, str]]:
    """Overlay of the plants per path and the link-mass study; returns (file name, caption)."""
    folder = Path(folder)
    figures = []
    for path in validation.names:
        fig = Figure(figsize=(13, 4))
        track, force, closure = fig.subplots(1, 3)
        reference = validation.runs[f"{path}_reduced"].result
        for plant in validation.plants:
            result = validation.runs[f"{path}_{plant}"].result
            n = min(len(result.time), len(reference.time))
            track.semilogy(result.time, np.maximum(result.position_error, 1e-12), label=plant)
            for axis, name in enumerate(result.layout.internal[:2]):
                force.plot(result.time, result.interaction_force[:, axis],
                           ls="-" if axis == 0 else "--", label=f"{plant} {name}")
            if plant != "reduced":
                closure.semilogy(result.time[:n], np.maximum(np.linalg.norm(
                    result.position[:n] - reference.position[:n], axis=1), 1e-15),
                    label=f"{plant}: |p - p_reduced|")
                closure.semilogy(result.time, np.maximum(result.closure_error, 1e-15), ls=":",
                                 label=f"{plant}: closure error")
        track.set_ylabel("|p - p_d| (m)")
        force.set_ylabel("internal force (N)")
        closure.set_ylabel("m")
        for ax in (track, force, closure):
            ax.set_xlabel("t (s)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="x-small")
        fig.suptitle(f"{path} on every plant")
        figures.append((_save(fig, folder, f"overlay_{path}.png"),
                        f"{path}: tracking error, internal forces and engine differences"))
    if validation.link_masses:
        rows = validation.link_mass_rows()
        fig = Figure(figsize=(11, 4))
        left, right = fig.subplots(1, 2)
        for path, marker in (("line", "o"), ("circle", "s")):
            mine = [r for r in rows if r["path"] == path]
            mass = [r["link_mass_kg"] for r in mine]
            left.loglog(mass, [r["tracking_rms_after_0.5s_m"] for r in mine], marker + "-",
                        label=path)
            right.loglog(mass, [r["force_error_max_after_0.5s_N"] for r in mine], marker + "-",
                         label=path)
        left.set_ylabel("RMS |p - p_d| after 0.5 s (m)")
        right.set_ylabel("max |F_I - F_I,d| after 0.5 s (N)")
        for ax in (left, right):
            ax.set_xlabel("mass of each link in MuJoCo (kg); the controller assumes 0")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize="small")
        fig.suptitle("How far the massless-link assumption carries")
        figures.append((_save(fig, folder, "link_mass_study.png"),
                        "Tracking and force errors against link mass (MuJoCo)"))
    return figures
