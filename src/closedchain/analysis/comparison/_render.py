"""The number formats of ``comparison.md`` and its table of the mass remedies (private:
:mod:`.report` is the API).

``_fmt`` writes a value (scaled, to 3 significant digits, "n/a" for None), ``_limit`` a
torque limit (one per joint or one for all), and ``_offset_lines`` the table of the steady
offset under a mass error: the paper's law against the remedies of
:data:`~.study.REMEDIES` (mm; the adaptive law's final mass estimate in kg).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .study import REMEDIES

if TYPE_CHECKING:
    from .study import Comparison

__all__: list[str] = []


def _fmt(value, scale=1.0, digits=3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}g}"


def _limit(value) -> str:
    return f"{value:g}" if np.ndim(value) == 0 else "/".join(f"{v:g}" for v in value)


def _offset_lines(comparison: Comparison, masses) -> list[str]:
    """The mass remedies against the paper's law: max tracking error after 1 s (the steady
    offset; the line ends at 1 s, its last sample) and the adaptive law's final estimate."""
    laws = [name for name in ("paper", *REMEDIES) if name in comparison.controllers]
    if not any(name in REMEDIES for name in laws):
        return []
    lines = [
        "### The steady offset and its remedies",
        "",
        "Max tracking error after 1 s (mm), "
        + " / ".join(f"`{n}`" for n in laws)
        + "; the adaptive law's final mass estimate (kg) in brackets. The offset of the "
        "paper's law is proportional to the mass error; integral action and mass "
        "adaptation remove it (`closedchain.control.integral`, `.adaptive`).",
        "",
        "| path | " + " | ".join(f"{m:g} kg" for m in masses) + " |",
        "|---|" + "---|" * len(masses),
    ]
    for path in ("line", "circle"):
        cells = []
        for mass in masses:
            values, estimate = [], None
            for name in laws:
                try:
                    m = comparison.find(name, path, plant_mass=mass).metrics
                except KeyError:
                    values.append("-")
                    continue
                done = m["status"] in ("success", "out_of_tolerance")
                values.append(_fmt(m.get("tracking_max_after_1s_m"), 1e3) if done else "lost")
                estimate = m.get("final_mass_estimate_kg") if name == "adaptive" else estimate
            cells.append(" / ".join(values) + (f" ({estimate:.4g})" if estimate is not None else ""))
        lines.append(f"| {path} | " + " | ".join(cells) + " |")
    return lines + [""]
