"""``comparison.md`` of a 3-D comparison (:mod:`.study3d`): the table, the column meanings,
the runs' notes."""

from __future__ import annotations

from .study3d import COLUMNS, CONTROLLERS_3D, ERROR_COLUMNS, Comparison3D

__all__ = ["render_comparison_3d"]


_PLANT_WORDS = {
    "reduced": "the reduced plant (the exact model)",
    "mujoco": "the MuJoCo plant (soft grasp welds)",
    "pinocchio": "the Pinocchio plant (rigid grasp constraints)",
}


def _fmt(value, scale=1.0, digits=3) -> str:
    return "n/a" if value is None or value == "" else f"{value * scale:.{digits}g}"


def render_comparison_3d(
    comparison: Comparison3D, *, source: str, figures=(), elapsed_s: float | None = None
) -> str:
    """The markdown report.

    Parameters
    ----------
    comparison : Comparison3D
    source : str
        The scenario file's name.
    figures : sequence of (str, str)
        (path, caption) pairs relative to the report.
    elapsed_s : float, optional
        The study's wall time, s.

    Returns
    -------
    str
        The markdown (mm, mrad, N, ms in the table).
    """
    scenario = comparison.scenario
    limit = scenario.torque_limits()
    lines = [
        f"# 3-D comparison: {scenario.name}",
        "",
        f"Scenario file `{source}`: {scenario.mechanism.joint_count} joints, "
        f"{scenario.mechanism.internal_count} internal wrench coordinates, "
        f"{len(scenario.self_motion)} self-motion joints; {scenario.duration:g} s at "
        f"{1e3 * scenario.control_period:g} ms per control sample; torque limits "
        f"{'/'.join(f'{v:g}' for v in limit)} N m. Every controller runs on "
        f"{_PLANT_WORDS[comparison.plant]}, from the same start, with the same reference. The "
        "baselines' error poles are -10 and -86.67 1/s (the planar baselines' match of the "
        "paper's -10, -86.67 +/- 50j); their torques replace the torque state, held over "
        "the period.",
        "",
        "| controller | status | max tracking error after 0.5 s (mm) | max angle error "
        "after 0.5 s (mrad) | max internal-wrench error after 0.1 s (N) | peak torque / "
        "limit | saturated (s) | time per control sample (ms) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in comparison.rows():
        step = _fmt(row["step_time_median_s"], 1e3)
        if row["qp_solve_median_s"] is not None:
            step += f" (QP solver {_fmt(row['qp_solve_median_s'], 1e3)})"
        lines.append(
            f"| {row['controller']} | {row['status']} | "
            f"{_fmt(row['tracking_max_after_0.5s_m'], 1e3)} | "
            f"{_fmt(row['angle_error_max_after_0.5s_rad'], 1e3)} | "
            f"{_fmt(row['force_error_max_after_0.1s_N'])} | {_fmt(row['peak_torque_ratio'])} | "
            f"{_fmt(row['saturated_time_s'])} | {step} |"
        )
    lines += ["", "Controllers:", ""]
    lines += [f"* `{name}`: {CONTROLLERS_3D[name]}" for name in comparison.runs]
    notes = [f"* `{row['controller']}`: {row['message']}" for row in comparison.rows() if row["message"]]
    relaxed = [row for row in comparison.rows() if row["qp_relaxed_samples"]]
    notes += [
        f"* `{row['controller']}`: the motion equality was softened at "
        f"{row['qp_relaxed_samples']} samples (no torques within the limits gave it)"
        for row in relaxed
    ]
    if notes:
        lines += ["", "Notes:", "", *notes]
    qp = comparison.runs.get("optimal_load")
    if qp is not None and qp.metrics["qp_solve_median_s"] is not None:
        lines += [
            "",
            "The QP: qpsolvers with quadprog (Goldfarb-Idnani dual active set, "
            f"dense), {scenario.mechanism.joint_count} variables, "
            f"{6 + len(scenario.self_motion)} "
            "equalities, the torque limits as bounds; median solver time "
            f"{_fmt(qp.metrics['qp_solve_median_s'], 1e6)} us per sample.",
        ]
    for path, caption in figures:
        lines += ["", f"![{caption}]({path})", "", f"*{caption}*"]
    lines += ["", "## Files", "", "`comparison.csv` (one row per controller):", ""]
    lines += [f"* `{key}`: {meaning}" for key, meaning in COLUMNS.items()]
    lines += ["", "`errors.csv` (one row per control sample):", ""]
    lines += [f"* `{key}`: {meaning}" for key, meaning in ERROR_COLUMNS.items()]
    if elapsed_s is not None:
        lines += ["", f"Wall time of the study: {elapsed_s:.0f} s."]
    return "\n".join(lines) + "\n"
