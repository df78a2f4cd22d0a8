"""The desired outputs of a 3-D chain's channels (private; re-exported by
:mod:`.controller3d`, whose module docstring derives the chart jet): the rotation jet of a
trajectory sample, the Gibbs chart's derivatives by forward-mode AD, the chart-path check
and the set-points, for the paper's controller and the 3-D baselines."""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .._checks import callable_of_t
from ..errors import ParameterError, SingularConfigurationError
from .outputs3d import CHART_LIMIT, ExtendedSystem3D, chart_angle, gibbs_chart
from .reference import ChannelReference, ConstantForce, ConstantSetpoint


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_jet(sample) -> np.ndarray:
    """R, R', R'', R''' of a :class:`~closedchain.trajectories3d.PoseSample3D` (module
    docstring).

    Parameters
    ----------
    sample : PoseSample3D
        Rotation (3, 3), angular velocity (rad/s), acceleration and jerk.

    Returns
    -------
    ndarray, shape (4, 3, 3)
        R and its derivatives (1/s, 1/s^2, 1/s^3).
    """
    r = np.asarray(sample.rotation, float)
    w, w1, w2 = (
        _skew(np.asarray(v, float))
        for v in (sample.angular_velocity, sample.angular_acceleration, sample.angular_jerk)
    )
    return np.array([r, w @ r, (w1 + w @ w) @ r, (w2 + 2 * w1 @ w + w @ w1 + w @ w @ w) @ r])


@functools.lru_cache(maxsize=16)
def chart_jet_function(reference: tuple) -> ca.Function:
    """The Gibbs chart about R_ref and its three time derivatives from the rotation jet.

    Parameters
    ----------
    reference : tuple
        R_ref (3, 3) as rows.

    Returns
    -------
    casadi.Function
        ``jet (36,) -> (4, 3)``: the jet (R, R', R'', R''') each column-major, to the chart
        and its derivatives as rows.
    """
    jet = ca.SX.sym("jet", 36)
    shift = ca.vertcat(jet[9:], ca.SX(9, 1))
    rows = [gibbs_chart(ca.reshape(jet[:9], 3, 3), np.array(reference))]
    for _ in range(3):
        rows.append(ca.jtimes(rows[-1], jet, shift))
    return ca.Function("chart_jet", [jet], [ca.horzcat(*rows).T], {"cse": True})


def check_chart_path(
    trajectory, reference, duration: float, *, step: float = 1e-2, limit: float = CHART_LIMIT
) -> float:
    """The largest turn of ``trajectory``'s rotation from ``reference`` over [0, duration]
    (sampled every ``step`` and at the end).

    Parameters
    ----------
    trajectory : object
        ``sample(t) -> PoseSample3D``.
    reference : array_like, shape (3, 3)
        R_ref.
    duration : float
        s.
    step : float
        s.
    limit : float
        rad (the chart is singular at pi, :mod:`.outputs3d`).

    Returns
    -------
    float
        rad.

    Raises
    ------
    ParameterError
        The turn exceeds ``limit`` (names the time and the angle).
    """
    times = np.append(np.arange(0.0, duration, step), duration)
    angles = [chart_angle(trajectory.sample(t).rotation, reference) for t in times]
    worst = int(np.argmax(angles))
    if not angles[worst] <= limit:
        raise ParameterError(
            f"trajectory at t = {times[worst]:.6g} s: turned {np.degrees(angles[worst]):.4g} deg "
            f"from the chart's reference rotation; expected at most {np.degrees(limit):.4g} deg "
            "(the Gibbs chart is singular at 180 deg: choose orientation_reference nearer the "
            "path)"
        )
    return float(angles[worst])


def checked_setpoints_3d(system: ExtendedSystem3D, force_setpoint, self_motion_setpoint):
    """The set-points checked against ``system``'s channels.

    Parameters
    ----------
    system : ExtendedSystem3D
        The outputs.
    force_setpoint : callable or None
        t -> (t_d, t_d') with n_int values each (N, N m; default zero).
    self_motion_setpoint : array_like or callable or None
        Angles (rad) or t -> (4, n_self) for the self-motion joints (required where there are
        some; None where none).

    Returns
    -------
    force_setpoint, self_motion_setpoint : callable
        Callables of t (the second None without self-motion joints).

    Raises
    ------
    ParameterError
        A wrong count, or a missing self-motion set-point (names the channels).
    """
    names = [system.channels[i].name for i in system.internal]
    setpoint = force_setpoint or ConstantForce((0.0,) * len(names))
    callable_of_t(setpoint, "force_setpoint", f"ConstantForce({len(names)} values)")
    force, _ = setpoint(0.0)
    if np.shape(force) != (len(names),):
        raise ParameterError(
            f"force_setpoint = {np.asarray(force).tolist()}: expected "
            f"{len(names)} values, one per internal coordinate "
            f"({', '.join(names)})"
        )
    joints, motion = system.self_motion, self_motion_setpoint
    if joints and motion is None:
        raise ParameterError(f"self_motion_setpoint: missing; expected angles (rad) for {', '.join(joints)}")
    motion = motion if motion is None or callable(motion) else ConstantSetpoint(motion)
    if joints and np.shape(motion(0.0)) != (4, len(joints)):
        raise ParameterError(f"self_motion_setpoint: expected {len(joints)} angles for {', '.join(joints)}")
    return setpoint, motion


def channel_reference_3d(
    system: ExtendedSystem3D, trajectory, chart_jet, force_setpoint, self_motion_setpoint, t: float
) -> ChannelReference:
    """The desired outputs of ``system``'s channels at t, the one reference of the paper's
    controller and the 3-D baselines.

    Parameters
    ----------
    system : ExtendedSystem3D
        The outputs.
    trajectory : object
        ``sample(t) -> PoseSample3D``.
    chart_jet : callable
        The compiled :func:`chart_jet_function` of the system's R_ref.
    force_setpoint, self_motion_setpoint : callable
        As :func:`checked_setpoints_3d` returns them.
    t : float
        s.

    Returns
    -------
    ChannelReference
        third (4, n_third): com, chart, self-motion rows y_d and its three derivatives;
        internal (2, n_int): t_d, t_d' (N, N m); the trajectory's sample.

    Raises
    ------
    SingularConfigurationError
        The desired rotation is beyond CHART_LIMIT.
    """
    sample = trajectory.sample(t)
    angle = chart_angle(sample.rotation, system.reference_rotation)
    if not angle <= CHART_LIMIT:
        raise SingularConfigurationError(
            f"t = {t:.6g} s: the desired rotation is {np.degrees(angle):.4g} deg from the "
            f"chart's reference (limit {np.degrees(CHART_LIMIT):.4g} deg; singular at 180)"
        )
    jet = rotation_jet(sample)
    chart = np.atleast_2d(chart_jet(np.concatenate([m.ravel(order="F") for m in jet]))[0])
    blocks = [sample.position_jet(), chart]
    if system.self_motion:
        blocks.append(np.asarray(self_motion_setpoint(t), dtype=float))
    force, force_dot = (np.asarray(f, dtype=float) for f in force_setpoint(t))
    return ChannelReference(np.hstack(blocks), np.vstack([force, force_dot]), sample)
