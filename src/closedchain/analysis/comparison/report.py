"""``comparison.md``: the comparison table, robustness, stability map, and the paper's
claims about the alternatives with measured verdicts."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...control.sampled import force_loop_radius, loop_radii, sampled_outer_loop
from ..reproduction.claims import Claim
from ._claims import (
    PATHS,
    _claim_delay,
    _claim_leader_follower,
    _claim_lqr,
    _claim_minimum_norm,
    _claim_qp,
)
from ._claims import DEGRADES as DEGRADES  # the criteria, re-exported
from ._claims import LARGE_FORCE as LARGE_FORCE
from ._render import _fmt, _limit, _offset_lines
from .extras import extras_lines
from .study import (
    CONTROLLERS,
    DELAYS,
    FORCE_LIMIT,
    NO_MASS_SWEEP,
    PERIODS,
    TIMING_ONLY,
    TRACKING_LIMIT,
    Comparison,
    paths,
)

__all__ = [
    "comparison_claims",
    "force_gains",
    "force_loop_stable",
    "force_loops_stable",
    "predicted_map",
    "render_comparison",
    "sampled_design_summary",
]


def force_loop_stable(gain: float, period: float, delay: float) -> bool:
    """Whether one force channel of gain k_F (1/s), sampled every ``period`` s and delayed
    ``delay`` s, is stable: :func:`~closedchain.control.sampled.force_loop_radius` below 1
    (without delay: k_F h < 2).

    Parameters
    ----------
    gain : float
        k_F, 1/s.
    period, delay : float
        s.

    Returns
    -------
    bool
    """
    return force_loop_radius(gain, period, delay) < 1.0


def force_gains(path: str = "circle") -> tuple[float, ...]:
    """k_F (1/s) of each internal-force channel of the paper's controller on ``path``.

    Parameters
    ----------
    path : str
        A key of :func:`~.study.paths`.

    Returns
    -------
    tuple of float, shape (n_int,)
        1/s.
    """
    scenario = paths()[path]
    count = scenario.mechanism.internal_count
    gain = scenario.outer_loop.force_gain
    return tuple(float(k) for k in np.broadcast_to(np.asarray(gain, dtype=float), (count,)))


def force_loops_stable(gains, period: float, delay: float) -> bool:
    """Whether every force channel (one gain each, :func:`force_loop_stable`) is stable:
    after the linearization the channels are decoupled, so the map is their intersection.

    Parameters
    ----------
    gains : sequence of float
        k_F per channel, 1/s (:func:`force_gains`).
    period, delay : float
        s.

    Returns
    -------
    bool
    """
    return all(force_loop_stable(k, period, delay) for k in dict.fromkeys(gains))


def predicted_map(name: str, periods, delays) -> np.ndarray:
    """stable[period, delay] that the sampled, delayed channel models predict for the
    circle's ``paper``, ``sampled`` or ``sampled_force`` controller: every force and motion
    loop's spectral radius below 1 (:func:`~closedchain.control.sampled.loop_radii`).

    Parameters
    ----------
    name : str
        "paper", "sampled" or "sampled_force".
    periods, delays : sequence of float
        The map's control periods and input delays, s.

    Returns
    -------
    ndarray, shape (n_periods, n_delays)
        bool.
    """
    loop = paths()["circle"].outer_loop
    grid = np.zeros((len(periods), len(delays)), bool)
    for i, p in enumerate(periods):
        for j, d in enumerate(delays):
            designed = sampled_outer_loop(loop, p, d) if name != "paper" else loop
            if name == "sampled_force":
                designed = dataclasses.replace(loop, force_gain=designed.force_gain)
            grid[i, j] = max(loop_radii(designed, p, d)) < 1.0
    return grid


def sampled_design_summary(comparison: Comparison) -> dict | None:
    """The sampled-data design against the paper's law on the circle's map (None where the
    comparison has no ``sampled`` runs): stable cells by the map's criterion, completed
    runs, the cells each model predicts, and the nominal force errors.

    Parameters
    ----------
    comparison : Comparison

    Returns
    -------
    dict or None
        Cell counts, ``unstable_cells_ms`` ((period, delay) pairs, ms) and
        ``nominal_force_error_N`` (N, by controller); JSON-ready.

    Raises
    ------
    MissingRunError
        The ``paper`` or ``sampled`` nominal circle run is not in ``comparison``.
    """
    if "sampled" not in comparison.controllers:
        return None
    periods, delays, grid = comparison.stability("sampled")
    _, _, paper = comparison.stability("paper")
    completed = []
    for p in periods:
        for d in delays:
            try:
                status = comparison.find("sampled", "circle", control_period=p, input_delay=d).metrics[
                    "status"
                ]
            except KeyError:  # a cell not run: not completed
                continue
            completed.append(status in ("success", "out_of_tolerance"))
    force_only = np.array(
        [[force_loops_stable(force_gains("circle"), p, d) for d in delays] for p in periods]
    )
    nominal = {
        name: comparison.find(name, "circle").metrics["force_error_max_after_0.1s_N"]
        for name in ("paper", "sampled")
    }
    summary = {}
    if "sampled_force" in comparison.controllers:
        _, _, force_design = comparison.stability("sampled_force")
        summary = {
            "sampled_force_stable": int(force_design.sum()),
            "sampled_force_agrees": int(
                np.sum(predicted_map("sampled_force", periods, delays) == force_design)
            ),
        }
    return {
        **summary,
        "cells": int(grid.size),
        "sampled_stable": int(grid.sum()),
        "paper_stable": int(paper.sum()),
        "sampled_completed": int(sum(completed)),
        "sampled_predicted": int(predicted_map("sampled", periods, delays).sum()),
        "paper_agrees_force_and_motion": int(np.sum(predicted_map("paper", periods, delays) == paper)),
        "paper_agrees_force_only": int(np.sum(force_only == paper)),
        "unstable_cells_ms": [
            [1e3 * p, 1e3 * d] for i, p in enumerate(periods) for j, d in enumerate(delays) if not grid[i, j]
        ],
        "nominal_force_error_N": nominal,
    }


def comparison_claims(comparison: Comparison) -> list[Claim]:
    """The paper's claims about the alternatives (Sections I.B, III, V), measured.

    A claim whose runs are not all in ``comparison`` is skipped.

    Parameters
    ----------
    comparison : Comparison

    Returns
    -------
    list of Claim
        A-1 to A-5, each with its measured numbers and verdict.
    """
    claims = []
    for evaluate in (_claim_minimum_norm, _claim_leader_follower, _claim_qp, _claim_lqr, _claim_delay):
        try:
            claims.append(evaluate(comparison))
        except KeyError:
            continue
    return claims


def render_comparison(
    comparison: Comparison, claims: list[Claim], *, figures: list[tuple[str, str]], elapsed_s: float
) -> str:
    """The whole ``comparison.md``.

    Parameters
    ----------
    comparison : Comparison
    claims : list of Claim
        :func:`comparison_claims`.
    figures : list of tuple of str
        (file name, caption) of each figure, in order.
    elapsed_s : float
        The study's wall time, s (in the header).

    Returns
    -------
    str
        Markdown (lengths mm, um; forces N; torques N m; times s, us).
    """
    base = paths()["circle"]
    lines = [
        "# The paper's controller against the alternatives",
        "",
        f"Made by `closedchain compare` in {elapsed_s:.0f} s: {len(comparison.results)} "
        "runs on the reduced plant and, nominal only, on MuJoCo "
        f"({_limit(base.torque_limit)} N m limit, 1 ms control period unless stated), "
        "the same reference trajectories and "
        f"internal-force set-point ({', '.join(f'{v:g}' for v in base.force_setpoint)}) "
        "for every controller.",
        "",
        "## Nominal conditions",
        "",
        "| controller | path | max err after 0.5 s mm | RMS err after 0.5 s mm | RMS F_I err "
        "after 0.1 s N | max F_I err after 0.1 s N | peak torque N m | time at limit s | "
        "int tau^2 dt N^2 m^2 s | step time us |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in comparison.controllers:
        for path in PATHS:
            try:
                m = comparison.find(name, path).metrics
            except KeyError:
                continue
            lines.append(
                f"| {name} | {path} | {_fmt(m['tracking_max_after_0.5s_m'], 1e3)} | "
                f"{_fmt(m['tracking_rms_after_0.5s_m'], 1e3)} | {_fmt(m['force_rms_after_0.1s_N'])} | "
                f"{_fmt(m['force_error_max_after_0.1s_N'])} | {_fmt(m['peak_torque_max_Nm'])} | "
                f"{_fmt(m['time_at_limit_s'])} | {_fmt(m['torque_squared_integral_N2m2s'])} | "
                f"{_fmt(m['step_time_median_s'], 1e6)} |"
            )
    engine_rows = [r for r in comparison.results if r.case.plant != "reduced"]
    if engine_rows:
        lines += [
            "",
            "The same on MuJoCo (1e-3 kg links; F_I from the engine's constraint force):",
            "",
            "| controller | path | max err after 0.5 s mm | RMS F_I err after 0.1 s N | "
            "max F_I err after 0.1 s N | max closure error um |",
            "|---|---|---|---|---|---|",
        ]
        for r in engine_rows:
            m = r.metrics
            lines.append(
                f"| {r.case.controller} | {r.case.path} | "
                f"{_fmt(m['tracking_max_after_0.5s_m'], 1e3)} | {_fmt(m['force_rms_after_0.1s_N'])} | "
                f"{_fmt(m['force_error_max_after_0.1s_N'])} | "
                f"{_fmt(m['max_closure_error_m'], 1e6)} |"
            )
    lines += ["", "Controllers:", ""]
    lines += [f"- `{name}`: {CONTROLLERS[name]}" for name in comparison.controllers]
    lines += [
        "",
        "The laws, their gains and how they were matched to the paper's bandwidth are "
        "documented in `closedchain.control.baselines`.",
    ]
    lines += [
        "",
        "## Stability map (circle): control period x input delay",
        "",
        f"Stable = the run completes, tracking error after 0.5 s < {100 * TRACKING_LIMIT:g} cm "
        f"and force error after 0.5 s less than {FORCE_LIMIT:g} N above the same "
        "controller's in nominal conditions (for the laws that hold F_I,d: force error "
        f"< {FORCE_LIMIT:g} N).",
        "",
        "| controller | largest stable period (no delay) ms | largest stable delay (1 ms) ms |"
        " map (rows: periods ms; columns: delays ms; S stable, . not, - not run) |",
        "|---|---|---|---|",
    ]
    for name in comparison.controllers:
        periods, delays, grid = comparison.stability(name)
        ran = comparison.ran(name)
        period, delay = comparison.largest_stable(name)
        cells = "<br>".join(
            f"{1e3 * p:g}: "
            + " ".join(("S" if ok else ".") if done else "-" for ok, done in zip(row, done_row))
            for p, row, done_row in zip(periods, grid, ran)
        )
        lines.append(
            f"| {name} | {_fmt(period, 1e3)} | {_fmt(delay, 1e3)} | delays "
            f"{' '.join(f'{1e3 * d:g}' for d in delays)}<br>{cells} |"
        )
    design = sampled_design_summary(comparison)
    if design is not None:
        lines += [
            "",
            f"The sampled-data design (`sampled`: the paper's law, its gains "
            "re-designed for the period and the delay, `closedchain.control.sampled`) "
            f"is stable in {design['sampled_stable']} of {design['cells']} cells "
            f"(the paper's law: {design['paper_stable']}); "
            f"{design['sampled_completed']} of its runs complete, and the channel "
            f"models predict {design['sampled_predicted']} stable. Cells it misses "
            "(period, delay ms): "
            f"{', '.join(f'({p:g}, {d:g})' for p, d in design['unstable_cells_ms']) or 'none'}. "
            "The paper's measured map agrees with the force and motion loops' prediction "
            f"in {design['paper_agrees_force_and_motion']} cells (force loop alone: "
            f"{design['paper_agrees_force_only']}). Nominal (1 ms, no delay) max force "
            "error after 0.1 s: "
            f"{_fmt(design['nominal_force_error_N']['sampled'])} N against the paper's "
            f"{_fmt(design['nominal_force_error_N']['paper'])} N (the same gains).",
        ]
        if "sampled_force_stable" in design:
            lines += [
                "",
                "The motion loop has its own limit: with only the force gain "
                "re-designed (`sampled_force`, the paper's poles) "
                f"{design['sampled_force_stable']} of {design['cells']} cells are stable, "
                "and the motion loop's model (the triple integrator held and delayed) "
                f"predicts {design['sampled_force_agrees']} of them right.",
            ]
    lines += [
        "",
        "## Robustness to the object mass (controllers assume 10 kg)",
        "",
        "| controller | path | "
        + " | ".join(f"{m:g} kg" for m in sorted({r.case.plant_mass for r in comparison.results}))
        + " |",
        "|---|---|" + "---|" * len({r.case.plant_mass for r in comparison.results}),
    ]
    masses = sorted({r.case.plant_mass for r in comparison.results})
    for name in comparison.controllers:
        if name in NO_MASS_SWEEP or name in TIMING_ONLY:
            continue
        for path in PATHS:
            row_cells: list[str] = []
            for mass in masses:
                try:
                    m = comparison.find(name, path, plant_mass=mass).metrics
                    row_cells.append(
                        f"{_fmt(m['tracking_max_after_0.5s_m'], 1e3)} mm / "
                        f"{_fmt(m['force_error_max_after_0.5s_N'])} N"
                    )
                except KeyError:
                    row_cells.append("-")
            lines.append(f"| {name} | {path} | " + " | ".join(row_cells) + " |")
    lines += ["", "Cells: max tracking error after 0.5 s / max force error after 0.5 s.", ""]
    lines += _offset_lines(comparison, masses)
    lines += [
        "## The paper's claims about the alternatives",
        "",
        "| id | where | the paper says | measured | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c.id} | {c.source} | {c.text} | {c.measured.replace('|', '/')} | **{c.verdict}** |")
    lines += [""] + [f"- **{c.id}** ({c.verdict}): {c.explanation}" for c in claims]
    lines += extras_lines(comparison.extras)
    lines += ["", "## Figures", ""]
    lines += [f"![{caption}]({name})\n\n*{caption}*\n" for name, caption in figures]
    lines += [
        f"Grid of the full study: periods {', '.join(f'{1e3 * p:g}' for p in PERIODS)} ms, "
        f"delays {', '.join(f'{1e3 * d:g}' for d in DELAYS)} ms.",
        "",
    ]
    return "\n".join(lines)
