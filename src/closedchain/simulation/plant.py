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

Every plant follows MuJoCo's split of a constant model and mutable data
(:class:`Plant`): ``reset`` makes the data of a start, ``step`` advances it by
one control period of held ``u``, and ``observe`` reads an :class:`Observation`
(what the controller measures plus the forces on the object).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import casadi as ca
import numpy as np

from .._checks import as_vector
from ..errors import ParameterError, UnreachableError
from ..model import FiveBar

__all__ = ["Observation", "Plant", "ReducedPlant", "ReducedPlantData", "rk4_period",
           "saturated_torque"]

BACKENDS = ("casadi", "numpy")
METHODS = ("rk4", "solve_ivp")
IVP_RTOL, IVP_ATOL = 1e-10, 1e-12
UNROLL_LIMIT = 8        # RK4 steps per period compiled as one unrolled graph


def saturated_torque(tau0, u, elapsed, limit):
    """Saturating integrator: clip(tau0 + u elapsed, -limit, limit) (4,) N m.

    Exact for a held torque rate ``u`` (4,) N m/s over ``elapsed`` s; numpy or CasADi.
    """
    if isinstance(tau0, np.ndarray):
        return np.clip(tau0 + u * elapsed, -limit, limit)
    return ca.fmin(ca.fmax(tau0 + u * elapsed, -limit), limit)


@dataclass(frozen=True)
class Observation:
    """What a plant reports at a sample (SI units).

    theta (4,) rad and theta_dot (4,) rad/s of all four joints; torque (4,) N m,
    the torque state (applied torque); position, velocity (2,) of the object;
    force_left F1 and force_right F2 (2,) N, the arms' forces on the object;
    closure_error: distance between the right tip and the object, m (0 for the
    reduced model, where the closure holds by construction).
    """

    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force_left: np.ndarray
    force_right: np.ndarray
    closure_error: float = 0.0

    @property
    def controller_state(self) -> np.ndarray:
        """x = [theta1, theta2, theta1_dot, theta2_dot, tau1..tau4] (8,) of the dynamic extension."""
        return np.concatenate([self.theta[0:2], self.theta_dot[0:2], self.torque])


class Plant(Protocol):
    """A plant the sampled-data loop can drive (model constant, data mutable).

    The data returned by ``reset`` has a writable attribute ``tau`` (4,) N m, the
    torque state; a torque-commanding controller's torque is written there.
    """

    model: "FiveBar"        # nominal geometry: initial configuration, drawing
    torque_limit: float     # N m, every joint
    reports_closure: bool   # True when the closure is enforced numerically (engines)

    def reset(self, theta_L: np.ndarray, tau: np.ndarray): ...

    def step(self, data, u: np.ndarray, period: float) -> None: ...

    def observe(self, data) -> Observation: ...


@dataclass
class ReducedPlantData:
    """Mutable data of a :class:`ReducedPlant`: s = (theta_L, theta_L_dot) (4,), tau (4,)."""

    state: np.ndarray
    tau: np.ndarray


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
    joint.  substeps: RK4 steps per control period.  method: "rk4" or
    "solve_ivp".  backend: "casadi" (compiled RK4, default) or "numpy".
    """

    model: FiveBar
    torque_limit: float = 150.0
    substeps: int = 4
    method: str = "rk4"
    backend: str = "casadi"
    reports_closure = False
    _compiled: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        limit = self.torque_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ParameterError(f"torque_limit = {limit!r}: expected a positive number (N m)")
        object.__setattr__(self, "torque_limit", float(limit))
        if self.backend not in BACKENDS:
            raise ParameterError(f"backend = {self.backend!r}: expected one of {', '.join(BACKENDS)}")
        if self.method not in METHODS:
            raise ParameterError(f"method = {self.method!r}: expected one of {', '.join(METHODS)}")
        substeps = self.substeps
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ParameterError(f"rk4_substeps = {substeps!r}: expected a positive integer")

    def derivative(self, state, tau):
        """s' = (theta_dot, A tau + B) (4,) for s (4,) and tau (4,), eq. (4)."""
        theta, theta_dot = state[0:2], state[2:4]
        acceleration = self.model.joint_acceleration(theta, theta_dot, tau)
        if isinstance(state, np.ndarray):
            return np.concatenate([theta_dot, acceleration])
        return ca.vertcat(theta_dot, acceleration)

    def torque_at(self, tau0, u, elapsed):
        """Torque state after ``elapsed`` s of held ``u``: see :func:`saturated_torque`."""
        return saturated_torque(tau0, u, elapsed, self.torque_limit)

    def _rk4_function(self, period: float, substeps: int) -> ca.Function:
        """One compiled call for a control period: unrolled for a few RK4 steps, a
        CasADi ``mapaccum`` of one step beyond :data:`UNROLL_LIMIT` (building a long
        unrolled graph would cost more than it saves)."""
        key = (period, substeps)
        if key not in self._compiled:
            state, tau0, u = ca.SX.sym("s", 4), ca.SX.sym("tau", 4), ca.SX.sym("u", 4)
            if substeps <= UNROLL_LIMIT:
                final = rk4_period(self.derivative, state, lambda s: self.torque_at(tau0, u, s),
                                   period, substeps)
                self._compiled[key] = ca.Function("rk4_period", [state, tau0, u], [final])
            else:
                start, h = ca.SX.sym("start"), period / substeps
                one = rk4_period(self.derivative, state,
                                 lambda s: self.torque_at(tau0, u, start + s), h, 1)
                step = ca.Function("rk4_step", [state, tau0, u, start], [one])
                chain = step.mapaccum("rk4_steps", substeps)
                starts = ca.DM([[i * h for i in range(substeps)]])
                self._compiled[key] = ca.Function(
                    "rk4_period", [state, tau0, u],
                    [chain(state, ca.repmat(tau0, 1, substeps), ca.repmat(u, 1, substeps),
                           starts)[:, -1]])
        return self._compiled[key]

    def advance(self, state, tau, u, period: float):
        """State after one control period of held ``u``: returns (s (4,), tau (4,)).

        state (4,) rad, rad/s; tau (4,) N m; u (4,) N m/s; period s.
        """
        state = as_vector(state, 4, "plant state")
        tau = as_vector(tau, 4, "torque state")
        u = as_vector(u, 4, "u")
        if self.method == "rk4":
            if self.backend == "casadi":
                final = np.asarray(self._rk4_function(period, self.substeps)(state, tau, u)).ravel()
            else:
                final = rk4_period(self.derivative, state,
                                   lambda s: self.torque_at(tau, u, s), period, self.substeps)
        else:
            from scipy.integrate import solve_ivp  # here: 0.3 s to import, rk4 needs none
            solution = solve_ivp(
                lambda s, y: self.derivative(y, self.torque_at(tau, u, s)),
                (0.0, period), state, method="DOP853", rtol=IVP_RTOL, atol=IVP_ATOL)
            if not solution.success:
                raise FloatingPointError(f"solve_ivp failed: {solution.message}")
            final = solution.y[:, -1]
        return final, self.torque_at(tau, u, period)

    # ------------------------------------------------------------ Plant protocol
    def reset(self, theta_L, tau) -> ReducedPlantData:
        """Data of the object at rest with left-arm angles ``theta_L`` (2,) and torques ``tau`` (4,)."""
        theta_L = as_vector(theta_L, 2, "theta_L")
        return ReducedPlantData(np.concatenate([theta_L, np.zeros(2)]),
                                as_vector(tau, 4, "tau").copy())

    def step(self, data: ReducedPlantData, u, period: float) -> None:
        """Advance ``data`` by one control period of held ``u`` (4,) N m/s."""
        data.state, data.tau = self.advance(data.state, data.tau, u, period)

    def outputs(self, state, tau):
        """(theta_R, theta_R_dot, p, p_dot, F1, F2), each (2,): what observe reports, for a
        mechanical state (4,) and torques (4,); numpy or CasADi (the compiled loops use it)."""
        model = self.model
        theta_L, theta_L_dot = state[0:2], state[2:4]
        force_left, force_right = model.arm_forces(theta_L, tau)
        return (model.right_angles(theta_L), model.right_rates(theta_L, theta_L_dot),
                model.object_position(theta_L), model.object_velocity(theta_L, theta_L_dot),
                force_left, force_right)

    def _outputs_function(self) -> ca.Function:
        if "outputs" not in self._compiled:
            state, tau = ca.SX.sym("s", 4), ca.SX.sym("tau", 4)
            self._compiled["outputs"] = ca.Function("outputs", [state, tau],
                                                    [ca.vertcat(*self.outputs(state, tau))])
        return self._compiled["outputs"]

    def observe(self, data: ReducedPlantData) -> Observation:
        """Joint angles and rates of both arms, object motion and F1, F2 = Gamma^-T tau."""
        state, tau = data.state, data.tau
        if not np.all(np.isfinite(state)):
            raise FloatingPointError(
                "the plant state became non-finite during the last control period (an arm "
                "passed a stretched or folded pose between samples)")
        if self.backend == "casadi":
            values = np.split(self._outputs_function()(state, tau).full().ravel(), 6)
        if self.backend != "casadi" or not all(np.all(np.isfinite(v)) for v in values):
            try:   # numpy path: the closure check names the point and the reach
                values = self.outputs(state, tau)
            except UnreachableError as error:
                raise UnreachableError(f"the plant left the closure: {error}") from None
        theta_R, theta_R_dot, position, velocity, force_left, force_right = values
        return Observation(
            theta=np.concatenate([state[0:2], theta_R]),
            theta_dot=np.concatenate([state[2:4], theta_R_dot]),
            torque=tau.copy(), position=position, velocity=velocity,
            force_left=force_left, force_right=force_right)
