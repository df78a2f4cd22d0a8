"""The paper's claims about the alternatives (private: :mod:`.report` is the API;
:func:`~.report.comparison_claims` gathers them).

Claims A-1 to A-4, which the nominal runs decide: the minimum-norm and leader-follower
laws leave the internal force uncontrolled, the QP load distribution's cost per step, and
LQR away from its operating point, each with its criterion (the constants below). Claim
A-5, which the circle's period x delay map decides: the paper's force loop against the
algebraic distribution under sampling and delay (the force-loop model of :mod:`.report`).
Units: N, m, s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..reproduction.claims import FAILS, HOLDS, Claim

if TYPE_CHECKING:
    from .study import Comparison

__all__: list[str] = []

PATHS = ("line", "circle", "figure_eight")
LARGE_FORCE = 0.5  # N: RMS |F_I - F_I,d| above this (over a quarter of |F_I,d| = 1.8 N)
# counts as "large or arbitrary"
DEGRADES = 3.0  # x: LQR's error away from its operating point vs the paper's


def _nominal(comparison, controller, path):
    return comparison.find(controller, path).metrics


def _claim_minimum_norm(comparison: Comparison) -> Claim:
    rms = [_nominal(comparison, "minimum_norm", p)["force_rms_after_0.1s_N"] for p in PATHS]
    paper = [_nominal(comparison, "paper", p)["force_rms_after_0.1s_N"] for p in PATHS]
    return Claim(
        "A-1",
        "Sec. I.B",
        "When the trajectory errors determine the force distribution, large internal forces can result.",
        f"minimum-norm computed torque: RMS |F_I - F_I,d| after 0.1 s = "
        f"{', '.join(f'{v:.2f}' for v in rms)} N (line, circle, figure-eight); the paper's "
        f"controller: {', '.join(f'{v:.4f}' for v in paper)} N",
        HOLDS if min(rms) > LARGE_FORCE else FAILS,
        f"Criterion: RMS force error above {LARGE_FORCE:g} N (over a quarter of |F_I,d|) on "
        "every path. The minimum-norm torques leave the squeeze to whatever the "
        "pseudo-inverse gives.",
        {"min_norm_force_rms_N": rms, "paper_force_rms_N": paper},
    )


def _claim_leader_follower(comparison: Comparison) -> Claim:
    rms = [_nominal(comparison, "leader_follower", p)["force_rms_after_0.1s_N"] for p in PATHS]
    return Claim(
        "A-2",
        "Sec. I.B",
        "This is also true when the arms are a master (leader) and a "
        "slave (follower): large or arbitrary internal forces.",
        f"leader-follower: RMS |F_I - F_I,d| after 0.1 s = {', '.join(f'{v:.3f}' for v in rms)} N",
        HOLDS if min(rms) > LARGE_FORCE else FAILS,
        f"Criterion: RMS force error above {LARGE_FORCE:g} N on every path. The follower's "
        "impedance turns every tracking error into squeeze: F_I = F_I,d + m (p'' - a_d) "
        "- 2 K e_p - 2 B e_v.",
        {"leader_follower_force_rms_N": rms},
    )


def _claim_qp(comparison: Comparison) -> Claim:
    qp = np.median([_nominal(comparison, "optimal_load", p)["step_time_median_s"] for p in PATHS])
    paper = np.median([_nominal(comparison, "paper", p)["step_time_median_s"] for p in PATHS])
    return Claim(
        "A-3",
        "Sec. I.B",
        "Optimal load distribution (a linear program in [18]) is computationally prohibitive.",
        f"QP load distribution: {1e6 * qp:.0f} us per control step against {1e6 * paper:.0f} us "
        f"for the paper's controller ({qp / paper:.2f}x)",
        HOLDS if qp > 1e-3 else FAILS,
        "Criterion: more than the 1 ms control period on this machine. A modern QP "
        "solver makes the optimisation affordable at 1 kHz; the claim is of its time.",
        {"qp_step_s": float(qp), "paper_step_s": float(paper)},
    )


def _claim_lqr(comparison: Comparison) -> Claim:
    lqr = {p: _nominal(comparison, "lqr", p)["tracking_max_after_0.5s_m"] for p in PATHS}
    paper = {p: _nominal(comparison, "paper", p)["tracking_max_after_0.5s_m"] for p in PATHS}
    ratio = {p: lqr[p] / paper[p] for p in PATHS}
    return Claim(
        "A-4",
        "Sec. III",
        "Linearization about an operating point [11] leads to "
        "unacceptable performance at points far away from the operating point.",
        f"max tracking error after 0.5 s, LQR / paper: "
        f"{', '.join(f'{p}: {1e3 * lqr[p]:.2f} / {1e3 * paper[p]:.2f} mm' for p in PATHS)}",
        HOLDS if ratio["figure_eight"] > DEGRADES else FAILS,
        f"Criterion: on the figure-eight (the largest excursion from the operating point) "
        f"the LQR's error is more than {DEGRADES:g}x the paper's.",
        {"lqr_tracking_m": lqr, "paper_tracking_m": paper},
    )


def _claim_delay(comparison: Comparison) -> Claim:
    from ._render import _fmt
    from .report import force_gains, force_loops_stable  # here: report imports this module

    paper_period, paper_delay = comparison.largest_stable("paper")
    alg_period, alg_delay = comparison.largest_stable("algebraic_force")
    paper_cells = int(comparison.stability("paper")[2].sum())
    alg_cells = int(comparison.stability("algebraic_force")[2].sum())
    periods, delays, grid = comparison.stability("paper")
    gains = force_gains("circle")
    predicted = np.array([[force_loops_stable(gains, p, d) for d in delays] for p in periods])
    agree = int(np.sum(predicted == grid))
    return Claim(
        "A-5",
        "Sec. I.B, III, V",
        "The first-order force loop with integrators alleviates "
        "the instability that sampling delay causes in algebraic force distribution.",
        f"stable cells of the period x delay map: paper {paper_cells}, algebraic {alg_cells}; "
        f"largest stable period without delay {_fmt(paper_period, 1e3)} vs "
        f"{_fmt(alg_period, 1e3)} ms; largest stable delay at 1 ms {_fmt(paper_delay, 1e3)} vs "
        f"{_fmt(alg_delay, 1e3)} ms",
        HOLDS if paper_cells > alg_cells else FAILS,
        "Criterion: the paper's controller is stable in more cells of the map than the "
        "algebraic distribution. It is the other way round: the integrator closes a loop "
        f"of crossover k_F = {max(gains):g} 1/s around the force, and a sampled, delayed "
        f"first-order loop is unstable once k_F h > 2 (h > {2e3 / max(gains):.2g} ms) or "
        f"k_F d > pi/2 (d > {1e3 * np.pi / (2 * max(gains)):.2g} ms). The "
        "force channel alone, e(k+1) = e(k) - k_F h (delayed e), predicts "
        f"{agree} of the {grid.size} cells of the paper's measured map. Algebraic "
        "distribution solves for the force at each sample and has no such loop: a delay "
        "only makes its force lag. A lower force gain would widen the paper's region.",
        {
            "paper_cells": paper_cells,
            "algebraic_cells": alg_cells,
            "paper_largest": [paper_period, paper_delay],
            "algebraic_largest": [alg_period, alg_delay],
            "predicted_cells_agreeing": agree,
            "cells": int(grid.size),
            "force_gains": list(gains),
        },
    )
