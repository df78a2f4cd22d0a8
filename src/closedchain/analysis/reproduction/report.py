"""``report.md`` of the reproduction: claims beside measurements, tables, figures.

Text only; the figures are made by :mod:`closedchain.interfaces.plots` and
passed in by name.
"""

from __future__ import annotations

import platform

import numpy as np

from .claims import Claim
from .study import Reproduction

__all__ = ["claims_json", "render_report"]

UNSTATED = [
    (
        "Assembly mode",
        "elbow signs (-1, 1): theta2 < 0, theta4 > 0, both elbows up and out; "
        "the other three modes are run for the line (table below).",
    ),
    (
        "Line velocity profile",
        "constant velocity 0.8 m/s from t = 0 (the desired point starts "
        "moving at once, while the object starts at rest 7 cm away).",
    ),
    ("Circle", "desired start angle 0 (point (0.75, 1.55)), counter-clockwise."),
    (
        "Initial torques",
        "the static torques holding the object at rest with F_I = (1.0, 1.5) N "
        "(computed with the plant's mass); zero initial torques are run too (table below).",
    ),
    ("Saturation", "the torque integrator states are clipped at +/-150 N m (no wind-up)."),
    ("Sampling", "controller every 1 ms, zero-order hold; plant by RK4, 4 steps per period."),
    (
        "Mass study",
        "the plant's mass is 1, 5, 9, 11, 15, 20, 30 kg; the controller keeps 10 kg; "
        "initial torques are the plant's static torques.",
    ),
]


def _mm(value) -> str:
    return "n/a" if value is None else f"{1e3 * value:.2f}"


def _s(value) -> str:
    return "never" if value is None else f"{value:.3f}"


def _cell(text: str) -> str:
    """Table-cell text: a literal '|' (as in |p - p_d|) would end the cell."""
    return text.replace("|", "\\|")


def _claims_table(claims: list[Claim]) -> list[str]:
    lines = ["| id | where | the paper says | measured | verdict |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c.id} | {c.source} | {_cell(c.text)} | {_cell(c.measured)} | **{c.verdict}** |")
    lines += ["", "Why, claim by claim:", ""]
    lines += [f"- **{c.id}** ({c.verdict}): {c.explanation}" for c in claims]
    return lines


def _runs_table(rep: Reproduction, names: list[str]) -> list[str]:
    lines = [
        "| run | on path (1 mm) s | on trajectory (1 mm) s | max err after 0.5 s mm | "
        "RMS err after 0.5 s mm | max F_I err after 0.1 s N | peak torques N m | "
        "saturated (first at, s) | max cond(Phi) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        m = rep.runs[name].metrics
        sat = (
            ", ".join(
                f"tau{k[3:]} ({v['first_s']:.3f})" for k, v in m["saturation"].items() if v["saturated"]
            )
            or "none"
        )
        lines.append(
            f"| {name} | {_s(m['settle_time_path_s'])} | {_s(m['settle_time_position_s'])} | "
            f"{_mm(m['tracking_max_after_0.5s_m'])} | {_mm(m['tracking_rms_after_0.5s_m'])} | "
            f"{m['force_error_max_after_0.1s_N']:.4f} | "
            f"{', '.join(f'{v:.0f}' for v in m['peak_torque_Nm'])} | {sat} | "
            f"{m['max_condition_number']:.0f} |"
        )
    return lines


def _mass_table(rep: Reproduction, path: str) -> list[str]:
    lines = [
        f"**{path}** (nominal 10 kg)",
        "",
        "| plant mass kg | error % | max err after 0.5 s mm | RMS err after 0.5 s mm | "
        "max F_I err t < 0.1 s N | max F_I err after 0.1 s N | saturated joints | "
        "no limit: max err after 0.5 s mm | no limit: max F_I err N | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rep.mass_rows(path):
        lines.append(
            f"| {r['plant_mass_kg']:g} | {r['mass_error_percent']:+.0f} | "
            f"{_mm(r['tracking_max_after_0.5s_m'])} | {_mm(r['tracking_rms_after_0.5s_m'])} | "
            f"{r['force_error_max_first_0.1s_N']:.1f} | {r['force_error_max_after_0.1s_N']:.3f} | "
            f"{r['saturated_joints'] or 'none'} | {_mm(r['unlimited_tracking_max_after_0.5s_m'])} | "
            f"{r['unlimited_force_error_max_N']:.3f} | {_status(r)} |"
        )
    return lines


def _status(row: dict) -> str:
    """A run's status with the criterion that decided it (closedchain.simulation.limits)."""
    if row["failure_criterion"] is None:
        return row["status"]
    return f"{row['status'].replace('_', ' ')}: {row['failure_criterion']} at {row['failure_time_s']:.3g} s"


def render_report(
    rep: Reproduction,
    claims: list[Claim],
    *,
    figures: list[tuple[str, str]],
    elapsed_s: float,
    versions: dict[str, str],
) -> str:
    """The whole ``report.md`` as a string. ``figures``: (file name, caption) pairs.

    Parameters
    ----------
    rep : Reproduction
        The runs.
    claims : list of Claim
        :func:`~.claims.evaluate_claims` of them.
    figures : list of (str, str)
        (file name, caption) of each figure, in order.
    elapsed_s : float
        The reproduction's wall time, s.
    versions : dict of str to str
        Package name -> version, quoted in the header.

    Returns
    -------
    str
        Markdown.
    """
    counts = {v: sum(c.verdict == v for c in claims) for v in ("holds", "does not hold", "not measurable")}
    lines = [
        "# Reproduction of Yun & Kumar (1991), Section IV",
        "",
        f"Made by `closedchain reproduce` in {elapsed_s:.1f} s on {platform.machine()} "
        f"({', '.join(f'{k} {v}' for k, v in versions.items())}). "
        f"{len(rep.runs)} closed-loop runs; {len(claims)} claims: "
        f"{counts['holds']} hold, {counts['does not hold']} do not hold, "
        f"{counts['not measurable']} not measurable.",
        "",
        "Where the paper's text and this simulation disagree, the simulation is reported. "
        "Criteria are stated with each claim; '1 mm' is the tolerance of `metrics.json`.",
        "",
        "## Claims of the paper, measured",
        "",
        *_claims_table(claims),
        "",
        "## The two paths",
        "",
        *_runs_table(rep, ["line", "circle"]),
        "",
        "## Mass-error study (Figs. 16-17)",
        "",
        *_mass_table(rep, "line"),
        "",
        *_mass_table(rep, "circle"),
        "",
        "## What the paper does not state, and how much it matters",
        "",
        "| choice | used here |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in UNSTATED],
        "",
        "Assembly mode, line:",
        "",
        "| elbow signs (theta2, theta4) | saturated joints | peak torques N m | on path (1 mm) s |",
        "|---|---|---|---|",
        *[
            f"| {tuple(r['elbow_signs'])} | {r['saturated_joints']} | "
            f"{', '.join(f'{v:.0f}' for v in r['peak_torque_Nm'])} | {_s(r['settle_time_path_s'])} |"
            for r in rep.assembly_rows()
        ],
        "",
        "Initial torques:",
        "",
        *_runs_table(rep, ["line", "line_zero_initial_torques", "circle", "circle_zero_initial_torques"]),
        "",
        "## Figures",
        "",
        *[f"![{caption}]({name})\n\n*{caption}*\n" for name, caption in figures],
        "## Files",
        "",
        "One folder per run: `timeseries.csv` (columns `t,x,y,x_d,y_d,vx,vy,vx_d,vy_d,"
        "theta1..theta4,tau1..tau4,F1x,F1y,F2x,F2y,FIx,FIy,FIx_d,FIy_d`, SI units, one row per "
        "control sample) and `metrics.json`. `claims.json` holds the table above.",
        "",
    ]
    return "\n".join(lines)


def claims_json(claims: list[Claim]) -> list[dict]:
    """The claims as JSON-ready dicts (numbers as floats or lists).

    Parameters
    ----------
    claims : list of Claim

    Returns
    -------
    list of dict
        One per claim: its fields, ``values`` with numpy numbers made floats and lists.
    """

    def clean(value):
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, (np.floating, np.integer)):
            return value.item()
        return value

    return [
        {
            "id": c.id,
            "source": c.source,
            "text": c.text,
            "measured": c.measured,
            "verdict": c.verdict,
            "explanation": c.explanation,
            "values": clean(c.values),
        }
        for c in claims
    ]
