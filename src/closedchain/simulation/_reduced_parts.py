"""The reduced plant's period integrators (private: :class:`~.reduced_plant.ReducedPlant` is the API).

One control period of held torque rate ``u`` (N m/s) from a state s = (c, c_dot): the
compiled RK4 period (:func:`rk4_period_function`: unrolled up to :data:`~.plant.UNROLL_LIMIT`
steps, a ``mapaccum`` of one step beyond) and scipy's adaptive ``solve_ivp`` (DOP853, rtol
:data:`~.plant.IVP_RTOL`, atol :data:`~.plant.IVP_ATOL`) with a bound on its evaluations
(:func:`solve_ivp_period`), so that the plant's module stays small. The plant is passed
in (its symbols, derivative and torque state are used), never imported. Units: s, m, rad,
N m.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from typing import TYPE_CHECKING

from .plant import IVP_ATOL, IVP_RTOL, UNROLL_LIMIT, _StepCollapse, rk4_period

if TYPE_CHECKING:
    from .reduced_plant import ReducedPlant


def rk4_period_function(plant: ReducedPlant, period: float, substeps: int) -> ca.Function:
    """``rk4_period(s, tau0, u) -> s`` of ``plant`` after ``period`` s in ``substeps`` RK4
    steps of its :meth:`~.reduced_plant.ReducedPlant.derivative_function`, the torque state
    its ``torque_at(tau0, u, elapsed)``. Unrolled up to :data:`~.plant.UNROLL_LIMIT` steps,
    a ``mapaccum`` of one step beyond."""
    state, tau0, u = plant._symbols()
    derivative, torque_at = plant.derivative_function(), plant.torque_at
    if substeps <= UNROLL_LIMIT:
        final = rk4_period(derivative, state, lambda s: torque_at(tau0, u, s), period, substeps)
        return ca.Function("rk4_period", [state, tau0, u], [final], {"cse": True})
    start, h = ca.SX.sym("start"), period / substeps
    one = rk4_period(derivative, state, lambda s: torque_at(tau0, u, start + s), h, 1)
    step = ca.Function("rk4_step", [state, tau0, u, start], [one], {"cse": True})
    chain = step.mapaccum("rk4_steps", substeps)
    starts = ca.DM([[i * h for i in range(substeps)]])
    return ca.Function(
        "rk4_period",
        [state, tau0, u],
        [chain(state, ca.repmat(tau0, 1, substeps), ca.repmat(u, 1, substeps), starts)[:, -1]],
    )


def solve_ivp_period(plant: ReducedPlant, state, tau, u, period: float, max_evaluations: int) -> np.ndarray:
    """``solve_ivp`` of ``plant``'s derivative over one period (s) from ``state``, the torque
    state its ``torque_at(tau, u, elapsed)``; at most ``max_evaluations`` right-hand-side evaluations
    (beyond them the step size has collapsed at a singular configuration: the run fails
    instead of hanging). Raises FloatingPointError where it gives up or fails."""
    from scipy.integrate import solve_ivp  # here: 0.3 s to import, rk4 needs none

    count = [0]

    def rhs(s, y):
        count[0] += 1
        if count[0] > max_evaluations:
            raise _StepCollapse
        return plant.derivative(y, plant.torque_at(tau, u, s))

    try:
        solution = solve_ivp(rhs, (0.0, period), state, method="DOP853", rtol=IVP_RTOL, atol=IVP_ATOL)
    except _StepCollapse:
        raise FloatingPointError(
            f"solve_ivp took more than {max_evaluations} evaluations in one control "
            "period (its step size collapsed: an arm is at or near a stretched or folded "
            "pose)"
        ) from None
    if not solution.success or not np.all(np.isfinite(solution.y[:, -1])):
        raise FloatingPointError(f"solve_ivp failed: {solution.message}")
    return solution.y[:, -1]
