"""``comparison.md``: the comparison table, robustness, stability map, and the paper's
claims about the alternatives with measured verdicts."""

from __future__ import annotations

import numpy as np

from .claims import FAILS, HOLDS, Claim
from .comparison import (CONTROLLERS, DELAYS, FORCE_LIMIT, NOMINAL_ONLY, PERIODS, TRACKING_LIMIT,
                         Comparison)

__all__ = ["comparison_claims", "render_comparison"]

PATHS = ("line", "circle", "figure_eight")
LARGE_FORCE = 1.0      # N: RMS |F_I - F_I,d| above this counts as "large or arbitrary"
DEGRADES = 3.0         # x: LQR's error away from its operating point vs the paper's


def _fmt(value, scale=1.0, digits=3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}g}"


def comparison_claims(comparison: Comparison) -> list[Claim]:
    """The paper's claims about the alternatives (Sections I.B, III, V), measured."""
    present = set(comparison.controllers)
    claims = []

    def nominal(controller, path):
        return comparison.find(controller, path).metrics

    if "minimum_norm" in present:
        rms = [nominal("minimum_norm", p)["force_rms_after_0.1s_N"] for p in PATHS]
        paper = [nominal("paper", p)["force_rms_after_0.1s_N"] for p in PATHS]
        claims.append(Claim(
            "A-1", "Sec. I.B", "When the trajectory errors determine the force distribution, "
            "large internal forces can result.",
            f"minimum-norm computed torque: RMS |F_I - F_I,d| after 0.1 s = "
            f"{', '.join(f'{v:.2f}' for v in rms)} N (line, circle, figure-eight); the paper's "
            f"controller: {', '.join(f'{v:.4f}' for v in paper)} N",
            HOLDS if min(rms) > LARGE_FORCE else FAILS,
            f"Criterion: RMS force error above {LARGE_FORCE:g} N on every path. The minimum-norm "
            "torques leave the squeeze to whatever the pseudo-inverse gives.",
            {"min_norm_force_rms_N": rms, "paper_force_rms_N": paper}))
    if "leader_follower" in present:
        rms = [nominal("leader_follower", p)["force_rms_after_0.1s_N"] for p in PATHS]
        claims.append(Claim(
            "A-2", "Sec. I.B", "This is also true when the arms are a master (leader) and a "
            "slave (follower): large or arbitrary internal forces.",
            f"leader-follower: RMS |F_I - F_I,d| after 0.1 s = "
            f"{', '.join(f'{v:.3f}' for v in rms)} N",
            HOLDS if min(rms) > LARGE_FORCE else FAILS,
            f"Criterion: RMS force error above {LARGE_FORCE:g} N on every path.",
            {"leader_follower_force_rms_N": rms}))
    if "optimal_load" in present:
        qp = np.median([nominal("optimal_load", p)["step_time_median_s"] for p in PATHS])
        paper = np.median([nominal("paper", p)["step_time_median_s"] for p in PATHS])
        claims.append(Claim(
            "A-3", "Sec. I.B", "Optimal load distribution (a linear program in [18]) is "
            "computationally prohibitive.",
            f"QP load distribution: {1e6 * qp:.0f} us per control step against {1e6 * paper:.0f} us "
            f"for the paper's controller ({qp / paper:.2f}x)",
            HOLDS if qp > 1e-3 else FAILS,
            "Criterion: more than the 1 ms control period on this machine. A modern QP "
            "solver makes the optimisation affordable at 1 kHz; the claim is of its time.",
            {"qp_step_s": float(qp), "paper_step_s": float(paper)}))
    if "lqr" in present:
        lqr = {p: nominal("lqr", p)["tracking_max_after_0.5s_m"] for p in PATHS}
        paper = {p: nominal("paper", p)["tracking_max_after_0.5s_m"] for p in PATHS}
        ratio = {p: lqr[p] / paper[p] for p in PATHS}
        claims.append(Claim(
            "A-4", "Sec. III", "Linearization about an operating point [11] leads to "
            "unacceptable performance at points far away from the operating point.",
            f"max tracking error after 0.5 s, LQR / paper: "
            f"{', '.join(f'{p}: {1e3 * lqr[p]:.2f} / {1e3 * paper[p]:.2f} mm' for p in PATHS)}",
            HOLDS if ratio["figure_eight"] > DEGRADES else FAILS,
            f"Criterion: on the figure-eight (the largest excursion from the operating point) "
            f"the LQR's error is more than {DEGRADES:g}x the paper's.",
            {"lqr_tracking_m": lqr, "paper_tracking_m": paper}))
    if "algebraic_force" in present:
        paper_period, paper_delay = comparison.largest_stable("paper")
        alg_period, alg_delay = comparison.largest_stable("algebraic_force")
        paper_cells = int(comparison.stability("paper")[2].sum())
        alg_cells = int(comparison.stability("algebraic_force")[2].sum())
        claims.append(Claim(
            "A-5", "Sec. I.B, III, V", "The first-order force loop with integrators alleviates "
            "the instability that sampling delay causes in algebraic force distribution.",
            f"stable cells of the period x delay map: paper {paper_cells}, algebraic {alg_cells}; "
            f"largest stable period without delay {_fmt(paper_period, 1e3)} vs "
            f"{_fmt(alg_period, 1e3)} ms; largest stable delay at 1 ms {_fmt(paper_delay, 1e3)} vs "
            f"{_fmt(alg_delay, 1e3)} ms",
            HOLDS if paper_cells > alg_cells else FAILS,
            "Criterion: the paper's controller is stable in more cells of the map than the "
            f"algebraic distribution (stable: tracking < {100 * TRACKING_LIMIT:g} cm and force "
            f"error < {FORCE_LIMIT:g} N after 0.5 s).",
            {"paper_cells": paper_cells, "algebraic_cells": alg_cells,
             "paper_largest": [paper_period, paper_delay],
             "algebraic_largest": [alg_period, alg_delay]}))
    return claims


def render_comparison(comparison: Comparison, claims: list[Claim], *,
                      figures: list[tuple[str, str]], elapsed_s: float) -> str:
    """The whole ``comparison.md``."""
    lines = ["# The paper's controller against the alternatives", "",
             f"Made by `closedchain compare` in {elapsed_s:.0f} s: {len(comparison.results)} runs on "
             "the reduced plant (150 N m limit, 1 ms control period unless stated), the same "
             "reference trajectories and force set-point (1.0, 1.5) N for every controller.", "",
             "## Nominal conditions", "",
             "| controller | path | max err after 0.5 s mm | RMS err after 0.5 s mm | RMS F_I err "
             "after 0.1 s N | max F_I err after 0.1 s N | peak torque N m | time at limit s | "
             "int tau^2 dt N^2 m^2 s | step time us |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in comparison.controllers:
        for path in PATHS:
            m = comparison.find(name, path).metrics
            lines.append(
                f"| {name} | {path} | {_fmt(m['tracking_max_after_0.5s_m'], 1e3)} | "
                f"{_fmt(m['tracking_rms_after_0.5s_m'], 1e3)} | {_fmt(m['force_rms_after_0.1s_N'])} | "
                f"{_fmt(m['force_error_max_after_0.1s_N'])} | {_fmt(m['peak_torque_max_Nm'])} | "
                f"{_fmt(m['time_at_limit_s'])} | {_fmt(m['torque_squared_integral_N2m2s'])} | "
                f"{_fmt(m['step_time_median_s'], 1e6)} |")
    lines += ["", "Controllers:", ""]
    lines += [f"- `{name}`: {CONTROLLERS[name][0]}" for name in comparison.controllers]
    lines += ["", "The laws, their gains and how they were matched to the paper's bandwidth are "
              "documented in `closedchain.control.baselines`."]
    lines += ["", "## Stability map (circle): control period x input delay", "",
              f"Stable = the run completes, tracking error after 0.5 s < {100 * TRACKING_LIMIT:g} cm "
              f"and (for force-controlling laws) force error after 0.5 s < {FORCE_LIMIT:g} N.", "",
              "| controller | largest stable period (no delay) ms | largest stable delay (1 ms) ms |"
              " map (rows: periods ms; columns: delays ms; S stable, . not) |",
              "|---|---|---|---|"]
    for name in comparison.controllers:
        if name in NOMINAL_ONLY:
            continue
        periods, delays, grid = comparison.stability(name)
        period, delay = comparison.largest_stable(name)
        cells = "<br>".join(f"{1e3 * p:g}: " + " ".join("S" if ok else "." for ok in row)
                            for p, row in zip(periods, grid))
        lines.append(f"| {name} | {_fmt(period, 1e3)} | {_fmt(delay, 1e3)} | delays "
                     f"{' '.join(f'{1e3 * d:g}' for d in delays)}<br>{cells} |")
    lines += ["", "## Robustness to the object mass (controllers assume 10 kg)", "",
              "| controller | path | " + " | ".join(
                  f"{m:g} kg" for m in sorted({r.case.plant_mass for r in comparison.results})) +
              " |", "|---|---|" + "---|" * len({r.case.plant_mass for r in comparison.results})]
    masses = sorted({r.case.plant_mass for r in comparison.results})
    for name in comparison.controllers:
        if name in NOMINAL_ONLY:
            continue
        for path in PATHS:
            cells = []
            for mass in masses:
                try:
                    m = comparison.find(name, path, plant_mass=mass).metrics
                    cells.append(f"{_fmt(m['tracking_max_after_0.5s_m'], 1e3)} mm / "
                                 f"{_fmt(m['force_error_max_after_0.5s_N'])} N")
                except KeyError:
                    cells.append("-")
            lines.append(f"| {name} | {path} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: max tracking error after 0.5 s / max force error after 0.5 s.", "",
              "## The paper's claims about the alternatives", "",
              "| id | where | the paper says | measured | verdict |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.id} | {c.source} | {c.text} | {c.measured.replace('|', '/')} | "
                     f"**{c.verdict}** |")
    lines += [""] + [f"- **{c.id}** ({c.verdict}): {c.explanation}" for c in claims]
    lines += ["", "## Figures", ""]
    lines += [f"![{caption}]({name})\n\n*{caption}*\n" for name, caption in figures]
    lines += [f"Grid of the full study: periods {', '.join(f'{1e3 * p:g}' for p in PERIODS)} ms, "
              f"delays {', '.join(f'{1e3 * d:g}' for d in DELAYS)} ms.", ""]
    return "\n".join(lines)
