"""The conventions every panel of a run follows (private: :mod:`.run_plots` is the API and
re-exports these names).

The line styles (the desired signal a thick light band, the actual one a thin line on
top; a failure and a lost actuator as vertical lines), the colours of the joints and
coordinates, a desired signal held over [t_k, t_k + h), round time marks (s), and the
mark of a failed run where it failed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis.scenario import ScenarioRun

__all__: list[str] = []

DESIRED = dict(color="black", lw=3.0, alpha=0.3, solid_capstyle="butt", label="desired")
ACTUAL = dict(color="tab:red", lw=1.1, label="actual")
FAILED: dict[str, Any] = dict(color="crimson", lw=1.2, ls="-.")
LOST = dict(color="tab:purple", lw=1.2, ls="--")
COLORS = (
    "tab:blue",
    "tab:green",
    "tab:orange",
    "tab:purple",
    "tab:red",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)


def _held(time: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, v) of a held desired signal for a ``steps-post`` plot over [t_0, t_N]: the last
    sample's value holds after the run (the trajectory's value just after t_N), so the
    last step carries the previous sample's value to t_N (no drop at the last sample)."""
    if len(time) < 2:
        return time, values
    return time, np.concatenate([values[:-1], values[-2:-1]])


def time_ticks(duration: float) -> float:
    """A round interval (s) giving 5 to 10 marks over ``duration``.

    Parameters
    ----------
    duration : float
        s.

    Returns
    -------
    float
        1, 2 or 5 times a power of ten, s.
    """
    step = 10.0 ** math.floor(math.log10(max(duration, 1e-9) / 5))
    for factor in (1, 2, 5, 10):
        if duration / (factor * step) <= 10:
            return factor * step
    return 10 * step


def mark_failure(ax, run: ScenarioRun) -> None:
    """A failed run: a vertical line at its failure time, labelled (time axes); a scenario's
    actuator failure: a dashed line at its time.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on.
    run : ScenarioRun
        The run.
    """
    lost = getattr(run.scenario, "actuator_failure", None)
    if lost is not None:
        ax.axvline(
            lost.time,
            **LOST,
            label=f"joint {lost.joint} lost ({lost.mode.value}) at "
            f"{lost.time:g} s{'' if lost.switch else ', no switch'}",
        )
    result = run.result
    if result.completed or not len(result.time):
        return
    when = result.failure.time_s if result.failure is not None else float(result.time[-1])
    criterion = result.failure.criterion.value if result.failure is not None else "failed"
    ax.axvline(when, **FAILED, label=f"FAILED at {when:.3g} s ({criterion})")
