"""``python -m closedchain.interfaces.mass_remedies --out DIR``: the paper's law against
integral action and mass adaptation on the reproduction's mass runs (issue 11, part 1).

Writes ``remedies.md`` (the table), ``remedies.json`` (its rows, SI units) and
``mass_estimates.png`` (the estimate against time on each path, per plant mass);
``--planar``: the same for the box and three-finger scenarios with mass and/or inertia errors
(also ``inertial_estimates.png``: the inertial law's mass and inertia estimates over true
values against time). ``--out`` is checked, locked and written all-or-nothing as by every command.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..analysis.mass_remedies import MassRemedies, run_mass_remedies
from ..errors import ClosedChainError
from .output import check_jobs, check_output, output_lock, staged_output, write_json

__all__ = ["inertial_estimate_figure", "main", "mass_estimate_figure", "render_planar", "render_remedies"]


def _mm(value) -> str:
    return "-" if value is None else f"{1e3 * value:.3g}"


def _n(value) -> str:
    return "-" if value is None else f"{value:.3g}"


def render_remedies(remedies: MassRemedies) -> str:
    """The table of :meth:`MassRemedies.rows` as markdown: per path, plant mass and law,
    the max tracking error after 0.5 s and after 1 s (mm; the line's last sample), the max
    internal-force error after 0.1 s (N) and its ratio to the ``exact`` law's, the peak
    torque over the limit after 0.3 s and the time at the limit (all / after 0.3 s), the
    torque the path needs after 0.1 s (the ``unlimited`` law's, N m), the final mass
    estimate (kg) and the status.

    Parameters
    ----------
    remedies : MassRemedies
        The runs of :func:`~closedchain.analysis.mass_remedies.remedy_plan`.

    Returns
    -------
    str
        Markdown, ending with a newline.
    """
    rows = remedies.rows()
    exact = {
        (r["path"], r["plant_mass_kg"]): r["force_error_max_after_0.1s_N"]
        for r in rows
        if r["law"] == "exact"
    }
    needed = {
        (r["path"], r["plant_mass_kg"]): r["peak_torque_after_0.1s_Nm"]
        for r in rows
        if r["law"] == "unlimited"
    }
    lines = [
        "# The paper's law, integral action and mass adaptation under a wrong load mass",
        "",
        "Nominal (controller) mass 10 kg, 150 N m limit, reduced plant, 1 ms. "
        "`needed`: the largest torque after 0.1 s of the paper's law told the true mass "
        "without a limit (what the path itself asks).",
        "",
        "| path | plant mass kg | law | max err after 0.5 s mm | after 1 s mm "
        "| force err after 0.1 s N | / exact | peak torque / limit after 0.3 s "
        "| time at limit s (after 0.3 s) | needed N m | final estimate kg | status |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["path"], r["plant_mass_kg"])):
        if r["law"] == "unlimited":
            continue
        key = (r["path"], r["plant_mass_kg"])
        force, reference = r["force_error_max_after_0.1s_N"], exact.get(key)
        ratio = "-" if force is None or not reference else f"{force / reference:.3g}"
        status = r["status"] + (f" ({r['criterion']})" if r["criterion"] else "")
        lines.append(
            f"| {r['path']} | {r['plant_mass_kg']:g} | {r['law']} | "
            f"{_mm(r['tracking_max_after_0.5s_m'])} | "
            f"{_mm(r['tracking_max_after_1s_m'])} | {_n(force)} | {ratio} | "
            f"{_n(r['peak_torque_over_limit_after_0.3s'])} | "
            f"{r['time_at_limit_s']:.3f} ({r['time_at_limit_after_0.3s_s']:.3f}) | "
            f"{_n(needed.get(key))} | "
            f"{_n(r['final_mass_estimate_kg'])} | {status} |"
        )
    return "\n".join(lines) + "\n"


def _relative(estimate, truth) -> str:
    return "-" if estimate is None else f"{100.0 * (estimate / truth - 1.0):+.2g} %"


def render_planar(remedies: MassRemedies) -> str:
    """The planar runs (``--planar``) as markdown: per scenario, error and law, the max
    tracking error after 1 s (mm), max angle error after 0.5 s (rad), max internal-force
    error after 0.1 s (N) and its ratio to the exact-model run's, the final mass and
    inertia estimates (relative to the plant's) and status.

    Parameters
    ----------
    remedies : MassRemedies
        The runs of :func:`~closedchain.analysis.mass_remedies.planar_plan`.

    Returns
    -------
    str
        Markdown, ending with a newline.
    """
    rows = remedies.rows()
    exact = {(r["path"], r["error"]): r["force_error_max_after_0.1s_N"] for r in rows if r["law"] == "exact"}
    lines = [
        "# Integral action, mass and inertia adaptation on the planar scenarios",
        "",
        "The plant's object mass and/or inertia off by the factor; the controller keeps the file's.",
        "",
        "| scenario | error | law | max err after 1 s mm | angle err after 0.5 s rad | "
        "force err after 0.1 s N | / exact | mass estimate | inertia estimate | status |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        force, reference = r["force_error_max_after_0.1s_N"], exact.get((r["path"], r["error"]))
        ratio = "-" if force is None or not reference else f"{force / reference:.3g}"
        lines.append(
            f"| {r['path']} | {r['error']} | {r['law']} | "
            f"{_mm(r['tracking_max_after_1s_m'])} | "
            f"{_n(r['angle_max_after_0.5s_rad'])} | {_n(force)} | {ratio} | "
            f"{_relative(r['final_mass_estimate_kg'], r['plant_mass_kg'])} | "
            f"{_relative(r['final_inertia_estimate_kg_m2'], r['plant_inertia_kg_m2'])}"
            f" | {r['status']} |"
        )
    return "\n".join(lines) + "\n"


def inertial_estimate_figure(remedies: MassRemedies, target: Path) -> None:
    """The inertial law's estimates over the plant's values (mass, inertia) against time
    (s): one row per scenario, one line per error, 1 dashed.

    Parameters
    ----------
    remedies : MassRemedies
        The planar runs (their ``inertial`` law's memories).
    target : Path
        The image file written (PNG, 100 dpi).
    """
    scenarios = sorted({key[0] for key in remedies.keys.values()})
    fig = Figure(figsize=(10.0, 3.2 * len(scenarios)))
    for k, scenario in enumerate(scenarios):
        axes = [fig.add_subplot(len(scenarios), 2, 2 * k + j + 1) for j in range(2)]
        for name, (path, error, law) in remedies.keys.items():
            if path != scenario or law != "inertial":
                continue
            run = remedies.runs[name]
            obj, memory = run.scenario.mechanism.object, run.result.controller_memory
            for ax, values, truth in (
                (axes[0], [m.mass for m in memory], obj.mass),
                (axes[1], [m.inertia for m in memory], obj.inertia),  # type: ignore[union-attr]
            ):
                ax.plot(run.result.time, np.asarray(values) / truth, label=error)
        for ax, what in zip(axes, ("mass", "inertia")):
            ax.axhline(1.0, color="k", linestyle="--", linewidth=0.8)
            ax.set(title=f"{scenario}: {what} estimate / plant's", xlabel="t (s)", ylabel="estimate / true")
            ax.set_xscale("symlog", linthresh=0.01)
            ax.set_xlim(left=0.0)
            ax.legend(fontsize="x-small")
    fig.tight_layout()
    fig.savefig(target, dpi=100)


def mass_estimate_figure(remedies: MassRemedies, target: Path) -> None:
    """The adaptive runs' mass estimate (kg) against time (s), one panel per path, with
    each plant's true mass dashed.

    Parameters
    ----------
    remedies : MassRemedies
        The runs (their ``adaptive`` law's memories).
    target : Path
        The image file written (PNG, 100 dpi).
    """
    paths = sorted({key[0] for key in remedies.keys.values()})
    fig = Figure(figsize=(5.0 * len(paths), 3.6))
    for k, path in enumerate(paths):
        ax = fig.add_subplot(1, len(paths), k + 1)
        for name, (run_path, error, law) in remedies.keys.items():
            if run_path != path or law != "adaptive":
                continue
            run = remedies.runs[name]
            mass = float(run.scenario.mechanism.object.mass)
            label = error if isinstance(error, str) else f"plant {mass:g} kg"
            (line,) = ax.plot(
                run.result.time,
                [m.mass for m in run.result.controller_memory],
                label=f"{label} ({run.result.status})",
            )
            ax.axhline(mass, color=line.get_color(), linestyle="--", linewidth=0.8)
        ax.set(title=f"{path}: mass estimate", xlabel="t (s)", ylabel="estimate (kg)")
        ax.legend(fontsize="x-small")
    fig.tight_layout()
    fig.savefig(target, dpi=100)


def main(argv=None) -> int:
    """The command (module docstring): run the remedies and write the table, rows and
    figures to ``--out``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``): ``--out DIR`` (required), ``--force``,
        ``--jobs N``, ``--planar``.

    Returns
    -------
    int
        Exit status: 0, or 2 on bad input (the error on stderr, nothing written).
    """
    parser = argparse.ArgumentParser(
        prog="python -m closedchain.interfaces.mass_remedies", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes")
    parser.add_argument(
        "--planar",
        action="store_true",
        help="the box and three-finger scenarios with mass and inertia errors",
    )
    args = parser.parse_args(argv)
    try:
        check_jobs(args)
        check_output(args.out, force=args.force)
        start = time.perf_counter()
        with output_lock(args.out):
            remedies = run_mass_remedies(workers=args.jobs, planar=args.planar)
            render = render_planar if args.planar else render_remedies
            with staged_output(args.out, force=args.force) as folder:
                (Path(folder) / "remedies.md").write_text(render(remedies), encoding="utf-8")
                write_json(Path(folder) / "remedies.json", remedies.rows())
                mass_estimate_figure(remedies, Path(folder) / "mass_estimates.png")
                if args.planar:
                    inertial_estimate_figure(remedies, Path(folder) / "inertial_estimates.png")
    except ClosedChainError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}/remedies.md ({len(remedies.runs)} runs) in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
