"""Sampled-data closed loop: controller every control period, plant in between.

:func:`simulate` is the one entry point. Each control period it reads the
plant state, evaluates the controller once, holds the torque rate u (zero-order
hold) and advances the plant (RK4 or solve_ivp, see :mod:`.plant`). Failures
(singular configuration, an object leaving the reach of an arm, a non-finite
state) end the run early and are carried in the result's ``status`` and
``message``: the arrays then hold the samples before the failure.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .._checks import as_vector, positive
from ..control import TrajectoryForceController
from ..errors import ClosedChainError, ParameterError, UnreachableError
from .plant import ReducedPlant
from .result import SimulationResult

__all__ = ["simulate", "initial_state"]

INITIAL_TORQUES = ("equilibrium", "zero")


def initial_state(plant: ReducedPlant, controller: TrajectoryForceController,
                  initial_position, initial_torques="equilibrium") -> tuple[np.ndarray, np.ndarray]:
    """Object at rest at ``initial_position`` (2,) m; returns (s (4,), tau (4,)).

    initial_torques: "equilibrium" (the plant's static torques holding the
    object with F_I = the set-point at t = 0), "zero", or an array (4,) N m.
    Raises when the start is unreachable or singular, or when the torques
    exceed the torque limit.
    """
    theta = plant.model.inverse_kinematics(as_vector(initial_position, 2, "initial_position"))
    state = np.concatenate([theta[0:2], np.zeros(2)])
    if isinstance(initial_torques, str):
        if initial_torques == "equilibrium":
            force_d, _ = controller.force_setpoint(0.0)
            tau = plant.model.equilibrium_torques(theta[0:2], force_d)
        elif initial_torques == "zero":
            tau = np.zeros(4)
        else:
            raise ParameterError(f"initial_torques = {initial_torques!r}: expected "
                                 f"{' or '.join(map(repr, INITIAL_TORQUES))} or four torques (N m)")
    else:
        tau = as_vector(initial_torques, 4, "initial_torques")
    worst = int(np.argmax(np.abs(tau)))
    if abs(tau[worst]) > plant.torque_limit:
        raise ParameterError(
            f"initial torque tau{worst + 1} = {tau[worst]:.6g} N m exceeds torque_limit "
            f"{plant.torque_limit:.6g} N m: the actuators cannot hold the object at the start")
    return state, tau


def simulate(plant: ReducedPlant, controller: TrajectoryForceController, *, initial_position,
             duration: float, control_period: float = 1e-3, initial_torques="equilibrium",
             rk4_substeps: int = 4, method: str = "rk4",
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Run the closed loop from rest at ``initial_position`` (2,) m for ``duration`` s.

    control_period: s between controller evaluations (zero-order hold).
    rk4_substeps: RK4 steps per control period.  method: "rk4" or "solve_ivp".
    progress: optional callback ``progress(done, total)`` in control samples.
    Bad arguments (and an unreachable or singular start) raise before the run.
    """
    duration = positive(duration, "duration", "s")
    control_period = positive(control_period, "control_period", "s")
    if control_period > duration:
        raise ParameterError(
            f"control_period = {control_period:g} s: expected at most the duration {duration:g} s")
    if isinstance(rk4_substeps, bool) or not isinstance(rk4_substeps, int) or rk4_substeps < 1:
        raise ParameterError(f"rk4_substeps = {rk4_substeps!r}: expected a positive integer")
    state, tau = initial_state(plant, controller, initial_position, initial_torques)
    controller.evaluate(0.0, np.concatenate([state, tau]))  # singular start fails here, before the run
    steps = int(round(duration / control_period))
    model = plant.model
    rows: dict[str, list] = {key: [] for key in (
        "time", "position", "position_desired", "velocity", "velocity_desired", "theta",
        "theta_dot", "torque", "torque_rate", "force_left", "force_right", "interaction_force",
        "interaction_force_desired", "condition_number")}
    status, message = "success", ""
    for k in range(steps + 1):
        t = k * control_period
        try:
            if not np.all(np.isfinite(state)):
                raise FloatingPointError(
                    f"t = {t:.6g} s: the plant state became non-finite during the last control "
                    "period (an arm passed a stretched or folded pose between samples)")
            try:
                theta_right = model.right_angles(state[0:2])   # the closure still exists?
            except UnreachableError as error:
                raise UnreachableError(f"t = {t:.6g} s: the plant left the closure: {error}") from None
            output = controller.evaluate(t, np.concatenate([state, tau]))
            force_left, force_right = model.arm_forces(state[0:2], tau)
        except (ClosedChainError, FloatingPointError) as error:
            status, message = "failed", str(error)
            break
        rows["time"].append(t)
        rows["position"].append(model.object_position(state[0:2]))
        rows["position_desired"].append(output.reference.position)
        rows["velocity"].append(model.object_velocity(state[0:2], state[2:4]))
        rows["velocity_desired"].append(output.reference.velocity)
        rows["theta"].append(np.concatenate([state[0:2], theta_right]))
        rows["theta_dot"].append(state[2:4].copy())
        rows["torque"].append(tau.copy())
        rows["torque_rate"].append(output.u)
        rows["force_left"].append(force_left)
        rows["force_right"].append(force_right)
        rows["interaction_force"].append(force_left - force_right)
        rows["interaction_force_desired"].append(output.force_desired)
        rows["condition_number"].append(output.condition_number)
        if progress is not None:
            progress(k + 1, steps + 1)
        if k < steps:
            state, tau = plant.advance(state, tau, output.u, control_period,
                                       substeps=rk4_substeps, method=method)
    arrays = {key: np.array(value) for key, value in rows.items()}
    return SimulationResult(**arrays, torque_limit=plant.torque_limit,
                            control_period=control_period, status=status, message=message)
