"""Sampled-data closed loop: controller every control period, plant in between.

:func:`simulate` is the one entry point, for any :class:`~.plant.Plant` and any
:class:`~closedchain.control.Controller`. Each control period it observes the
plant, evaluates the controller once and holds its command (zero-order hold):
a torque rate u integrated by the plant's saturating torque states, or a torque
that replaces the torque state (clipped at the limit). An optional pure input
delay applies each command ``input_delay`` s after it was computed (before the
first command arrives, the initial torques are held). Failures (singular
configuration, an object leaving the reach of an arm, a non-finite state) end
the run early and are carried in the result's ``status`` and ``message``: the
arrays then hold the samples before the failure.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .._checks import as_vector, positive
from ..control import Controller
from ..errors import ClosedChainError, ParameterError
from .plant import Plant
from .result import SimulationResult

__all__ = ["simulate", "starting_torques"]

INITIAL_TORQUES = ("equilibrium", "zero")
_FIELDS = ("time", "position", "position_desired", "velocity", "velocity_desired", "theta",
           "theta_dot", "torque", "torque_rate", "force_left", "force_right", "interaction_force",
           "interaction_force_desired", "condition_number", "closure_error")


def starting_torques(plant: Plant, controller: Controller, theta_L,
                    choice="equilibrium") -> np.ndarray:
    """Torque state (4,) N m at the start, object at rest with left-arm angles ``theta_L``.

    choice: "equilibrium" (the static torques of the plant's model holding the
    object with F_I = the set-point at t = 0), "zero", or an array (4,) N m.
    Raises when the torques exceed the torque limit.
    """
    if isinstance(choice, str):
        if choice == "equilibrium":
            force_d, _ = controller.force_setpoint(0.0)
            tau = plant.model.equilibrium_torques(theta_L, force_d)
        elif choice == "zero":
            tau = np.zeros(4)
        else:
            raise ParameterError(f"initial_torques = {choice!r}: expected "
                                 f"{' or '.join(map(repr, INITIAL_TORQUES))} or four torques (N m)")
    else:
        tau = as_vector(choice, 4, "initial_torques")
    worst = int(np.argmax(np.abs(tau)))
    if abs(tau[worst]) > plant.torque_limit:
        raise ParameterError(
            f"initial torque tau{worst + 1} = {tau[worst]:.6g} N m exceeds torque_limit "
            f"{plant.torque_limit:.6g} N m: the actuators cannot hold the object at the start")
    return tau


def simulate(plant: Plant, controller: Controller, *, initial_position, duration: float,
             control_period: float = 1e-3, initial_torques="equilibrium", input_delay: float = 0.0,
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Run the closed loop from rest at ``initial_position`` (2,) m for ``duration`` s.

    control_period: s between controller evaluations (zero-order hold).
    initial_torques: see :func:`starting_torques`.
    input_delay: s (>= 0) between computing a command and applying it.
    progress: optional callback ``progress(done, total)`` in control samples.
    Bad arguments (and an unreachable or singular start) raise before the run.
    """
    duration = positive(duration, "duration", "s")
    control_period = positive(control_period, "control_period", "s")
    if control_period > duration:
        raise ParameterError(
            f"control_period = {control_period:g} s: expected at most the duration {duration:g} s")
    if isinstance(input_delay, bool) or not (np.isfinite(input_delay) and input_delay >= 0):
        raise ParameterError(f"input_delay = {input_delay!r}: expected a non-negative number (s)")
    theta = plant.model.inverse_kinematics(as_vector(initial_position, 2, "initial_position"))
    tau = starting_torques(plant, controller, theta[0:2], initial_torques)
    controller.evaluate(0.0, np.concatenate([theta[0:2], np.zeros(2), tau]))  # singular start
    data = plant.reset(theta[0:2], tau)
    steps = int(round(duration / control_period))
    # A delay of whole periods shifts the commands; the remainder splits each period in two.
    whole, remainder = divmod(float(input_delay), control_period)
    if control_period - remainder < 1e-12 * control_period:
        whole, remainder = whole + 1, 0.0
    queue = [("u", np.zeros(4))] * (int(whole) + 1)   # the command in force, then the pending
    rows: dict[str, list] = {key: [] for key in _FIELDS}
    status, message = "success", ""
    for k in range(steps + 1):
        t = k * control_period
        try:
            seen = plant.observe(data)
        except (ClosedChainError, FloatingPointError) as error:
            status, message = "failed", f"t = {t:.6g} s: {error}"
            break
        try:
            output = controller.evaluate(t, seen.controller_state)   # its errors name t
        except ClosedChainError as error:
            status, message = "failed", str(error)
            break
        rate = output.u if output.u is not None else np.zeros(4)
        for key, value in (
            ("time", t), ("position", seen.position), ("position_desired", output.reference.position),
            ("velocity", seen.velocity), ("velocity_desired", output.reference.velocity),
            ("theta", seen.theta), ("theta_dot", seen.theta_dot), ("torque", seen.torque),
            ("torque_rate", rate), ("force_left", seen.force_left),
            ("force_right", seen.force_right),
            ("interaction_force", seen.force_left - seen.force_right),
            ("interaction_force_desired", output.force_desired),
            ("condition_number", output.condition_number), ("closure_error", seen.closure_error),
        ):
            rows[key].append(value)
        if progress is not None:
            progress(k + 1, steps + 1)
        if k == steps:
            break
        queue.append(("u", output.u) if output.u is not None else ("torque", output.torque))
        if remainder > 0.0:
            _apply(plant, data, queue[0], remainder)
            queue.pop(0)
            _apply(plant, data, queue[0], control_period - remainder)
        else:
            queue.pop(0)
            _apply(plant, data, queue[0], control_period)
    arrays = {key: np.array(value) for key, value in rows.items()}
    return SimulationResult(**arrays, torque_limit=plant.torque_limit,
                            control_period=control_period, reports_closure=plant.reports_closure,
                            status=status, message=message)


def _apply(plant: Plant, data, command: tuple[str, np.ndarray], duration: float) -> None:
    """Step ``plant`` for ``duration`` s under a torque-rate or a torque command."""
    kind, value = command
    if kind == "torque":
        data.tau = np.clip(np.asarray(value, float), -plant.torque_limit, plant.torque_limit)
        value = np.zeros(4)
    plant.step(data, value, duration)
