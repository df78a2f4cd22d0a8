"""The reduced closed-chain plant of any planar mechanism, with saturating torque integrators.

The plant has its OWN :class:`~closedchain.model.Mechanism` (its masses may differ from
the controller's nominal ones). Its mechanical state is the chart coordinates and rates
``s = (c, c_dot)`` of :class:`~closedchain.model.closure.Chart` (the mobility's
independent coordinates: the object pose and self-motion joints, or the paper's left-arm
joints); every other joint follows from the closure, which therefore holds by
construction. The torque state ``tau`` (n_q,) N m is the dynamic extension's integrator;
the input is its rate ``u`` (n_q,) N m/s, held over a control period (zero-order hold),
and the state saturates at +/- ``torque_limit``: exactly ``clip(tau_k + u s, -limit,
limit)`` for a held ``u`` (:func:`~.plant.saturated_torque`), so it never winds up.

Integration of ``s' = (c_dot, c_ddot)`` with c_ddot from
:func:`~closedchain.model.dynamics.chain_dynamics` over one control period: fixed-step
RK4 with ``substeps`` steps (one compiled CasADi function made from the same model
equations, or those equations on numpy with ``backend="numpy"``), or scipy's adaptive
``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12) as a continuous-time reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import as_vector, positive_integer
from ..errors import ParameterError, UnreachableError
from ..model._numeric import FastFunction
from ..model._ops import ops_for
from ..model.closure import Chart
from ..model.dynamics import chain_dynamics
from ..model.mechanism import Mechanism, as_mechanism
from .plant import (
    BACKENDS,
    IVP_MAX_EVALUATIONS,
    METHODS,
    Observation,
    _torque_limit,
    rk4_period,
    saturated_torque,
)
from ._reduced_parts import rk4_period_function, solve_ivp_period

__all__ = ["ReducedPlant", "ReducedPlantData"]


@dataclass
class ReducedPlantData:
    """Mutable data of a :class:`ReducedPlant`.

    Attributes
    ----------
    state : ndarray, shape (2 mobility,)
        s = (c, c_dot): chart coordinates (m, rad) and rates (m/s, rad/s).
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    """

    state: np.ndarray
    tau: np.ndarray


@dataclass(frozen=True)
class ReducedPlant:
    """Reduced plant of any planar chain (see the module docstring).

    Parameters
    ----------
    model : Mechanism or FiveBar
        The plant's own mechanism (a FiveBar is turned into its preset).
    torque_limit : float or tuple of float
        N m, one for every joint or one per joint (n_q,).
    substeps : int
        RK4 steps per control period.
    method, backend : str
        "rk4" or "solve_ivp"; "casadi" (compiled RK4, default) or "numpy".

    Raises
    ------
    ParameterError
        A non-positive or mis-sized torque limit, an unknown method or backend, substeps < 1.
    """

    model: Mechanism  # (a FiveBar too: made a Mechanism at init)
    torque_limit: float | tuple = 150.0
    substeps: int = 4
    method: str = "rk4"
    backend: str = "casadi"
    reports_closure = False
    chart: Chart = field(init=False, repr=False, compare=False)
    _compiled: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        mechanism = as_mechanism(self.model)
        object.__setattr__(self, "model", mechanism)
        object.__setattr__(self, "torque_limit", _torque_limit(self.torque_limit, mechanism.joint_count))
        if self.backend not in BACKENDS:
            raise ParameterError(f"backend = {self.backend!r}: expected one of {', '.join(BACKENDS)}")
        if self.method not in METHODS:
            raise ParameterError(f"method = {self.method!r}: expected one of {', '.join(METHODS)}")
        object.__setattr__(self, "substeps", positive_integer(self.substeps, "rk4_substeps"))
        object.__setattr__(self, "chart", Chart(mechanism))

    @property
    def limits(self):
        """The torque limit as numpy (n_q,) or a scalar."""
        return np.asarray(self.torque_limit, dtype=float)

    @property
    def mobility(self) -> int:
        """The chart's size: the chain's mobility."""
        return self.chart.size

    # ------------------------------------------------------------ equations
    def configuration(self, state):
        """All joints and the object's motion at a mechanical state (back-end vectors).

        Parameters
        ----------
        state : array_like, shape (2 mobility,)
            s = (c, c_dot); numpy or CasADi.

        Returns
        -------
        q, q_dot : ndarray, shape (n_q,)
            rad, rad/s.
        pose, pose_dot : ndarray, shape (pose_size,)
            m [, rad]; m/s [, rad/s].

        Raises
        ------
        UnreachableError
            A numeric state whose closure an arm cannot reach.
        """
        ops = ops_for(state)
        m = self.chart.size
        q, pose = self.chart.configuration(state[0:m], what="the plant's object pose")
        q_dot, pose_dot = self.chart.rates(q, pose, state[m : 2 * m])
        return (ops.vector(q), ops.vector(q_dot), ops.vector(pose), ops.vector(pose_dot))

    def derivative(self, state, tau):
        """The state's rate s' = (c_dot, c_ddot).

        Parameters
        ----------
        state : array_like, shape (2 mobility,)
            s = (c, c_dot); numpy or CasADi.
        tau : array_like, shape (n_q,)
            Torques, N m.

        Returns
        -------
        ndarray, shape (2 mobility,)
            m/s, rad/s; m/s^2, rad/s^2.
        """
        ops = ops_for(state, tau)
        q, q_dot, pose, pose_dot = self.configuration(state)
        motion = chain_dynamics(self.model, q, q_dot, pose, pose_dot, tau)
        size = self.model.object.pose_size
        accel = self.chart.acceleration(
            [motion.q_ddot[k] for k in range(self.model.joint_count)],
            [motion.pose_ddot[k] for k in range(size)],
        )
        return ops.concat([state[self.chart.size :], ops.vector(accel)])

    def outputs(self, state, tau):
        """What :meth:`observe` reports, at a state.

        Parameters
        ----------
        state : array_like, shape (2 mobility,)
            s = (c, c_dot); numpy or CasADi.
        tau : array_like, shape (n_q,)
            Torques, N m.

        Returns
        -------
        q, q_dot : ndarray, shape (n_q,)
            rad, rad/s.
        pose, pose_dot : ndarray, shape (pose_size,)
            m [, rad]; m/s [, rad/s].
        wrenches : ndarray, shape (n_c,)
            Stacked grasp wrenches, N [, N m].
        """
        ops = ops_for(state, tau)
        q, q_dot, pose, pose_dot = self.configuration(state)
        motion = chain_dynamics(self.model, q, q_dot, pose, pose_dot, tau)
        return q, q_dot, pose, pose_dot, ops.concat(list(motion.wrenches))

    def torque_at(self, tau0, u, elapsed):
        """Torque state after ``elapsed`` s of held ``u``: see :func:`~.plant.saturated_torque`.

        Parameters
        ----------
        tau0, u : ndarray, shape (n_q,)
            Torque state (N m) and held torque rate (N m/s).
        elapsed : float
            s.

        Returns
        -------
        ndarray, shape (n_q,)
            N m.
        """
        limit = self.limits if isinstance(tau0, np.ndarray) else ca.DM(self.limits)
        return saturated_torque(tau0, u, elapsed, limit)

    # ------------------------------------------------------------ compiled
    def _symbols(self):
        return (
            ca.SX.sym("s", 2 * self.chart.size),
            ca.SX.sym("tau", self.model.joint_count),
            ca.SX.sym("u", self.model.joint_count),
        )

    def derivative_function(self) -> ca.Function:
        """:meth:`derivative` as one CasADi function ``f(s, tau)``.

        Built once, then called at every RK4 stage (building the graph 16 times in Python
        would cost seconds).

        Returns
        -------
        casadi.Function
            (s (2 mobility,), tau (n_q,)) -> s' (2 mobility,).
        """
        if "derivative" not in self._compiled:
            state, tau, _ = self._symbols()
            self._compiled["derivative"] = ca.Function(
                "derivative", [state, tau], [self.derivative(state, tau)], {"cse": True}
            )
        return self._compiled["derivative"]

    def _rk4_function(self, period: float, substeps: int) -> ca.Function:
        """One compiled call per control period: unrolled up to :data:`~.plant.UNROLL_LIMIT` RK4
        steps, a ``mapaccum`` of one step beyond."""
        key = (period, substeps)
        if key not in self._compiled:
            self._compiled[key] = rk4_period_function(self, period, substeps)
        return self._compiled[key]

    def _outputs_function(self) -> ca.Function:
        if "outputs" not in self._compiled:
            state, tau, _ = self._symbols()
            self._compiled["outputs"] = ca.Function(
                "outputs", [state, tau], [ca.vertcat(*self.outputs(state, tau))], {"cse": True}
            )
        return self._compiled["outputs"]

    def _fast(self, key, build) -> FastFunction:
        """The numeric evaluator of a compiled-once function (see :class:`FastFunction`)."""
        key = ("fast", key)
        if key not in self._compiled:
            self._compiled[key] = FastFunction(build())
        return self._compiled[key]

    def advance(self, state, tau, u, period: float):
        """State after one control period of held ``u``.

        Parameters
        ----------
        state : array_like, shape (2 mobility,)
            s = (c, c_dot).
        tau, u : array_like, shape (n_q,)
            Torque state (N m) and held torque rate (N m/s).
        period : float
            s.

        Returns
        -------
        state : ndarray, shape (2 mobility,)
            s at the period's end.
        tau : ndarray, shape (n_q,)
            Torque state at the period's end, N m.

        Raises
        ------
        ShapeError
            An argument of the wrong size.
        FloatingPointError
            solve_ivp failed or its step size collapsed (``method="solve_ivp"``).
        """
        n, m = self.model.joint_count, self.chart.size
        state = as_vector(state, 2 * m, "plant state")
        tau = as_vector(tau, n, "torque state")
        u = as_vector(u, n, "u")
        if self.method == "rk4":
            if self.backend == "casadi":
                final = self._fast(
                    ("rk4", period, self.substeps), lambda: self._rk4_function(period, self.substeps)
                )(state, tau, u)[0]
            else:
                final = rk4_period(
                    self.derivative, state, lambda s: self.torque_at(tau, u, s), period, self.substeps
                )
        else:
            final = solve_ivp_period(self, state, tau, u, period, IVP_MAX_EVALUATIONS)
        return final, self.torque_at(tau, u, period)

    # ------------------------------------------------------------ Plant protocol
    def reset(self, q, pose, tau) -> ReducedPlantData:
        """Data of the chain at rest in a configuration.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            rad.
        pose : array_like, shape (pose_size,)
            m [, rad].
        tau : array_like, shape (n_q,)
            Torque state, N m.

        Returns
        -------
        ReducedPlantData
        """
        chart = self.chart.from_configuration(
            list(as_vector(q, self.model.joint_count, "q")), list(np.asarray(pose, dtype=float))
        )
        return ReducedPlantData(
            np.concatenate([chart, np.zeros(self.chart.size)]),
            as_vector(tau, self.model.joint_count, "tau").copy(),
        )

    def step(self, data: ReducedPlantData, u, period: float) -> None:
        """Advance ``data`` in place by one control period of held ``u``.

        Parameters
        ----------
        data : ReducedPlantData
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.
        """
        data.state, data.tau = self.advance(data.state, data.tau, u, period)

    def observe(self, data: ReducedPlantData) -> Observation:
        """All joints, the object's motion and the grasp wrenches at the data's state.

        Parameters
        ----------
        data : ReducedPlantData

        Returns
        -------
        Observation

        Raises
        ------
        FloatingPointError
            The state became non-finite during the last period.
        UnreachableError
            The plant left the closure (names the arm, the point and the reach).
        """
        state, tau = data.state, data.tau
        if not np.all(np.isfinite(state)):
            raise FloatingPointError(
                "the plant state became non-finite during the last control period (an arm "
                "passed a stretched or folded pose between samples)"
            )
        n, size = self.model.joint_count, self.model.object.pose_size
        values = None
        if self.backend == "casadi":
            flat = self._fast("outputs", self._outputs_function)(state, tau)[0]
            if np.all(np.isfinite(flat)):
                cuts = np.cumsum([n, n, size, size])
                values = np.split(flat, cuts)
        if values is None:
            try:  # numpy path: the closure check names the arm, the point and the reach
                values = [np.asarray(v, dtype=float) for v in self.outputs(state, tau)]
            except UnreachableError as error:
                raise UnreachableError(f"the plant left the closure: {error}") from None
        q, q_dot, pose, pose_dot, wrenches = values
        return Observation(q, q_dot, tau.copy(), pose, pose_dot, wrenches)
