"""Scalar metrics of a closed-loop run (the content of ``metrics.json``).

All lengths in m, forces in N, torques in N m, times in s. Thresholds are the
module constants below; "settling" means the first sample time after which the
error stays below the threshold until the end of the run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..simulation import SimulationResult
from ..trajectories import Trajectory, path_distances

__all__ = ["run_metrics", "settling_time", "saturation_intervals", "POSITION_TOLERANCE"]

POSITION_TOLERANCE = 1e-3  # m: "on the desired position / on the path"
TRACKING_AFTER = 0.5  # s: tracking statistics after the transient
FORCE_AFTER = (0.1, 0.5)  # s: interaction-force statistics after these times
SATURATION_SLACK = 1e-9  # N m: |tau| >= limit - slack counts as saturated


def settling_time(time: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """First time after which ``error`` stays below ``tolerance``; None if it ends above.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times, s.
    error : ndarray, shape (n,)
        The error at each sample (m, N, ...).
    tolerance : float
        In the error's unit.

    Returns
    -------
    float or None
        s: ``time[0]`` if the error is never above, None if the last sample is.
    """
    above = np.flatnonzero(error >= tolerance)
    if len(above) == 0:
        return float(time[0])
    if above[-1] == len(error) - 1:
        return None
    return float(time[above[-1] + 1])


def saturation_intervals(time: np.ndarray, saturated: np.ndarray, period: float) -> list[list[float]]:
    """[[start, end], ...] (s) of the runs of True in ``saturated`` (n,), each sample covering ``period``.

    Parameters
    ----------
    time : ndarray, shape (n,)
        Sample times, s.
    saturated : ndarray of bool, shape (n,)
        Whether the joint is at its torque limit at each sample.
    period : float
        The control period, s (the last interval ends one period after its last sample).

    Returns
    -------
    list of [float, float]
        [start, end] in s of each run of saturated samples, in time order.
    """
    intervals, start = [], None
    for t, flag in zip(time, saturated):
        if flag and start is None:
            start = t
        elif not flag and start is not None:
            intervals.append([float(start), float(t)])
            start = None
    if start is not None:
        intervals.append([float(start), float(time[-1] + period)])
    return intervals


def _stat(values: np.ndarray, mask: np.ndarray, kind: str) -> float | None:
    selected = values[mask]
    if len(selected) == 0:
        return None
    return float(np.sqrt(np.mean(selected**2)) if kind == "rms" else np.max(selected))


def run_metrics(result: SimulationResult, trajectory: Trajectory, duration: float) -> dict:
    """Metrics of ``result`` for the desired ``trajectory`` over ``duration`` s (a JSON-ready dict).

    Keys: status, message, settle_time_position_s, settle_time_path_s,
    tracking_rms_after_0.5s_m, tracking_max_after_0.5s_m,
    force_error_max_after_0.1s_N, force_error_max_after_0.5s_N,
    force_error_max_N, peak_torque_Nm (n_q), saturation (per joint: saturated,
    first_s, total_s, intervals_s), angle_error_max_after_0.5s_rad (rigid objects),
    max_condition_number, max_closure_error_m (0 for the reduced model),
    final_position_error_m. Force errors are |t - t_d| of the internal coordinates.
    Statistics that need samples a failed run does not have are None (null).

    Parameters
    ----------
    result : SimulationResult
        The run.
    trajectory : Trajectory
        Its desired object motion (for the distance to the path).
    duration : float
        The scenario's duration, s.

    Returns
    -------
    dict
        The keys above (also ``failure``: :meth:`~.limits.Failure.as_dict` or None, and
        ``samples``); floats, lists, or None.

    Raises
    ------
    ValueError
        A metric is not finite (a results file never holds a NaN).
    """
    time = result.time
    error = result.position_error
    path_error = path_distances(trajectory, result.position, duration)
    force_error = result.force_error
    complete = result.completed
    after = time >= TRACKING_AFTER - 1e-12
    metrics: dict[str, Any] = {
        "status": result.status.value,
        "message": result.message,
        "failure": result.failure.as_dict() if result.failure is not None else None,
        "samples": int(len(time)),
        "settle_time_position_s": settling_time(time, error, POSITION_TOLERANCE) if complete else None,
        "settle_time_path_s": settling_time(time, path_error, POSITION_TOLERANCE) if complete else None,
        "tracking_rms_after_0.5s_m": _stat(error, after, "rms"),
        "tracking_max_after_0.5s_m": _stat(error, after, "max"),
        "final_position_error_m": float(error[-1]) if len(error) else None,
    }
    for start in FORCE_AFTER:
        metrics[f"force_error_max_after_{start:g}s_N"] = _stat(force_error, time >= start - 1e-12, "max")
    metrics["force_error_max_N"] = _stat(force_error, np.ones_like(time, bool), "max")
    metrics["peak_torque_Nm"] = (
        [float(v) for v in np.max(np.abs(result.torque), axis=0)] if len(time) else None
    )
    saturated = np.abs(result.torque) >= np.asarray(result.torque_limit, dtype=float) - SATURATION_SLACK
    saturation = {}
    for joint in range(result.torque.shape[1]):
        intervals = (
            saturation_intervals(time, saturated[:, joint], result.control_period) if len(time) else []
        )
        saturation[f"tau{joint + 1}"] = {
            "saturated": bool(intervals),
            "first_s": intervals[0][0] if intervals else None,
            "total_s": float(sum(b - a for a, b in intervals)),
            "intervals_s": intervals,
        }
    metrics["saturation"] = saturation
    if result.pose.shape[1] == 3:
        metrics["angle_error_max_after_0.5s_rad"] = _stat(result.angle_error, after, "max")
    metrics["max_condition_number"] = float(np.max(result.condition_number)) if len(time) else None
    metrics["max_closure_error_m"] = float(np.max(result.closure_error)) if len(time) else None
    for key, value in metrics.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"metric {key} is not finite ({value})")
    return metrics
