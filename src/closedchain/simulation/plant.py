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
from typing import TYPE_CHECKING, Protocol

import casadi as ca
import numpy as np

from ..errors import ParameterError

if TYPE_CHECKING:
    from ..model.mechanism import Mechanism

__all__ = ["Observation", "Plant", "clip_torque", "rk4_period", "saturated_torque"]

BACKENDS = ("casadi", "numpy")
METHODS = ("rk4", "solve_ivp")
IVP_RTOL, IVP_ATOL = 1e-10, 1e-12
#: Most right-hand side evaluations of ``solve_ivp`` in one control period (a smooth period
#: of the paper's paths takes 14, the worst seen 338): beyond it the step size has
#: collapsed at a singular configuration, and the run fails instead of hanging.
IVP_MAX_EVALUATIONS = 10_000
UNROLL_LIMIT = 8  # RK4 steps per period compiled as one unrolled graph


class _StepCollapse(Exception):
    """solve_ivp's right-hand side was evaluated too often in one period."""


def _torque_limit(limit, joints: int):
    values = (
        np.atleast_1d(np.asarray(limit, dtype=float))
        if not isinstance(limit, (bool, str))
        else np.array([np.nan])
    )
    if values.shape not in ((1,), (joints,)) or not np.all(np.isfinite(values)) or not np.all(values > 0):
        raise ParameterError(
            f"torque_limit = {limit!r}: expected a positive number (N m) or one per joint ({joints})"
        )
    return float(values[0]) if values.shape == (1,) else tuple(values.tolist())


def saturated_torque(tau0, u, elapsed, limit):
    """Saturating integrator: clip(tau0 + u elapsed, -limit, limit).

    Exact for a held torque rate over ``elapsed``; numpy or CasADi.

    Parameters
    ----------
    tau0 : ndarray, shape (n_q,)
        Torque state at the period's start, N m.
    u : ndarray, shape (n_q,)
        Held torque rate, N m/s.
    elapsed : float
        s.
    limit : float or ndarray, shape (n_q,)
        N m.

    Returns
    -------
    ndarray, shape (n_q,)
        N m.
    """
    return clip_torque(tau0 + u * elapsed, limit)


def clip_torque(tau, limit):
    """``clip(tau, -limit, limit)``: a commanded torque as the actuators deliver it (the
    torque-commanding laws' saturation, in :func:`~.simulate.simulate` and the compiled
    loop alike); numpy or CasADi (``fmin(fmax(tau, -limit), limit)``: the same numbers).

    Parameters
    ----------
    tau : ndarray, shape (n_q,)
        N m.
    limit : float or ndarray, shape (n_q,)
        N m.

    Returns
    -------
    ndarray, shape (n_q,)
        N m.
    """
    if isinstance(tau, np.ndarray):
        return np.clip(tau, -limit, limit)
    return ca.fmin(ca.fmax(tau, -limit), limit)


@dataclass(frozen=True)
class Observation:
    """What a plant reports at a sample (SI units, numpy arrays).

    Attributes
    ----------
    theta, theta_dot : ndarray, shape (n_q,)
        All joints, rad and rad/s.
    torque : ndarray, shape (n_q,)
        The torque state (the applied torque), N m.
    pose, pose_dot : ndarray, shape (pose_size,)
        The object: m [, rad]; m/s [, rad/s].
    wrenches : ndarray, shape (n_c,)
        Each grasp's wrench of the arm on the object, stacked in grasp order: N [, N m].
    closure_error : float
        m, the largest grasp residual (0 for the reduced plant).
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
        """Object position (2,) m."""
        return self.pose[0:2]

    @property
    def velocity(self) -> np.ndarray:
        """Object velocity (2,) m/s."""
        return self.pose_dot[0:2]

    @property
    def controller_state(self) -> np.ndarray:
        """x = [q, q_dot, tau] (3 n_q,) of the dynamic extension: what the controller measures."""
        return np.concatenate([self.theta, self.theta_dot, self.torque])


class Plant(Protocol):
    """A plant the sampled-data loop can drive (model constant, data mutable).

    The data returned by ``reset`` has a writable attribute ``tau`` (n_q,) N m, the
    torque state; a torque-commanding controller's torque is written there.

    Attributes
    ----------
    model : Mechanism
        The plant's own mechanism: geometry, masses, start, drawing.
    torque_limit : float or tuple of float
        N m, one for every joint or one per joint.
    reports_closure : bool
        True when the closure is enforced numerically (engines).
    """

    # read-only members (the plants are frozen dataclasses)
    @property
    def model(self) -> Mechanism: ...  # the plant's Mechanism: geometry, masses, start
    @property
    def torque_limit(self) -> float | tuple: ...  # N m, one for every joint or one per joint
    @property
    def reports_closure(self) -> bool: ...  # True when the closure is enforced (engines)

    def reset(self, q: np.ndarray, pose: np.ndarray, tau: np.ndarray):
        """Data of the chain at rest in a configuration.

        Parameters
        ----------
        q : ndarray, shape (n_q,)
            rad.
        pose : ndarray, shape (pose_size,)
            m [, rad].
        tau : ndarray, shape (n_q,)
            Torque state, N m.

        Returns
        -------
        object
            The plant's mutable data (with a writable ``tau``).
        """

    def step(self, data, u: np.ndarray, period: float) -> None:
        """Advance ``data`` in place by one control period of held torque rate.

        Parameters
        ----------
        data : object
            From :meth:`reset`.
        u : ndarray, shape (n_q,)
            N m/s.
        period : float
            s.
        """

    def observe(self, data) -> Observation:
        """What the plant reports at the data's state.

        Parameters
        ----------
        data : object
            From :meth:`reset`.

        Returns
        -------
        Observation
        """


def rk4_period(derivative, state, torque_at, period, substeps):
    """Classical RK4 over one control period with ``substeps`` equal steps.

    Pure arithmetic, so it runs on numpy arrays and on CasADi symbols alike.

    Parameters
    ----------
    derivative : callable
        ``derivative(state, tau)``: the mechanical right-hand side.
    state : ndarray, shape (n_state,)
        The mechanical state at the period's start.
    torque_at : callable
        ``torque_at(s)``: the torque state (n_q,) N m at ``s`` seconds after the start.
    period : float
        s.
    substeps : int

    Returns
    -------
    ndarray, shape (n_state,)
        The state at the period's end.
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
