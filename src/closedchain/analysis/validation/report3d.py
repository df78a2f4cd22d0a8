"""``validation3d.md``: the agreement table of 3-D scenarios on the three plants
(:mod:`.study3d`), each quantity with its bound and verdict."""

from __future__ import annotations

from .study3d import MUJOCO_WRENCH, PINOCCHIO_RELATIVE, Validation3D

__all__ = ["render_validation_3d"]


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.3g}"


def render_validation_3d(validation: Validation3D, *, missing: list[str], elapsed_s: float) -> str:
    """The whole ``validation3d.md`` as a string; ``missing``: engines not installed.

    Parameters
    ----------
    validation : Validation3D
        The runs of :func:`~.study3d.run_validation_3d`.
    missing : list of str
        Engines not installed (said in the report).
    elapsed_s : float
        The validation's wall time, s.

    Returns
    -------
    str
        Markdown.
    """
    checks = validation.checks()
    exceeded = [c for c in checks if c.verdict == "exceeds"]
    lines = [
        "# 3-D scenarios on independent engines",
        "",
        f"Made by `closedchain validate` in {elapsed_s:.1f} s, scenarios "
        f"{', '.join(validation.names)}, plants {', '.join(validation.plants)}. The "
        "controller is each scenario's own; each plant closes the chain its own way: the "
        "reduced plant by the model's constrained dynamics (Baumgarte-held), MuJoCo by soft "
        "`weld`/`connect` equalities, Pinocchio by rigid `constraintDynamics`. The grasp "
        "wrenches and internal wrenches of an engine come from its own constraint forces. "
        "Each value is the largest over the samples both runs have; SI units.",
        "",
        f"Bounds: F is the reduced run's largest grasp force entry (N), M = F L (N m) with L "
        "the largest distance from the object's centre of mass to a grasp point, T its largest "
        f"joint torque (N m). MuJoCo's wrench bounds are {MUJOCO_WRENCH:g} "
        "of the scale: twice the 1.1e-2 deficit of its soft equalities at a fresh state "
        f"(the first sample); Pinocchio's are {PINOCCHIO_RELATIVE:g} of it (the same rigid "
        "equations, another fourth-order integrator). `closedchain.analysis.validation."
        "study3d.BOUNDS` says why each holds.",
        "",
        f"**{len(checks) - len(exceeded) - sum(c.verdict == 'n/a' for c in checks)} checks "
        f"within their bounds, {len(exceeded)} exceeded.**",
        "",
    ]
    if missing:
        lines += [
            f"Not run (not installed): {', '.join(missing)}. Install with "
            "`pip install 'closedchain[mujoco,pinocchio]'`.",
            "",
        ]
    lines += ["## Runs", "", "| scenario | plant | status | samples | simulated s |", "|---|---|---|---|---|"]
    lines += [
        f"| {r['scenario']} | {r['plant']} | {r['status']} | {r['samples']} | {r['simulated_s']:g} |"
        for r in validation.run_rows()
    ]
    for name in validation.names:
        scales = validation.scales(name)
        lines += [
            "",
            f"## {name}",
            "",
            f"F = {scales['F']:.3g} N, M = {scales['M']:.3g} N m, T = {scales['T']:.3g} N m.",
            "",
            "| compared | quantity | value | bound | bound rule | verdict |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {c.compared} | {c.quantity} | {_num(c.value)} | {c.bound:.3g} | "
            f"{c.bound_text} | {c.verdict} |"
            for c in checks
            if c.scenario == name
        ]
    lines += [
        "",
        "Files: `agreement3d.csv` and `agreement3d.json` (one row per check: "
        "scenario, compared, quantity, unit, value, bound, bound_rule, verdict), "
        "`runs3d.csv`, and one run folder per scenario and plant (`timeseries.csv`, "
        "`metrics.json`, `scenario.toml`, as `closedchain simulate` writes them).",
        "",
    ]
    return "\n".join(lines)
