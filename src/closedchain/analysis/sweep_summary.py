"""The sweep's summary rollout: one compiled step plus its metrics and flags, folded.

Every run of a sweep calls the summary rollout first (a runtime-length fold of
:func:`summary_step_function`): it returns the run's final accumulator (:data:`SUMMARY`)
instead of every sample, so the metrics cost no Python. A run the summary does not flag
is decided by it (:func:`summary_row`): its metrics, and its tolerances as
:func:`~closedchain.simulation.simulate.judge` decides them (the worst sample of each
error after its window, against the run limits). A flagged run (a sample the compiled
loop's cheap tests cannot clear, a divergence, an assembly-mode change) is run again in
full and checked by :func:`~closedchain.simulation.compiled_checks.check_rollout`.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ..control.compiled import optimize, wrap_angle
from ..model._ops import ops_for
from ..model.planar import ArmState
from ..simulation.compiled_checks import COND_SLACK, tolerance_message
from ..simulation.compiled_step import StepLayout, step_function
from ..simulation.limits import Criterion, Failure, RunLimits
from ..simulation.result import force_error, tracking_error

__all__ = ["SUMMARY", "WINDOW", "summary_row", "summary_step_function", "window_counts", "windows"]

#: The summary rollout's accumulator after the state x, in order.
SUMMARY = (
    "tracking_sum_sq_m2",  # sum of |p - p_d|^2 over the metrics' tracking window
    "tracking_max_m",  # max of |p - p_d| over that window (m)
    "force_error_max_N",  # max of |t - t_d| over the metrics' force window (N)
    "torque_peak_Nm",  # max of |tau| over joints and samples (N m)
    "first_flagged_sample",  # index of the first flagged sample; +inf if none
    "tolerance_tracking_m",
    "tolerance_tracking_sample",  # worst after the limits'
    "tolerance_angle_rad",
    "tolerance_angle_sample",  # windows, and its first
    "tolerance_force_N",
    "tolerance_force_sample",
)  # sample
#: The per-sample window input, in order.
WINDOW = (
    "sample",
    "metrics_tracking",
    "metrics_force",
    "limits_tracking",
    "limits_force",
    "divergence_tracking_m",
    "divergence_force_N",
)


def _branch_witness(plant, q):
    """elbow x det(tip Jacobian) of the arm whose joints are the chart's coordinates (the
    only arm of the reduced plant that can change its assembly mode; the determinant has
    the sign of sin of its inverse-kinematics angle psi), or None."""
    mech = plant.model
    if mech.coordinates is None:
        return None
    arm = mech.arm(mech.coordinates)
    jacobian = ArmState(arm, q[mech.joint_slice(arm.name)]).tip_jacobian(mech.grasp_of(arm.name).kind)
    return arm.elbow * ca.det(ops_for(q).matrix(jacobian))


def summary_step_function(
    plant, controller, *, step: ca.Function | None = None, layout: StepLayout | None = None
) -> ca.Function:
    """``summary_step(acc, reference, desired (pose size), p, window (WINDOW)) -> acc_next``.

    ``acc = [x, SUMMARY]``; ``desired`` the desired pose; ``p`` the step's (mass, period,
    noise). One step of the compiled loop's step function from ``x`` (``step``, default
    :func:`step_function`), the metrics at the sample
    (:func:`~closedchain.simulation.result.tracking_error`, the wrapped angle error,
    :func:`~closedchain.simulation.result.force_error` of the observed internal
    coordinates) and the flag: a value that is not finite (a NaN fails every comparison),
    the conditioning bound at the limit, a divergence, or the chart arm's branch witness
    not positive (a superset of the run limits' failures; the full path decides).

    Parameters
    ----------
    plant : ReducedPlant
        The plant the step integrates (its chart arm gives the branch witness).
    controller : TrajectoryForceController
        The law the step evaluates (its channels and conditioning bound).
    step : casadi.Function or None
        The compiled loop's ``step(x, reference, p) -> (x_next, u, cond, observed)``;
        default :func:`~closedchain.simulation.compiled_step.step_function`'s.
    layout : StepLayout or None
        The step's state and parameter layout; default ``StepLayout.of(plant)``.

    Returns
    -------
    casadi.Function
        ``summary_step``; ``acc`` has ``layout.state + len(SUMMARY)`` entries (x, then
        :data:`SUMMARY`'s, whose names give their units).
    """
    layout = layout if layout is not None else StepLayout.of(plant)
    step = step if step is not None else step_function(plant, controller, layout=layout)
    acc = ca.SX.sym("acc", layout.state + len(SUMMARY))
    reference = ca.SX.sym("reference", step.size1_in(1))
    desired, p = ca.SX.sym("desired", layout.pose), ca.SX.sym("p", layout.parameters)
    window = ca.SX.sym("window", len(WINDOW))
    k, metric_track, metric_force, limit_track, limit_force, div_track, div_force = ca.vertsplit(window, 1)
    x = acc[0 : layout.state]
    (
        sum_sq,
        track_max,
        force_max,
        peak,
        first,
        tol_track,
        tol_track_k,
        tol_angle,
        tol_angle_k,
        tol_force,
        tol_force_k,
    ) = ca.vertsplit(acc[layout.state :], 1)
    x_next, u, cond, observed = step(x, reference, p)
    pose = observed[layout.pose_slice]
    tracking = tracking_error(pose[0:2], desired[0:2])
    angle = ca.fabs(wrap_angle(pose[2] - desired[2])) if layout.pose > 2 else ca.SX(0.0)
    start = 4 * len(controller.system.third_order)
    force = force_error(observed[layout.internal_slice], reference[start : start + layout.internal])
    values = ca.vertcat(x, observed, u, cond)
    # the divergence flags a hair early (rounding: the full path's numpy compares exactly)
    checks = [
        ca.sum1(ca.fabs(values)) < ca.inf,
        cond < (1.0 - COND_SLACK) * controller.cond_limit,
        ca.logic_not(ca.logic_and(limit_track, tracking > (1 - 1e-9) * div_track)),
        ca.logic_not(ca.logic_and(limit_force, force > (1 - 1e-9) * div_force)),
    ]
    witness = _branch_witness(plant, observed[layout.q])
    if witness is not None:
        checks.append(witness > 0)
    clear = checks[0]
    for check in checks[1:]:
        clear = ca.logic_and(clear, check)

    def worst(value, so_far, where, inside):  # the first sample of the largest value
        better = ca.logic_and(inside, value > so_far)
        return ca.if_else(better, value, so_far), ca.if_else(better, k, where)

    acc_next = ca.vertcat(
        x_next,
        sum_sq + ca.if_else(metric_track, tracking**2, 0.0),
        ca.if_else(metric_track, ca.fmax(track_max, tracking), track_max),
        ca.if_else(metric_force, ca.fmax(force_max, force), force_max),
        ca.fmax(peak, ca.mmax(ca.fabs(x[layout.tau]))),
        ca.if_else(clear, first, ca.fmin(first, k)),
        *worst(tracking, tol_track, tol_track_k, limit_track),
        *worst(angle, tol_angle, tol_angle_k, limit_track),
        *worst(force, tol_force, tol_force_k, limit_force),
    )
    # built without CSE and then rewritten: inlining the step rebuilds its nodes, and
    # CasADi folds its reciprocal products back into divisions on the way
    function = ca.Function(
        "summary_step",
        [acc, reference, desired, p, window],
        [acc_next],
        ["acc", "reference", "desired", "p", "window"],
        ["acc_next"],
    )
    return optimize(function)


def windows(time: np.ndarray, metrics_after: tuple[float, float], limits: RunLimits):
    """The WINDOW rows (n, 7) of a run sampled at ``time`` (s): the metrics' windows
    (tracking, force), the limits' windows and their divergence thresholds.

    Parameters
    ----------
    time : ndarray, shape (n,)
        s.
    metrics_after : tuple of float
        s: where the metrics' tracking and force windows open.
    limits : RunLimits
        The run limits (their windows, tolerances and divergence factors).

    Returns
    -------
    ndarray, shape (n, 7)
        In :data:`WINDOW`'s order: the sample index, four window flags (1.0 inside,
        0.0 before), the divergence thresholds (m, N).
    """
    eps = 1e-12
    return np.column_stack(
        [
            np.arange(len(time)),
            time >= metrics_after[0] - eps,
            time >= metrics_after[1] - eps,
            time >= limits.tracking_after_s - eps,
            time >= limits.force_after_s - eps,
            np.full(len(time), limits.divergence_factor_tracking * limits.tracking_tolerance_m),
            np.full(len(time), limits.divergence_factor_force * limits.force_tolerance_N),
        ]
    ).astype(float)


def window_counts(win: np.ndarray) -> tuple[float, float]:
    """The samples inside the tracking and the force metrics' windows of a :func:`windows`
    table: its columns 1 and 2 summed (floats, exact: sums of 0.0 and 1.0).

    Parameters
    ----------
    win : ndarray, shape (n, 7)
        A :func:`windows` table.

    Returns
    -------
    tuple of float
        (tracked, forced): sample counts.
    """
    return float(win[:, 1].sum()), float(win[:, 2].sum())


def initial_accumulator(x0) -> np.ndarray:
    """[x0, SUMMARY] before the first sample (the maxima below any error)."""
    return np.concatenate([x0, _SUMMARY_START])


#: SUMMARY's entries before the first sample
_SUMMARY_START = np.array([0.0, 0.0, 0.0, 0.0, math.inf, -1.0, 0.0, -1.0, 0.0, -1.0, 0.0])


def summary_row(
    final: np.ndarray,
    state: int,
    win: np.ndarray,
    period: float,
    limits: RunLimits,
    *,
    counts: tuple[float, float] | None = None,
) -> dict | None:
    """The row entries of an unflagged run from its final accumulator (None if a sample
    was flagged): metrics, and status / message as judge() gives them.

    Parameters
    ----------
    final : ndarray, shape (state + 11,)
        The summary rollout's final ``acc``: x, then :data:`SUMMARY`'s 11 entries.
    state : int
        The size of x.
    win : ndarray, shape (n, 7)
        The run's :func:`windows` (n samples).
    period : float
        Control period, s.
    limits : RunLimits
    counts : tuple of float, optional
        The samples inside the tracking and the force metrics' windows (``win``'s columns
        1 and 2 summed: :func:`window_counts`, which a sweep computes once per table);
        default from ``win``.

    Returns
    -------
    dict or None
        ``samples``, ``peak_torque_Nm`` and the metrics (SI units, NaN where a window
        holds no sample), with ``status``, ``message`` and ``criterion`` where a
        tolerance is missed; None where a sample was flagged.
    """
    (
        sum_sq,
        track_max,
        force_max,
        peak,
        first,
        tol_track,
        tol_track_k,
        tol_angle,
        tol_angle_k,
        tol_force,
        tol_force_k,
    ) = final[state:].tolist()  # Python floats: the same values, cheaper arithmetic
    if first != math.inf:
        return None
    tracked, forced = counts if counts is not None else window_counts(win)
    row: dict[str, Any] = {
        "samples": len(win),
        "peak_torque_Nm": float(peak),
        "tracking_rms_after_0.5s_m": float(math.sqrt(sum_sq / tracked)) if tracked else math.nan,
        "tracking_max_after_0.5s_m": float(track_max) if tracked else math.nan,
        "force_error_max_after_0.1s_N": float(force_max) if forced else math.nan,
    }
    for criterion, value, sample, limit in (
        (Criterion.TOLERANCE_TRACKING, tol_track, tol_track_k, limits.tracking_tolerance_m),
        (Criterion.TOLERANCE_ANGLE, tol_angle, tol_angle_k, limits.angle_tolerance_rad),
        (Criterion.TOLERANCE_FORCE, tol_force, tol_force_k, limits.force_tolerance_N),
    ):
        if value > limit:  # tolerance_miss's order and test
            miss = Failure(criterion, float(sample) * period, float(value), limit)
            row.update(
                status="out_of_tolerance", message=tolerance_message(miss), criterion=miss.criterion.value
            )
            break
    return row
