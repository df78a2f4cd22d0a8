"""Sampled-data closed loop of any chain: controller every control period, plant in between.

:func:`simulate` is the one entry point, for any plant and any controller. Each
control period it observes the plant, evaluates the controller once and holds its
command (zero-order hold): a torque rate u integrated by the plant's saturating torque
states, or a torque that replaces the torque state (clipped at the limit). An optional
pure input delay applies each command ``input_delay`` s after it was computed (before the
first command arrives, the start torques are held). Failures (singular configuration, an
object leaving the reach of an arm, a non-finite state) end the run early and are
carried in the result's ``status`` and ``message``: the arrays then hold the samples
before the failure. Ctrl-C (KeyboardInterrupt) during the run ends it the same way, with
status INTERRUPTED.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from .._checks import as_vector, has_methods, positive, sample_count
from ..errors import ClosedChainError, ParameterError, is_interrupt
from ..model.internal import internal_matrix, internal_names
from ..model.statics import assemble, static_torques
from ._delay import delay_periods, delay_split, noise_rows
from ._simulate_parts import _FIELDS, _apply, _stack
from .limits import Criterion, Failure, RunLimits
from .result import RunLayout, RunStatus, SimulationResult, force_error, tracking_error

__all__ = ["INITIAL_TORQUES", "delay_periods", "judge", "simulate", "start_state", "start_torques"]

INITIAL_TORQUES = ("equilibrium", "zero")


def _definition(controller, mechanism):
    from ..control.outputs import _default_internal

    definition = getattr(controller, "internal_forces", None)
    return definition if definition is not None else _default_internal(mechanism)


def start_torques(plant, controller, q, pose, choice="equilibrium") -> np.ndarray:
    """Torque state at the start, the chain at rest at (q, pose).

    Parameters
    ----------
    plant : Plant
    controller : Controller
    q : ndarray, shape (n_q,)
        rad.
    pose : ndarray, shape (pose_size,)
        m [, rad].
    choice : str or array_like, shape (n_q,)
        "equilibrium" (the static torques of the PLANT's model holding the object with the
        controller's internal set-point at t = 0), "zero", or the torques, N m.

    Returns
    -------
    ndarray, shape (n_q,)
        N m.

    Raises
    ------
    ParameterError
        An unknown choice, or torques over the torque limit (names the joint).
    SingularConfigurationError
        "equilibrium" at a singular configuration.
    """
    mechanism = plant.model
    n = mechanism.joint_count
    if isinstance(choice, str):
        if choice == "equilibrium":
            force_d, _ = controller.force_setpoint(0.0)
            tau = static_torques(mechanism, q, pose, force_d, _definition(controller, mechanism))
        elif choice == "zero":
            tau = np.zeros(n)
        else:
            raise ParameterError(
                f"initial_torques = {choice!r}: expected "
                f"{' or '.join(map(repr, INITIAL_TORQUES))} or {n} torques (N m)"
            )
    else:
        tau = as_vector(choice, n, "initial_torques")
    limits = np.asarray(plant.torque_limit, dtype=float)  # a number or (n,): broadcast
    worst = int(np.argmax(np.abs(tau) / limits))
    limit = float(limits) if limits.ndim == 0 else float(limits[worst])
    if abs(tau[worst]) > limit:
        raise ParameterError(
            f"initial torque tau{worst + 1} = {tau[worst]:.6g} N m exceeds torque_limit "
            f"{limit:.6g} N m: the actuators cannot hold the object at the start"
        )
    return tau


def start_state(plant, controller, initial_pose, *, self_motion=(), initial_torques="equilibrium"):
    """A start at rest with the object at a pose.

    Parameters
    ----------
    plant : Plant
    controller : Controller
    initial_pose : array_like, shape (pose_size,)
        m [, rad].
    self_motion : array_like, shape (n_self,)
        Self-motion joint angles, rad.
    initial_torques : str or array_like, shape (n_q,)
        See :func:`start_torques`.

    Returns
    -------
    q : ndarray, shape (n_q,)
        rad.
    pose : ndarray, shape (pose_size,)
        m [, rad].
    tau : ndarray, shape (n_q,)
        N m.

    Raises
    ------
    UnreachableError
        An arm cannot reach its grasp point.
    ParameterError
        See :func:`start_torques`.
    """
    q, pose = assemble(plant.model, initial_pose, self_motion, what="initial_position")
    return q, pose, start_torques(plant, controller, q, pose, initial_torques)


def simulate(
    plant,
    controller,
    *,
    initial_position,
    duration: float,
    control_period: float = 1e-3,
    initial_torques="equilibrium",
    self_motion=(),
    input_delay: float = 0.0,
    limits: RunLimits | None = None,
    measurement_noise=None,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Run the closed loop from rest (see the module docstring).

    Parameters
    ----------
    plant : Plant
    controller : Controller
    initial_position : array_like, shape (pose_size,)
        The object's start pose: m [, rad] (3 values for a rigid object).
    duration : float
        s.
    control_period : float
        s between controller evaluations (zero-order hold).
    initial_torques : str or array_like, shape (n_q,)
        See :func:`start_torques`.
    self_motion : array_like, shape (n_self,)
        Start angles of the self-motion joints, rad.
    input_delay : float
        s (>= 0) between computing a command and applying it.
    limits : RunLimits, optional
        The failure and tolerance criteria (:class:`~.limits.RunLimits`; default its
        defaults).
    measurement_noise : array_like, shape (samples, 2 n_q), optional
        rad, rad/s; at least one row per control sample (``duration / control_period +
        1``), added to the measured joint angles and rates the controller sees at each
        sample (:class:`~.noise.SensorNoise` draws one; the plant stays noise-free).
    progress : callable, optional
        ``progress(done, total)`` in control samples.

    Returns
    -------
    SimulationResult
        A failure during the run (and Ctrl-C: status "interrupted") ends it early; the
        arrays then hold the samples before it.

    Raises
    ------
    ParameterError
        Before the run: a plant or controller without the protocol's methods (or the two
        swapped), a duration that is not a whole number of control periods or longer than
        :data:`~closedchain._checks.MAX_SAMPLES` samples, an ``input_delay`` not shorter
        than the duration, bad noise.
    UnreachableError
        An unreachable start (before the run).
    SingularConfigurationError
        A singular start (before the run).
    """
    if callable(getattr(plant, "evaluate", None)) and callable(getattr(controller, "reset", None)):
        raise ParameterError(
            f"plant = a {type(plant).__name__}, controller = a "
            f"{type(controller).__name__}: swapped (simulate(plant, controller))"
        )
    has_methods(plant, ("reset", "step", "observe"), "plant", "a Plant (reset, step, observe)")
    has_methods(
        controller, ("evaluate", "force_setpoint"), "controller", "a Controller (evaluate, force_setpoint)"
    )
    duration = positive(duration, "duration", "s")
    control_period = positive(control_period, "control_period", "s")
    if control_period > duration:
        raise ParameterError(
            f"control_period = {control_period:g} s: expected at most the duration {duration:g} s"
        )
    steps = sample_count(duration, control_period)
    whole, remainder = delay_split(input_delay, duration, control_period)
    mechanism = plant.model
    n = mechanism.joint_count
    measurement_noise = noise_rows(measurement_noise, steps, n)
    q0, pose0, tau = start_state(
        plant, controller, initial_position, self_motion=self_motion, initial_torques=initial_torques
    )
    controller.evaluate(0.0, np.concatenate([q0, np.zeros(n), tau]))  # a singular start raises
    # A controller with a state (integrators, estimates) gets its memory here and carries it
    # from sample to sample (ControlOutput.memory), as the plant carries its own data.
    memory = (
        controller.initial_memory(
            np.concatenate([q0, np.zeros(n), tau]),
            torque_limit=plant.torque_limit,
            control_period=control_period,
        )
        if callable(getattr(controller, "initial_memory", None))
        else None
    )
    memories = []
    data = plant.reset(q0, pose0, tau)
    definition = _definition(controller, mechanism)
    layout = RunLayout.of(mechanism, internal_names(mechanism, definition))
    # A delay of whole periods shifts the commands; the remainder splits each period in two.
    queue = [("u", np.zeros(n))] * (whole + 1)  # the command in force, then the pending
    rows: dict[str, list] = {key: [] for key in _FIELDS}
    status, message, t, failure = RunStatus.SUCCESS, "", 0.0, None
    limits = limits if limits is not None else RunLimits()
    size = mechanism.object.pose_size
    try:
        for k in range(steps + 1):
            t = k * control_period
            try:
                seen = plant.observe(data)
            except (ClosedChainError, FloatingPointError) as error:
                status, message = RunStatus.FAILED, f"t = {t:.6g} s: {error}"
                failure = Failure(Criterion.of_error(error), t)
                break
            try:
                measured = seen.controller_state
                if measurement_noise is not None:
                    measured = measured.copy()
                    measured[: 2 * n] += measurement_noise[k]
                output = (
                    controller.evaluate(t, measured)
                    if memory is None
                    else controller.evaluate(t, measured, memory)
                )  # its errors name t
            except ClosedChainError as error:
                status, message, failure = RunStatus.FAILED, str(error), Failure(Criterion.of_error(error), t)
                break
            jet = output.reference.pose_jet(size)
            rate = output.u if output.u is not None else np.zeros(n)
            internal = internal_matrix(mechanism, definition, seen.pose) @ seen.wrenches
            controlled = (
                np.ones(len(internal), bool)
                if output.force_controlled is None
                else np.asarray(output.force_controlled, bool)
            )
            failure = limits.sample_failure(
                mechanism,
                t,
                seen.theta,
                seen.closure_error,
                float(tracking_error(seen.pose[0:2], jet[0][0:2])),
                float(force_error(internal, output.force_desired, controlled)),
            )
            if failure is not None:
                status, message = RunStatus.FAILED, limits.message(failure)
                break
            for key, value in (
                ("time", t),
                ("pose", seen.pose),
                ("pose_desired", jet[0]),
                ("pose_rate", seen.pose_dot),
                ("pose_rate_desired", jet[1]),
                ("theta", seen.theta),
                ("theta_dot", seen.theta_dot),
                ("torque", seen.torque),
                ("torque_rate", rate),
                ("wrenches", seen.wrenches),
                ("internal", internal),
                ("internal_desired", output.force_desired),
                ("condition_number", output.condition_number),
                ("closure_error", seen.closure_error),
                ("internal_controlled", controlled),
            ):
                rows[key].append(value)
            if memory is not None:
                memory = output.memory
                memories.append(memory)
            if progress is not None:
                progress(k + 1, steps + 1)
            if k == steps:
                break
            queue.append(("u", output.u) if output.u is not None else ("torque", output.torque))
            try:
                if remainder > 0.0:
                    _apply(plant, data, queue[0], remainder)
                    queue.pop(0)
                    _apply(plant, data, queue[0], control_period - remainder)
                else:
                    queue.pop(0)
                    _apply(plant, data, queue[0], control_period)
            except (ClosedChainError, FloatingPointError) as error:  # solve_ivp's bound
                status, message = RunStatus.FAILED, f"t = {t + control_period:.6g} s: {error}"
                failure = Failure(Criterion.of_error(error), t + control_period)
                break
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        if not is_interrupt(error):
            raise
        status, message = RunStatus.INTERRUPTED, f"interrupted (Ctrl-C) at t = {t:.6g} s"
        kept = min(len(value) for value in rows.values())  # a sample cut mid-way
        rows = {key: value[:kept] for key, value in rows.items()}
    arrays = {key: _stack(value, key, n, size, layout) for key, value in rows.items()}
    result = SimulationResult(
        **arrays,
        layout=layout,
        torque_limit=plant.torque_limit,
        control_period=control_period,
        reports_closure=plant.reports_closure,
        status=status,
        message=message,
        failure=failure,
        controller_memory=tuple(memories[: len(arrays["time"])]),
    )
    return judge(result, limits)


def judge(result: SimulationResult, limits: RunLimits) -> SimulationResult:
    """Mark a completed run that misses a tolerance as OUT_OF_TOLERANCE.

    The same rule for every loop, reference or compiled.

    Parameters
    ----------
    result : SimulationResult
    limits : RunLimits

    Returns
    -------
    SimulationResult
        ``result`` itself, or a copy with status OUT_OF_TOLERANCE and a message naming the
        error, its value and time, and the limit.
    """
    if result.status != RunStatus.SUCCESS:
        return result
    miss = limits.tolerance_miss(result.time, result.position_error, result.angle_error, result.force_error)
    if miss is None:
        return result
    unit = {"tolerance_tracking": "m", "tolerance_angle": "rad"}.get(miss.criterion.value, "N")
    message = (
        f"out of tolerance: {miss.criterion.value.split('_')[1]} error "
        f"{miss.value:.3g} {unit} at t = {miss.time_s:.6g} s > {miss.limit:.3g} {unit}"
    )
    return dataclasses.replace(result, status=RunStatus.OUT_OF_TOLERANCE, message=message, failure=miss)
