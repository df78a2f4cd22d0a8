"""The reduced closed-chain plant with saturating torque integrators.

The plant has its OWN :class:`~closedchain.model.FiveBar` (its object mass may
differ from the controller's nominal one). Its state is the mechanical state
``s = (theta1, theta2, theta1_dot, theta2_dot)`` (4,) plus the torque state
``tau`` (4,) N m, the integrators of the dynamic extension. The input is the
torque rate ``u`` (4,) N m/s, held constant over a control period (zero-order
hold). The torque state saturates at +/- ``torque_limit``: for a held ``u`` it
is exactly ``tau(t_k + s) = clip(tau_k + u s, -limit, limit)`` (the integrator
stops at the limit and leaves it as soon as ``u`` points back inside). Clipping
the state, not only the torque sent to the motors, is what keeps the
integrators from winding up.

Integration of ``s' = (theta_dot, A tau(t) + B)`` (eq. (4)) over one control
period: fixed-step RK4 with ``substeps`` steps, or scipy's adaptive
``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12) as a continuous-time reference.
With ``backend="casadi"`` the RK4 period is one compiled CasADi function made
from the same model equations; ``backend="numpy"`` evaluates them directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from .._checks import as_vector
from ..errors import ParameterError
from ..model import FiveBar

__all__ = ["ReducedPlant", "rk4_period"]

BACKENDS = ("casadi", "numpy")
METHODS = ("rk4", "solve_ivp")
IVP_RTOL, IVP_ATOL = 1e-10, 1e-12


def rk4_period(derivative, state, torque_at, period, substeps):
    """Classical RK4 over one control period with ``substeps`` equal steps.

    ``derivative(state, tau)`` is the mechanical right-hand side, ``torque_at(s)``
    the torque state at time ``s`` after the period's start. Pure arithmetic,
    so it runs on numpy arrays and on CasADi symbols alike.
    """
    h = period / substeps
    for i in range(substeps):
        s0 = i * h
        k1 = derivative(state, torque_at(s0))
        k2 = derivative(state + 0.5 * h * k1, torque_at(s0 + 0.5 * h))
        k3 = derivative(state + 0.5 * h * k2, torque_at(s0 + 0.5 * h))
        k4 = derivative(state + h * k3, torque_at(s0 + h))
        state = state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return state


@dataclass(frozen=True)
class ReducedPlant:
    """Massless-link five-bar plant of eq. (4) with saturating torque states.

    model: the plant's own parameters.  torque_limit: N m, the same on every
    joint (``inf`` for none).  backend: "casadi" (compiled RK4, default) or "numpy".
    """

    model: FiveBar
    torque_limit: float = 150.0
    backend: str = "casadi"
    _compiled: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        limit = self.torque_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ParameterError(f"torque_limit = {limit!r}: expected a positive number (N m)")
        object.__setattr__(self, "torque_limit", float(limit))
        if self.backend not in BACKENDS:
            raise ParameterError(f"backend = {self.backend!r}: expected one of {', '.join(BACKENDS)}")

    def derivative(self, state, tau):
        """s' = (theta_dot, A tau + B) (4,) for s (4,) and tau (4,), eq. (4)."""
        theta, theta_dot = state[0:2], state[2:4]
        acceleration = self.model.joint_acceleration(theta, theta_dot, tau)
        if isinstance(state, np.ndarray):
            return np.concatenate([theta_dot, acceleration])
        return ca.vertcat(theta_dot, acceleration)

    def torque_at(self, tau0, u, elapsed):
        """Saturating integrator: clip(tau0 + u elapsed, -limit, limit) (4,) N m."""
        if isinstance(tau0, np.ndarray):
            return np.clip(tau0 + u * elapsed, -self.torque_limit, self.torque_limit)
        raw = tau0 + u * elapsed
        return ca.fmin(ca.fmax(raw, -self.torque_limit), self.torque_limit)

    def _rk4_function(self, period: float, substeps: int) -> ca.Function:
        key = (period, substeps)
        if key not in self._compiled:
            state, tau0, u = ca.SX.sym("s", 4), ca.SX.sym("tau", 4), ca.SX.sym("u", 4)
            final = rk4_period(self.derivative, state, lambda s: self.torque_at(tau0, u, s),
                               period, substeps)
            self._compiled[key] = ca.Function("rk4_period", [state, tau0, u], [final])
        return self._compiled[key]

    def advance(self, state, tau, u, period: float, *, substeps: int = 4, method: str = "rk4"):
        """State after one control period of held ``u``: returns (s (4,), tau (4,)).

        state (4,) rad, rad/s; tau (4,) N m; u (4,) N m/s; period s.
        """
        state = as_vector(state, 4, "plant state")
        tau = as_vector(tau, 4, "torque state")
        u = as_vector(u, 4, "u")
        if method == "rk4":
            if self.backend == "casadi":
                final = np.asarray(self._rk4_function(period, substeps)(state, tau, u)).ravel()
            else:
                final = rk4_period(self.derivative, state,
                                   lambda s: self.torque_at(tau, u, s), period, substeps)
        elif method == "solve_ivp":
            solution = solve_ivp(
                lambda s, y: self.derivative(y, self.torque_at(tau, u, s)),
                (0.0, period), state, method="DOP853", rtol=IVP_RTOL, atol=IVP_ATOL)
            if not solution.success:
                raise RuntimeError(f"solve_ivp failed: {solution.message}")
            final = solution.y[:, -1]
        else:
            raise ParameterError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
        return final, self.torque_at(tau, u, period)
