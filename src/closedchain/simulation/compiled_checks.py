"""Where a compiled rollout stopped being valid: the reference's checks, after the fact.

:func:`closedchain.simulate` checks each sample as it goes, in this order: the plant's
observation (a non-finite state, a lost closure), the controller (a singular decoupling
matrix, a desired pose out of reach), then the run limits
(:meth:`~.limits.RunLimits.sample_failure`: an arm's assembly mode, the engines' closure
error, the divergence of the tracking and internal-force errors); a completed run is then
judged against its tolerances (:func:`~.simulate.judge`). A compiled rollout computes
every sample first; :func:`check_rollout` finds the same first failure:

* the plant's and the controller's checks run, with the reference plant and controller,
  at the samples the cheap tests cannot clear (:func:`suspect_samples`: a non-finite
  value, the conditioning bound at the limit) and at a sample whose reference the
  controller's generator refused;
* the run limits are evaluated on every sample at once (:func:`limit_failure`, the same
  criteria on the same quantities); on the reduced plant only an arm whose joints are
  the chart's coordinates can change its assembly mode (the closure solves every other
  arm on its own branch) and the closure error is zero.
"""

from __future__ import annotations

import numpy as np

from ..errors import ClosedChainError
from ..model.closure import arm_branches
from .limits import Criterion, Failure, RunLimits
from .reduced_plant import ReducedPlant, ReducedPlantData

__all__ = [
    "COND_SLACK",
    "check_rollout",
    "first_failure",
    "limit_failure",
    "suspect_samples",
    "tolerance_message",
]

#: The compiled cond_phi bound may exceed the reference's SVD value by rounding: a sample
#: is suspect from (1 - COND_SLACK) x the limit on.
COND_SLACK = 1e-6


def suspect_samples(controller, u, cond, states, observed) -> np.ndarray:
    """Indices of the samples the cheap tests cannot clear (a superset of the reference's
    plant and controller failures): a non-finite value, or the conditioning bound at the
    limit (COND_SLACK). Near an arm's edge of reach the decoupling matrix is singular long
    before the closure fails, so the conditioning test covers reach too.

    Parameters
    ----------
    controller : Controller
        Its ``cond_limit`` (dimensionless) is the limit.
    u : ndarray, shape (n, n_q)
        Torque rates per sample, N m/s.
    cond : ndarray, shape (n,)
        The bound on cond(Phi) per sample (dimensionless).
    states : ndarray, shape (n, n_x)
        The step's state per sample (:class:`~.compiled_step.StepLayout`).
    observed : ndarray, shape (n, n_obs)
        The step's observed outputs per sample.

    Returns
    -------
    ndarray of int, shape (n_suspect,)
        The flagged samples' indices, ascending.
    """
    cond = np.ravel(cond)
    # a NaN or an infinity anywhere in a row makes the row's sum non-finite (so does an
    # overflow of the sum, a false alarm the reference's checks then clear)
    total = states.sum(axis=1) + observed.sum(axis=1) + u.sum(axis=1) + cond
    flagged = ~np.isfinite(total) | ~(cond < (1.0 - COND_SLACK) * controller.cond_limit)
    return np.flatnonzero(flagged)


def first_failure(
    plant: ReducedPlant, controller, states, suspects, period: float, noise=None
) -> tuple[int, str, Failure | None]:
    """(number of good samples, message, failure): the reference plant's and controller's
    checks at each suspect sample in turn (the measured state with ``noise`` (n, 2 n_q)
    added); ``(len(states), "", None)`` where all pass.

    Parameters
    ----------
    plant : ReducedPlant
        The reference plant (its ``observe``).
    controller : Controller
        The reference controller (its ``evaluate``).
    states : ndarray, shape (n, n_x)
        The step's state per sample: chart state (2 mobility) then tau (n_q, N m) first.
    suspects : array_like of int
        The samples to check, in order (:func:`suspect_samples`).
    period : float
        The control period, s (sample k is at t = k period).
    noise : ndarray, shape (n, 2 n_q), optional
        Measurement noise on [q, q_dot] per sample (rad, rad/s); None: none.

    Returns
    -------
    end : int
        The first failed sample (the count of good samples), ``len(states)`` where none.
    message : str
        The reference's message ("" where none failed).
    failure : Failure or None
        Its criterion and time.
    """
    layout = plant.chart.size, plant.model.joint_count
    chart, tau = slice(0, 2 * layout[0]), slice(2 * layout[0], 2 * layout[0] + layout[1])
    for k in suspects:
        t = k * period
        data = ReducedPlantData(states[k, chart].copy(), states[k, tau].copy())
        try:
            seen = plant.observe(data)
        except (ClosedChainError, FloatingPointError) as error:
            return int(k), f"t = {t:.6g} s: {error}", Failure(Criterion.of_error(error), t)
        measured = seen.controller_state.copy()
        if noise is not None:
            measured[: 2 * layout[1]] += noise[k]
        try:
            controller.evaluate(t, measured)
        except ClosedChainError as error:
            return int(k), str(error), Failure(Criterion.of_error(error), t)
        except FloatingPointError as error:
            return int(k), f"t = {t:.6g} s: {error}", Failure(Criterion.of_error(error), t)
    return len(states), "", None


def _branch_sines(mechanism, theta: np.ndarray) -> np.ndarray | None:
    """sin of :func:`~closedchain.model.closure.arm_branches` (arms, n) at the joint angles
    theta (n, n_q), or None where no arm can change its assembly mode (an object chart)."""
    if mechanism.coordinates is None or len(theta) == 0:
        return None
    try:  # arm_branches is numpy arithmetic: all samples in one call
        psi = np.asarray(arm_branches(mechanism, theta.T), dtype=float)
        if psi.shape != (len(mechanism.arms), len(theta)):
            raise ValueError(psi.shape)
    except (ValueError, TypeError):  # an arm whose segments are not constants
        psi = np.array([arm_branches(mechanism, q) for q in theta]).T
    return np.sin(psi)


def limit_failure(mechanism, limits: RunLimits, time, theta, tracking, force) -> tuple[int, Failure | None]:
    """(first sample, failure) of :meth:`RunLimits.sample_failure` over all samples at
    once, in its order at a sample (an assembly mode, then the tracking, then the
    internal-force divergence); ``(n, None)`` where none is met (the closure error is zero).

    Parameters
    ----------
    mechanism : Mechanism
        Its arms' elbows (the assembly modes) and chart coordinates.
    limits : RunLimits
        The divergence factors, tolerances and start times.
    time : ndarray, shape (n,)
        s.
    theta : ndarray, shape (n, n_q)
        Joint angles per sample, rad.
    tracking : ndarray, shape (n,)
        Tracking error per sample, m.
    force : ndarray, shape (n,)
        Internal-force error per sample, N.

    Returns
    -------
    k : int
        The first sample where a criterion is met, n where none.
    failure : Failure or None
        That criterion, its time (s), value and limit.
    """
    n = len(time)
    firsts = []
    sines = _branch_sines(mechanism, theta)
    if sines is not None:
        elbow = np.array([arm.elbow for arm in mechanism.arms], float)[:, None]
        flipped = np.flatnonzero((elbow * sines < 0.0).any(axis=0))
        if len(flipped):
            k = int(flipped[0])
            a = int(np.flatnonzero(elbow[:, 0] * sines[:, k] < 0.0)[0])
            arm = mechanism.arms[a]
            firsts.append(
                (
                    k,
                    0,
                    Failure(
                        Criterion.ASSEMBLY_MODE,
                        float(time[k]),
                        float(sines[a, k]),
                        0.0,
                        f"arm {arm.name}: elbow {arm.elbow:+d}",
                    ),
                )
            )
    for order, (criterion, errors, start, limit) in enumerate(
        (
            (
                Criterion.DIVERGENCE_TRACKING,
                tracking,
                limits.tracking_after_s,
                limits.divergence_factor_tracking * limits.tracking_tolerance_m,
            ),
            (
                Criterion.DIVERGENCE_FORCE,
                force,
                limits.force_after_s,
                limits.divergence_factor_force * limits.force_tolerance_N,
            ),
        ),
        start=1,
    ):
        over = np.flatnonzero((time >= start - 1e-12) & (errors > limit))
        if len(over):
            k = int(over[0])
            firsts.append((k, order, Failure(criterion, float(time[k]), float(errors[k]), limit)))
    if not firsts:
        return n, None
    k, _, failure = min(firsts, key=lambda entry: entry[:2])
    return k, failure


def check_rollout(
    plant: ReducedPlant,
    controller,
    states,
    final,
    u,
    cond,
    observed,
    period: float,
    *,
    refused: Exception | None = None,
    noise=None,
    limits: RunLimits | None = None,
    errors=None,
) -> tuple[int, str, Failure | None]:
    """(number of good samples, message, failure) of a rollout of ``len(states)`` samples
    (``final``: the state after the last), as :func:`closedchain.simulate` decides it
    (module docstring): :func:`first_failure` at the :func:`suspect_samples` and, where
    the controller's reference generator ``refused`` the next sample (a desired pose out
    of reach), at that one too (its message then the reference's); ``limits`` with
    ``errors = (theta (n, n_q), tracking (n,), force (n,))`` by :func:`limit_failure`.

    Parameters
    ----------
    plant : ReducedPlant
        The reference plant.
    controller : Controller
        The reference controller.
    states : ndarray, shape (n, n_x)
        The step's state per sample (x_0 first).
    final : ndarray, shape (n_x,)
        The state one period after the last sample.
    u : ndarray, shape (n, n_q)
        N m/s.
    cond : ndarray, shape (n,)
        The bound on cond(Phi).
    observed : ndarray, shape (n, n_obs)
        The step's observed outputs.
    period : float
        s.
    refused : Exception, optional
        The reference generator's error at sample n (None: the run's reference was whole).
    noise : ndarray, shape (n, 2 n_q), optional
        Measurement noise on [q, q_dot], rad, rad/s.
    limits : RunLimits, optional
        With ``errors``: the run limits checked (None: not checked).
    errors : tuple of ndarray, optional
        (theta (n, n_q) rad, tracking (n,) m, force (n,) N).

    Returns
    -------
    end : int
        The number of good samples (n where none failed).
    message : str
        "" where none failed.
    failure : Failure or None
    """
    suspects = suspect_samples(controller, u, cond, states, observed)
    n = len(states)
    if refused is not None:
        states = np.vstack([states, final])
        suspects = np.append(suspects, n)
    end, message, failure = first_failure(plant, controller, states, suspects, period, noise)
    if refused is not None and end == len(states):  # (the checks agree: not reached)
        end, message, failure = n, str(refused), Failure(Criterion.of_error(refused), n * period)
    if limits is not None and errors is not None:
        theta, tracking, force = errors
        k, crossed = limit_failure(plant.model, limits, np.arange(n) * period, theta, tracking, force)
        if crossed is not None and k < end:  # at one sample the plant's checks come first
            end, message, failure = k, limits.message(crossed), crossed
    return end, message, failure


def tolerance_message(miss: Failure) -> str:
    """The message of a completed run that misses a tolerance (as
    :func:`~.simulate.judge` writes it: the sweep's summary rows use it without building
    a result; a test holds the two equal).

    Parameters
    ----------
    miss : Failure
        A tolerance criterion with its value and limit (m, rad or N).

    Returns
    -------
    str
        "out of tolerance: <kind> error <value> <unit> at t = <time> s > <limit> <unit>".
    """
    unit = {"tolerance_tracking": "m", "tolerance_angle": "rad"}.get(miss.criterion.value, "N")
    return (
        f"out of tolerance: {miss.criterion.value.split('_')[1]} error "
        f"{miss.value:.3g} {unit} at t = {miss.time_s:.6g} s > {miss.limit:.3g} {unit}"
    )
