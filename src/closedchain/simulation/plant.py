"""What a plant is: the protocol, its observation, and the integrators every plant shares.

Every plant follows MuJoCo's split of a constant model and mutable data
(:class:`Plant`): ``reset`` makes the data of a start, ``step`` advances it by one
control period of held torque rate ``u``, and ``observe`` reads an :class:`Observation`
(what the controller measures plus the object's motion and the grasp wrenches). The
torque state is the dynamic extension's integrator; it saturates at the torque limit
(:func:`saturated_torque`): clipping the *state*, not only the torque sent to the
motors, is what keeps the integrators from winding up.

Plants: :class:`~.reduced_plant.ReducedPlant` (the model's own constrained dynamics),
:class:`~.mujoco_plant.MujocoPlant` and :class:`~.pinocchio_plant.PinocchioPlant`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import casadi as ca
import numpy as np

__all__ = ["Observation", "Plant", "rk4_period", "saturated_torque"]

BACKENDS = ("casadi", "numpy")
METHODS = ("rk4", "solve_ivp")
IVP_RTOL, IVP_ATOL = 1e-10, 1e-12
#: Most right-hand side evaluations of ``solve_ivp`` in one control period (a smooth period
#: of the paper's paths takes 14, the worst seen 338): beyond it the step size has
#: collapsed at a singular configuration, and the run fails instead of hanging.
IVP_MAX_EVALUATIONS = 10_000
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
    """What a plant reports at a sample (SI units, numpy arrays).

    theta, theta_dot, torque (n_q,): all joints (rad, rad/s) and the torque state (N m,
    the applied torque); pose, pose_dot (pose size,): the object (m, rad; m/s, rad/s);
    wrenches (n_c,): each grasp's wrench of the arm on the object, stacked in grasp order
    (N, N m); closure_error: m, the largest grasp residual (0 for the reduced plant).
    """

    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    wrenches: np.ndarray
    closure_error: float = 0.0

    @property
    def position(self) -> np.ndarray:
        return self.pose[0:2]

    @property
    def velocity(self) -> np.ndarray:
        return self.pose_dot[0:2]

    @property
    def controller_state(self) -> np.ndarray:
        """x = [q, q_dot, tau] (3 n_q,) of the dynamic extension: what the controller measures."""
        return np.concatenate([self.theta, self.theta_dot, self.torque])


class Plant(Protocol):
    """A plant the sampled-data loop can drive (model constant, data mutable).

    The data returned by ``reset`` has a writable attribute ``tau`` (n_q,) N m, the
    torque state; a torque-commanding controller's torque is written there.
    """

    model: object           # the plant's Mechanism: geometry, masses, start, drawing
    torque_limit: object    # N m, one for every joint or one per joint
    reports_closure: bool   # True when the closure is enforced numerically (engines)

    def reset(self, q: np.ndarray, pose: np.ndarray, tau: np.ndarray): ...

    def step(self, data, u: np.ndarray, period: float) -> None: ...

    def observe(self, data) -> Observation: ...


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
