"""``validation.md``: the agreement table of the three plants and the link-mass study."""

from __future__ import annotations

from .study import ENGINE_LINK_MASS, Validation

__all__ = ["render_validation"]


def _num(value, scale=1.0, digits=3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}g}"


def render_validation(
    validation: Validation, *, figures: list[tuple[str, str]], missing: list[str], elapsed_s: float
) -> str:
    """The whole ``validation.md`` as a string; ``missing``: engines not installed.

    Parameters
    ----------
    validation : Validation
        The runs of :func:`~.study.run_validation`.
    figures : list of (str, str)
        (file name, caption) of each figure.
    missing : list of str
        Engines not installed (said in the report).
    elapsed_s : float
        The validation's wall time, s.

    Returns
    -------
    str
        Markdown.
    """
    lines = [
        "# The controller on independent engines",
        "",
        f"Made by `closedchain validate` in {elapsed_s:.1f} s, scenarios "
        f"{', '.join(validation.names)}. The controller is each scenario's own (its nominal "
        "model); each plant closes the loop its own way: the reduced model by construction "
        "(the closure solved in closed form), MuJoCo by near-rigid `connect`/`weld` "
        "equalities, Pinocchio by rigid constraint dynamics. On the engines the grasp "
        "wrenches and the internal forces come from the engine's constraint forces, not from "
        f"the model. Links that are massless in a description weigh {ENGINE_LINK_MASS:g} kg "
        "on the engines. Differences are to the reduced-model run, sample by sample.",
        "",
    ]
    if missing:
        lines += [
            f"Not run (not installed): {', '.join(missing)}. Install with "
            "`pip install 'closedchain[mujoco,pinocchio]'`.",
            "",
        ]
    lines += [
        "## Agreement",
        "",
        "| scenario | plant | max position diff mm | position diff after 0.5 s um | "
        "internal-force diff after 0.1 s N | max closure error um | peak torques N m | "
        "saturated joints |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in validation.agreement_rows():
        lines.append(
            f"| {r['path']} | {r['plant']} | {_num(r['position_difference_max_m'], 1e3)} | "
            f"{_num(r['position_difference_after_0.5s_m'], 1e6)} | "
            f"{_num(r['force_difference_after_0.1s_N'])} | {_num(r['max_closure_error_m'], 1e6)} | "
            f"{', '.join(f'{v:.1f}' for v in r['peak_torque_Nm'])} | {r['saturated_joints']} |"
        )
    engines = validation.engine_rows()
    if engines:
        lines += [
            "",
            "The two engines against each other (same 1e-3 kg links, so the link-mass "
            "effect cancels and what remains is how each engine closes the loop):",
            "",
            "| path | plants | max position diff um | position diff after 0.5 s um | "
            "F_I diff after 0.1 s N |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['path']} | {r['plants']} | {_num(r['position_difference_max_m'], 1e6)} | "
            f"{_num(r['position_difference_after_0.5s_m'], 1e6)} | "
            f"{_num(r['force_difference_after_0.1s_N'])} |"
            for r in engines
        ]
    if validation.link_masses:
        lines += [
            "",
            "## How far the massless-link assumption carries (MuJoCo)",
            "",
            "The controller keeps assuming massless links while MuJoCo's links weigh:",
            "",
            "| path | link mass kg | RMS tracking err after 0.5 s mm | max tracking err after "
            "0.5 s mm | max F_I err after 0.1 s N | max F_I err after 0.5 s N | "
            "saturated joints | status |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in validation.link_mass_rows():
            lines.append(
                f"| {r['path']} | {r['link_mass_kg']:g} | "
                f"{_num(r['tracking_rms_after_0.5s_m'], 1e3)} | "
                f"{_num(r['tracking_max_after_0.5s_m'], 1e3)} | "
                f"{_num(r['force_error_max_after_0.1s_N'])} | "
                f"{_num(r['force_error_max_after_0.5s_N'])} | {r['saturated_joints']} | "
                f"{r['status']} |"
            )
    heavy = validation.heavy_rows()
    if heavy:
        lines += [
            "",
            "## Heavy links: the massless-link controller against a link-mass-aware one",
            "",
            "The paper's five-bar and circle with 2.0/1.0 kg (left) and 1.5/0.5 kg (right) "
            "links (`heavy_five_bar.toml`), the same plant for both controllers:",
            "",
            "| controller's links | plant | RMS tracking err after 0.5 s mm | max tracking err "
            "after 0.5 s mm | max F_I err after 0.1 s N | max F_I err after 0.5 s N | status |",
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r['controller_links']} | {r['plant']} | "
            f"{_num(r['tracking_rms_after_0.5s_m'], 1e3)} | "
            f"{_num(r['tracking_max_after_0.5s_m'], 1e3)} | "
            f"{_num(r['force_error_max_after_0.1s_N'])} | "
            f"{_num(r['force_error_max_after_0.5s_N'])} | {r['status']} |"
            for r in heavy
        ]
    lines += ["", "## Figures", ""]
    lines += [f"![{caption}]({name})\n\n*{caption}*\n" for name, caption in figures]
    lines += [
        "Files: one folder per run (`timeseries.csv` with a `closure_error` column on the "
        "engines, `metrics.json`), `agreement.csv`, `link_mass.csv`.",
        "",
    ]
    return "\n".join(lines)
