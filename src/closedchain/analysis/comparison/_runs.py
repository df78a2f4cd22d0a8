"""Private helpers of :mod:`.study`: the law's wall time per step, and the mass remedies'
metrics of a run."""

from __future__ import annotations

import time

import numpy as np

from ...errors import ClosedChainError

__all__: list[str] = []


class _Timed:
    """Wraps a controller and records the wall time of each ``evaluate``; every other
    attribute (force_setpoint, internal_forces, ...) is the controller's."""

    def __init__(self, inner):
        self.inner, self.seconds = inner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, t, x, *memory):  # memory: a controller with a state
        start = time.perf_counter()
        try:
            return self.inner.evaluate(t, x, *memory)
        finally:
            self.seconds.append(time.perf_counter() - start)


#: States of a compiled run at which the Python law is timed for ``step_time_median_s``.
TIMED_SAMPLES = 25


def _python_step_times(controller, result) -> list[float]:
    """Wall times (s) of the Python law at up to :data:`TIMED_SAMPLES` states of a compiled
    run (the same measure as the Python runs' ``_Timed``: the baselines' laws are timed in
    Python too)."""
    seconds = []
    for k in np.unique(np.linspace(0, len(result.time) - 1, TIMED_SAMPLES).astype(int)):
        x = np.concatenate([result.theta[k], result.theta_dot[k], result.torque[k]])
        start = time.perf_counter()
        try:
            controller.evaluate(float(result.time[k]), x)
        except ClosedChainError:  # a failed run's last state: not a timed step
            continue
        seconds.append(time.perf_counter() - start)
    return seconds


def _remedy_metrics(result, time_grid, *, adapting: bool) -> dict:
    """The mass remedies' columns: max tracking error after 1 s (m; the line ends at 1 s: its
    last sample) and the mass estimate at the end (kg; None without adaptation)."""
    late = time_grid >= 1.0 - 1e-12
    memory = tuple(getattr(result, "controller_memory", None) or ())
    return {
        "tracking_max_after_1s_m": float(np.max(result.position_error[late])) if late.any() else None,
        "final_mass_estimate_kg": float(memory[-1].mass) if adapting and memory else None,
    }
