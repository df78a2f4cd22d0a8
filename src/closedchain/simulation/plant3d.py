"""The reduced plant of a 3-D chain and its closed loop (issue 10, step 3).

:class:`ReducedPlant3D` has its OWN :class:`~closedchain.model.Mechanism3D`. Its state is
``s = (q, q_dot)`` (2 n,): every joint (the object follows from the anchor grasp,
:mod:`closedchain.model.closure3d`), so unlike the planar reduced plant (chart coordinates,
closure by construction) the other grasps' closure is kept by the dynamics and can drift
under integration. The drift is held by Baumgarte's terms of
:func:`~closedchain.model.dynamics3d.constrained_dynamics_3d`: ``e'' + kd e' + kp e = 0``
per grasp, default ``(kp, kd) = (400 1/s^2, 40 1/s)`` (a double pole at -20 1/s; they act
only off the closure: on it the dynamics are the exact KKT solution). The torque state
(n,) N m is the dynamic extension's integrator, driven by the torque rate u held over a
control period (zero-order hold) and saturating at the torque limit
(:func:`~.plant.saturated_torque`); the period is integrated by ``substeps`` RK4 steps
(:func:`~.plant.rk4_period`, one compiled CasADi function of the model's equations).

:func:`simulate_3d` (:mod:`.loop3d`, re-exported here) runs its closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._checks import as_vector, positive_integer
from ..model.closure3d import _closure, _object_state, tip_terms
from ..model.dynamics3d import dynamics_graph
from ..model._numeric import FastFunction
from ..model.mechanism3d import Mechanism3D
from ..errors import ParameterError
from .plant import rk4_period, saturated_torque
from .loop3d import SimulationResult3D, simulate_3d  # noqa: F401  (their home before)

__all__ = ["DEFAULT_STABILIZATION", "Observation3D", "ReducedPlant3D", "SimulationResult3D", "simulate_3d"]

#: Baumgarte gains (kp 1/s^2, kd 1/s) of the plant: a double pole at -20 1/s.
DEFAULT_STABILIZATION = (400.0, 40.0)


@dataclass
class PlantData3D:
    """The plant's mutable data.

    Attributes
    ----------
    state : ndarray, shape (2 n_q,)
        (q, q_dot): rad (m), rad/s (m/s).
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    """

    state: np.ndarray
    tau: np.ndarray


class Observation3D(NamedTuple):
    """What the plant reports at a sample (world frame).

    Attributes
    ----------
    theta, theta_dot, torque : ndarray, shape (n_q,)
        Joints (rad), rates (rad/s), torques (N m).
    com : ndarray, shape (3,)
        The object's centre of mass, m.
    rotation : ndarray, shape (3, 3)
        Object to world.
    velocity : ndarray, shape (3,)
        The centre of mass's velocity, m/s.
    angular_velocity : ndarray, shape (3,)
        rad/s.
    wrenches : ndarray, shape (n_c,)
        The arms' wrenches on the object, stacked in grasp order (N, N m).
    closure_error : float
        The largest grasp pose mismatch (m or sin of an angle).
    """

    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    com: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    wrenches: np.ndarray
    closure_error: float

    @property
    def controller_state(self) -> np.ndarray:
        """The controller's state x = [theta, theta_dot, torque] (3 n_q,)."""
        return np.concatenate([self.theta, self.theta_dot, self.torque])


def check_chain_and_limit(model, torque_limit) -> None:
    """The 3-D plants' common checks: ``model`` a Mechanism3D, ``torque_limit`` one positive
    number (N m) or one per joint; one-line ParameterError otherwise."""
    if not isinstance(model, Mechanism3D):
        raise ParameterError(f"model = {type(model).__name__}: expected a Mechanism3D")
    n = model.joint_count
    limit = np.atleast_1d(np.asarray(torque_limit, dtype=float))
    if limit.shape not in ((1,), (n,)) or not np.all(limit > 0):
        raise ParameterError(
            f"torque_limit = {torque_limit!r}: expected a positive number (N m) or one per joint ({n})"
        )


@dataclass(frozen=True)
class ReducedPlant3D:
    """Reduced plant of a 3-D chain (module docstring).

    Parameters
    ----------
    model : Mechanism3D
        The plant's own chain.
    torque_limit : float or array_like, shape (n_q,)
        N m, one for all joints or one per joint.
    substeps : int
        RK4 steps per control period.
    stabilization : tuple of float
        Baumgarte (kp 1/s^2, kd 1/s).

    Raises
    ------
    ParameterError
        Not a Mechanism3D, a non-positive torque limit (or not one per joint), a
        non-positive substep count.
    ShapeError
        A stabilization that is not two numbers.
    """

    model: Mechanism3D
    torque_limit: object = 1e9
    substeps: int = 4
    stabilization: tuple = DEFAULT_STABILIZATION
    _compiled: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        check_chain_and_limit(self.model, self.torque_limit)
        object.__setattr__(self, "substeps", positive_integer(self.substeps, "rk4_substeps"))
        object.__setattr__(
            self,
            "stabilization",
            tuple(float(v) for v in as_vector(self.stabilization, 2, "stabilization (kp, kd)")),
        )

    def derivative(self, state, tau):
        """s' with the Baumgarte terms, on CasADi columns.

        Parameters
        ----------
        state : casadi.SX, shape (2 n_q, 1)
            s = (q, q_dot).
        tau : casadi.SX, shape (n_q, 1)
            N m.

        Returns
        -------
        casadi.SX, shape (2 n_q, 1)
            (q_dot, q_ddot).
        """
        n = self.model.joint_count
        motion = dynamics_graph(self.model, state[:n], state[n:], tau, stabilization=self.stabilization)
        return ca.vertcat(state[n:], motion.q_ddot)

    def _function(self, key, build) -> FastFunction:
        if key not in self._compiled:
            self._compiled[key] = FastFunction(build())
        return self._compiled[key]

    def derivative_function(self) -> ca.Function:
        """:meth:`derivative` as an SX function.

        Returns
        -------
        casadi.Function
            ``derivative(s (2 n_q), tau (n_q)) -> s' (2 n_q)``.
        """
        n = self.model.joint_count
        s, t = ca.SX.sym("s", 2 * n), ca.SX.sym("t", n)
        return ca.Function("derivative", [s, t], [self.derivative(s, t)], {"cse": True})

    def period_graph(self, state, tau0, u, period, derivative=None, limit=None) -> tuple:
        """One control period on CasADi columns: ``substeps`` RK4 steps (:func:`~.plant.rk4_period`)
        with the saturating torque (:func:`~.plant.saturated_torque`).

        Parameters
        ----------
        state : casadi.SX, shape (2 n_q, 1)
            s at the period's start.
        tau0 : casadi.SX, shape (n_q, 1)
            The torque at the start, N m.
        u : casadi.SX, shape (n_q, 1)
            The held torque rate, N m/s.
        period : float or casadi.SX
            s (may be a symbol).
        derivative : casadi.Function, optional
            Default :meth:`derivative_function`.
        limit : casadi.SX, shape (n_q, 1), optional
            The torque limit, N m (default the plant's; may be a symbol).

        Returns
        -------
        state : casadi.SX, shape (2 n_q, 1)
            s after ``period``.
        tau : casadi.SX, shape (n_q, 1)
            The torque after ``period``, N m.
        """
        n = self.model.joint_count
        derivative = derivative if derivative is not None else self.derivative_function()
        if limit is None:
            limit = ca.DM(np.broadcast_to(np.asarray(self.torque_limit, float), (n,)))
        final = rk4_period(
            derivative, state, lambda e: saturated_torque(tau0, u, e, limit), period, self.substeps
        )
        return final, saturated_torque(tau0, u, period, limit)

    def _rk4(self, period: float) -> ca.Function:
        n = self.model.joint_count
        state, tau0, u = ca.SX.sym("s", 2 * n), ca.SX.sym("tau", n), ca.SX.sym("u", n)
        final, _ = self.period_graph(state, tau0, u, period)
        return ca.Function("rk4_period_3d", [state, tau0, u], [final])

    def outputs_function(self) -> ca.Function:
        """What :meth:`observe` reports, as an SX function.

        Returns
        -------
        casadi.Function
            ``observe_3d(q, q_dot, tau) -> (com (3), rotation (3, 3), velocity (3), angular
            velocity (3), wrenches (n_c), closure error)``.
        """
        mech, n = self.model, self.model.joint_count
        q, q_dot, tau = (ca.SX.sym(k, n) for k in ("q", "q_dot", "tau"))
        tips = tip_terms(mech, q, q_dot)
        state = _object_state(mech, q, q_dot, tips)
        motion = dynamics_graph(mech, q, q_dot, tau, stabilization=self.stabilization)
        return ca.Function(
            "observe_3d",
            [q, q_dot, tau],
            [
                state.com,
                state.rotation,
                state.velocity,
                state.angular_velocity,
                ca.vertcat(*motion.wrenches),
                ca.mmax(ca.fabs(_closure(mech, state, tips))),
            ],
            {"cse": True},
        )

    def reset(self, q, tau) -> PlantData3D:
        """Data of the chain at rest.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joints, rad (closure-consistent).
        tau : array_like, shape (n_q,)
            Torques, N m.

        Returns
        -------
        PlantData3D
            q_dot = 0.

        Raises
        ------
        ShapeError
            An argument of the wrong size.
        """
        n = self.model.joint_count
        return PlantData3D(
            np.concatenate([as_vector(q, n, "q"), np.zeros(n)]), as_vector(tau, n, "tau").copy()
        )

    def step(self, data: PlantData3D, u, period: float) -> None:
        """Advance ``data`` in place by one period of held torque rate.

        Parameters
        ----------
        data : PlantData3D
            The plant's data.
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.

        Raises
        ------
        ShapeError
            A u of the wrong size.
        """
        n = self.model.joint_count
        u = as_vector(u, n, "u")
        data.state = self._function(("rk4", period), lambda: self._rk4(period))(data.state, data.tau, u)[0]
        limit = np.asarray(self.torque_limit, float)
        data.tau = saturated_torque(data.tau, u, period, limit)

    def observe(self, data: PlantData3D) -> Observation3D:
        """What the plant reports at its data.

        Parameters
        ----------
        data : PlantData3D
            The plant's data.

        Returns
        -------
        Observation3D
            Joints, torques, the object's pose and twist, the wrenches, the closure error.

        Raises
        ------
        FloatingPointError
            The state became non-finite.
        """
        n = self.model.joint_count
        if not np.all(np.isfinite(data.state)):
            raise FloatingPointError("the 3-D plant's state became non-finite")
        q, q_dot = data.state[:n], data.state[n:]
        com, rotation, velocity, omega, wrenches, closure = self._function("outputs", self.outputs_function)(
            q, q_dot, data.tau
        )
        return Observation3D(
            q.copy(), q_dot.copy(), data.tau.copy(), com, rotation, velocity, omega, wrenches, float(closure)
        )
