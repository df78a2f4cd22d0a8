"""Checks of a 3-D scenario before anything runs, at every control sample of the desired
path (as :mod:`.path_checks` does for planar reach):

1. the chart: the desired rotation stays within CHART_LIMIT of the chart's reference
   (:func:`~closedchain.control.controller3d.check_chart_path`, at the control period);
2. the start exists (the closed chain's inverse kinematics at the start pose);
3. the closed chain's inverse kinematics exists at every sample
   (:func:`~.scenario3d.closure_configuration`, each sample seeded by the one before:
   the branch the run follows), the self-motion joints held at their set-point;
4. every joint stays within its URDF position limits;
5. the static torques holding the object there with the internal set-point
   (:func:`~closedchain.model.statics3d.static_torques_3d`, one CasADi graph mapped over
   the path) stay within the torque limits (default the URDF's efforts);
6. cond(Phi) at rest there (the controller's decoupling matrix at q, q_dot = 0 and the
   static torques; at rest it depends on the configuration only: the torque enters the
   dynamic extension affinely, so Phi = d(y'', t)/d tau does not depend on it) stays
   below the controller's ``cond_limit``, as :func:`~.path_checks.check_path` for planar
   scenarios (:func:`check_conditioning_3d`).

Each failure is one line naming the sample time, the joint (``arm.joint``) or the outputs
losing rank (:func:`~closedchain.control.controller.rank_loss`), its value and the limit.
The start is checked like a sample (``at the start``).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import casadi as ca
import numpy as np

from ..control.controller import condition_number, rank_loss
from ..control.controller3d import check_chart_path
from ..errors import ParameterError, SingularConfigurationError, UnreachableError
from ..model.mechanism3d import Mechanism3D
from ..model.statics3d import static_torques_3d
from .path_checks import unstack
from .scenario3d import Scenario3D, closure_configuration

__all__ = [
    "PathCheck3D",
    "check_conditioning_3d",
    "check_joint_limits_3d",
    "check_scenario_3d",
    "check_torques_3d",
]


class PathCheck3D(NamedTuple):
    """What the checks computed: time (k,) s, joints q (k, n) rad and static torques tau
    (k, n) N m at every control sample; the largest turn from the chart's reference (rad);
    cond(Phi) at rest (k,) (None where not checked).

    Attributes
    ----------
    time : ndarray, shape (k,)
        The control samples, s.
    q : ndarray, shape (k, n_q)
        The closed chain's joints there, rad.
    tau : ndarray, shape (k, n_q)
        The static torques there, N m.
    chart_angle : float
        The largest turn from the chart's reference, rad.
    condition : ndarray, shape (k,), optional
        cond(Phi) at rest (None where not checked).
    """

    time: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    chart_angle: float
    condition: np.ndarray | None = None


def _when(times, k) -> str:
    return "at the start" if times is None else f"at t = {times[k]:.6g} s"


def check_joint_limits_3d(mechanism: Mechanism3D, q, times=None) -> None:
    """Raise a one-line ParameterError at the first row of q (k, n) rad (sample times
    ``times`` (k,) s; None: the start) where a joint leaves its URDF position limits.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain (its arms' URDF limits).
    q : array_like, shape (k, n_q)
        Joint angles, rad (one configuration (n_q,) too).
    times : array_like, shape (k,), optional
        The rows' times, s (None: the start).

    Raises
    ------
    ParameterError
        The first joint outside its limits (names it, its angle, the limits and the time).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    low = np.concatenate([arm.limits.lower for arm in mechanism.arms])
    high = np.concatenate([arm.limits.upper for arm in mechanism.arms])
    outside = (q < low) | (q > high)
    if outside.any():
        k, j = np.argwhere(outside)[0]
        raise ParameterError(
            f"desired path {_when(times, k)}: joint {mechanism.joint_names[j]} = "
            f"{q[k, j]:.6g} rad leaves its URDF limits [{low[j]:.6g}, {high[j]:.6g}] rad"
        )


@functools.lru_cache(maxsize=16)
def _statics(mechanism: Mechanism3D) -> ca.Function:
    """``(q (n,), t_d (n_c - 6,)) -> tau (n,)``: static_torques_3d as one CasADi graph."""
    q = ca.SX.sym("q", mechanism.joint_count)
    t_d = ca.SX.sym("t_d", mechanism.internal_count)
    return ca.Function("static_torques_3d", [q, t_d], [static_torques_3d(mechanism, q, t_d)])


def check_torques_3d(mechanism: Mechanism3D, q, internal, limits, times=None) -> np.ndarray:
    """The static torques (k, n) N m at the rows of q (k, n) with the internal set-points
    ``internal`` (k, n_c - 6); a one-line ParameterError at the first sample where one
    exceeds its limit (``limits`` (n,) N m).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q : array_like, shape (k, n_q)
        Joint angles, rad.
    internal : array_like, shape (k, n_int)
        Internal-wrench set-points, N [, N m].
    limits : ndarray, shape (n_q,)
        Torque limits, N m.
    times : array_like, shape (k,), optional
        The rows' times, s (None: the start).

    Returns
    -------
    ndarray, shape (k, n_q)
        The static torques, N m (:func:`~closedchain.model.statics3d.static_torques_3d`).

    Raises
    ------
    ParameterError
        The first static torque over its limit (names the joint, the time and the limit).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    internal = np.atleast_2d(np.asarray(internal, dtype=float))
    tau = np.array(_statics(mechanism).map(len(q))(q.T, internal.T)).T
    over = np.abs(tau) > limits
    if over.any():
        k, j = np.argwhere(over)[0]
        raise ParameterError(
            f"desired path {_when(times, k)}: static torque of joint {mechanism.joint_names[j]} "
            f"= {tau[k, j]:.6g} N m exceeds its torque limit {limits[j]:.6g} N m (holding the "
            "object at rest there with the internal set-point)"
        )
    return tau


@functools.lru_cache(maxsize=16)
def _rest_phi(controller) -> ca.Function:
    """``x (3 n,) -> Phi (n, n)``: the controller's decoupling matrix (its linearization's
    own graph, dense), to be mapped over the path."""
    symbolic = controller.linearization.symbolic
    return ca.Function("phi_3d", [symbolic.x], [ca.densify(symbolic.Phi)])


def check_conditioning_3d(controller, q, tau, times, *, cond_limit: float | None = None) -> np.ndarray:
    """cond(Phi) (k,) of ``controller`` (a TrajectoryForceController3D) at rest at the rows
    of q (k, n) rad with torques tau (k, n) N m (sample times ``times`` (k,) s); a one-line
    SingularConfigurationError at the first sample where it is not below ``cond_limit``
    (default the controller's), naming the time and the outputs losing rank.

    Parameters
    ----------
    controller : TrajectoryForceController3D
        The scenario's controller.
    q : array_like, shape (k, n_q)
        Joint angles, rad.
    tau : array_like, shape (k, n_q)
        Torques, N m.
    times : array_like, shape (k,)
        The rows' times, s.
    cond_limit : float, optional
        The largest cond(Phi) accepted (default the controller's).

    Returns
    -------
    ndarray, shape (k,)
        cond(Phi) at rest at each row.

    Raises
    ------
    SingularConfigurationError
        The first sample where cond(Phi) is not below the limit.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    states = np.hstack([q, np.zeros_like(q), np.atleast_2d(np.asarray(tau, dtype=float))])
    phi = unstack(_rest_phi(controller).map(len(q))(states.T), len(q))
    finite = np.isfinite(phi).all(axis=(1, 2))
    cond = np.full(len(q), np.inf)
    cond[finite] = np.linalg.cond(phi[finite])
    limit = controller.cond_limit if cond_limit is None else cond_limit
    flagged = np.flatnonzero(~(cond < limit))
    if len(flagged):
        k = flagged[0]
        names = [c.name for c in controller.system.channels]
        raise SingularConfigurationError(
            f"desired path at t = {times[k]:.6g} s: cond(Phi) at rest = "
            f"{condition_number(phi[k]):.3g} >= limit {limit:.3g} (an arm near a singular "
            f"pose; outputs losing rank: {', '.join(rank_loss(phi[k], names))})"
        )
    return cond


def check_scenario_3d(scenario: Scenario3D) -> PathCheck3D:
    """Raise (one line) before running if the task cannot be done (the module docstring);
    otherwise return the :class:`PathCheck3D` of the path.

    Parameters
    ----------
    scenario : Scenario3D
        The scenario.

    Returns
    -------
    PathCheck3D
        The path's samples, joints, static torques, chart angle and cond(Phi).

    Raises
    ------
    ParameterError
        The chart is left, a joint leaves its limits or a static torque exceeds its limit.
    UnreachableError
        The start or a sample of the path has no closed configuration.
    SingularConfigurationError
        cond(Phi) at rest reaches the limit at a sample.
    """
    mechanism, trajectory = scenario.mechanism, scenario.trajectory
    angle = check_chart_path(
        trajectory, scenario.chart_reference(), scenario.duration, step=scenario.control_period
    )
    limits = scenario.torque_limits()
    try:
        start = scenario.start()
    except UnreachableError as error:
        raise UnreachableError(f"the start (initial pose): {error}") from None
    check_joint_limits_3d(mechanism, start.q)
    check_torques_3d(mechanism, start.q, scenario.internal_setpoint, limits)
    steps = int(round(scenario.duration / scenario.control_period))
    times = np.linspace(0.0, steps * scenario.control_period, steps + 1)
    fixed = scenario.fixed_joints(start.self_motion_setpoint)
    rows, previous = [], start.q
    for t in times:
        sample = trajectory.sample(t)
        seeds = [previous[mechanism.joint_slice(a.name)] for a in mechanism.arms]
        try:
            previous = closure_configuration(mechanism, sample.position, sample.rotation, seeds, fixed)
        except UnreachableError as error:
            raise UnreachableError(f"desired path at t = {t:.6g} s: {error}") from None
        rows.append(previous)
    q = np.array(rows)
    check_joint_limits_3d(mechanism, q, times)
    internal = np.tile(scenario.internal_setpoint, (len(times), 1))
    tau = check_torques_3d(mechanism, q, internal, limits, times)
    condition = check_conditioning_3d(scenario.controller(), q, tau, times)
    return PathCheck3D(times, q, tau, angle, condition)
