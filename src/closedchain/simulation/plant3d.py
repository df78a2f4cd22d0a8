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

:func:`simulate_3d` is the sampled-data loop of :func:`~.simulate.simulate` for this plant
(same order per sample: observe, evaluate the controller, hold its u over the period).
What differs: no input delay, measurement noise, RunLimits or start-torque choice yet (the
start state and torques are arguments), the result is a :class:`SimulationResult3D` (the
3-D pose as centre of mass, rotation and chart), and a failure raises instead of ending
the run early (the scenario layer that turns failures into statuses comes later).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._checks import as_vector, has_methods, positive, positive_integer, sample_count
from ..model.closure3d import _closure, _object_state, tip_terms
from ..model.dynamics3d import dynamics_graph
from ..model.internal3d import internal_matrix_3d
from ..model._numeric import FastFunction
from ..model.mechanism3d import Mechanism3D
from ..errors import ParameterError
from .plant import rk4_period, saturated_torque

__all__ = ["DEFAULT_STABILIZATION", "Observation3D", "ReducedPlant3D", "SimulationResult3D",
           "simulate_3d"]

#: Baumgarte gains (kp 1/s^2, kd 1/s) of the plant: a double pole at -20 1/s.
DEFAULT_STABILIZATION = (400.0, 40.0)


@dataclass
class PlantData3D:
    """Mutable data: state (2 n,) = (q, q_dot), tau (n,) N m."""

    state: np.ndarray
    tau: np.ndarray


class Observation3D(NamedTuple):
    """What the plant reports at a sample: theta, theta_dot, torque (n,); the object's
    centre of mass com (3,) m, rotation (3, 3), velocity (3,) m/s, angular_velocity (3,)
    rad/s (world); wrenches (n_c,) of the arms on the object; closure_error: the largest
    grasp pose mismatch (m or sin of an angle)."""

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
        return np.concatenate([self.theta, self.theta_dot, self.torque])


@dataclass(frozen=True)
class ReducedPlant3D:
    """Reduced plant of a 3-D chain (module docstring). model: its Mechanism3D;
    torque_limit: N m, one for all joints or one per joint; substeps: RK4 steps per
    period; stabilization: Baumgarte (kp 1/s^2, kd 1/s)."""

    model: Mechanism3D
    torque_limit: object = 1e9
    substeps: int = 4
    stabilization: tuple = DEFAULT_STABILIZATION
    _compiled: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.model, Mechanism3D):
            raise ParameterError(f"model = {type(self.model).__name__}: expected a Mechanism3D")
        n = self.model.joint_count
        limit = np.atleast_1d(np.asarray(self.torque_limit, dtype=float))
        if limit.shape not in ((1,), (n,)) or not np.all(limit > 0):
            raise ParameterError(f"torque_limit = {self.torque_limit!r}: expected a positive "
                                 f"number (N m) or one per joint ({n})")
        object.__setattr__(self, "substeps", positive_integer(self.substeps, "rk4_substeps"))
        object.__setattr__(self, "stabilization", tuple(float(v) for v in as_vector(
            self.stabilization, 2, "stabilization (kp, kd)")))

    def derivative(self, state, tau):
        """s' = (q_dot, q_ddot) (2 n, 1) on CasADi columns, with the Baumgarte terms."""
        n = self.model.joint_count
        motion = dynamics_graph(self.model, state[:n], state[n:], tau,
                                stabilization=self.stabilization)
        return ca.vertcat(state[n:], motion.q_ddot)

    def _function(self, key, build) -> FastFunction:
        if key not in self._compiled:
            self._compiled[key] = FastFunction(build())
        return self._compiled[key]

    def derivative_function(self) -> ca.Function:
        """``derivative(s (2 n), tau (n)) -> s'`` (2 n): :meth:`derivative` as an SX function."""
        n = self.model.joint_count
        s, t = ca.SX.sym("s", 2 * n), ca.SX.sym("t", n)
        return ca.Function("derivative", [s, t], [self.derivative(s, t)], {"cse": True})

    def period_graph(self, state, tau0, u, period, derivative=None, limit=None) -> tuple:
        """One control period on CasADi columns: (s (2 n, 1), tau (n, 1)) after ``period``
        s from state s and torque tau0 under the held torque rate u, by ``substeps`` RK4
        steps (:func:`~.plant.rk4_period`) of ``derivative`` (default
        :meth:`derivative_function`) with the saturating torque
        (:func:`~.plant.saturated_torque`) at ``limit`` (n, 1) N m (default the plant's);
        period and limit may be symbols."""
        n = self.model.joint_count
        derivative = derivative if derivative is not None else self.derivative_function()
        if limit is None:
            limit = ca.DM(np.broadcast_to(np.asarray(self.torque_limit, float), (n,)))
        final = rk4_period(derivative, state, lambda e: saturated_torque(tau0, u, e, limit),
                           period, self.substeps)
        return final, saturated_torque(tau0, u, period, limit)

    def _rk4(self, period: float) -> ca.Function:
        n = self.model.joint_count
        state, tau0, u = ca.SX.sym("s", 2 * n), ca.SX.sym("tau", n), ca.SX.sym("u", n)
        final, _ = self.period_graph(state, tau0, u, period)
        return ca.Function("rk4_period_3d", [state, tau0, u], [final])

    def outputs_function(self) -> ca.Function:
        """``observe_3d(q, q_dot, tau) -> (com (3), rotation (3, 3), velocity (3), angular
        velocity (3), wrenches (n_c), closure error)``: what :meth:`observe` reports, SX."""
        mech, n = self.model, self.model.joint_count
        q, q_dot, tau = (ca.SX.sym(k, n) for k in ("q", "q_dot", "tau"))
        tips = tip_terms(mech, q, q_dot)
        state = _object_state(mech, q, q_dot, tips)
        motion = dynamics_graph(mech, q, q_dot, tau, stabilization=self.stabilization)
        return ca.Function("observe_3d", [q, q_dot, tau], [
            state.com, state.rotation, state.velocity, state.angular_velocity,
            ca.vertcat(*motion.wrenches), ca.mmax(ca.fabs(_closure(mech, state, tips)))],
            {"cse": True})

    def reset(self, q, tau) -> PlantData3D:
        """Data of the chain at rest at joints q (n,) with torques tau (n,)."""
        n = self.model.joint_count
        return PlantData3D(np.concatenate([as_vector(q, n, "q"), np.zeros(n)]),
                           as_vector(tau, n, "tau").copy())

    def step(self, data: PlantData3D, u, period: float) -> None:
        """Advance ``data`` by one period (s) of held torque rate u (n,) N m/s."""
        n = self.model.joint_count
        u = as_vector(u, n, "u")
        data.state = self._function(("rk4", period), lambda: self._rk4(period))(
            data.state, data.tau, u)[0]
        limit = np.asarray(self.torque_limit, float)
        data.tau = saturated_torque(data.tau, u, period, limit)

    def observe(self, data: PlantData3D) -> Observation3D:
        n = self.model.joint_count
        if not np.all(np.isfinite(data.state)):
            raise FloatingPointError("the 3-D plant's state became non-finite")
        q, q_dot = data.state[:n], data.state[n:]
        com, rotation, velocity, omega, wrenches, closure = self._function(
            "outputs", self.outputs_function)(q, q_dot, data.tau)
        return Observation3D(q.copy(), q_dot.copy(), data.tau.copy(), com, rotation, velocity,
                             omega, wrenches, float(closure))


@dataclass(frozen=True)
class SimulationResult3D:
    """A 3-D closed-loop run, one row per control sample (k samples): time (k,) s;
    theta, theta_dot, torque, torque_rate (k, n); com, com_desired, com_rate,
    com_rate_desired (k, 3); rotation, rotation_desired (k, 3, 3); angular_velocity (k,
    3); chart, chart_desired (k, 3): the controller's Gibbs chart of each; self_motion,
    self_motion_desired (k, n_self); internal, internal_desired (k, n_int) t = E w with
    n_int = n_c - 6; wrenches (k, n_c); closure_error (k,); condition_number (k,);
    control_period s."""

    time: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    torque_rate: np.ndarray
    com: np.ndarray
    com_desired: np.ndarray
    com_rate: np.ndarray
    com_rate_desired: np.ndarray
    rotation: np.ndarray
    rotation_desired: np.ndarray
    angular_velocity: np.ndarray
    chart: np.ndarray
    chart_desired: np.ndarray
    self_motion: np.ndarray
    self_motion_desired: np.ndarray
    internal: np.ndarray
    internal_desired: np.ndarray
    wrenches: np.ndarray
    closure_error: np.ndarray
    condition_number: np.ndarray
    control_period: float


def simulate_3d(plant: ReducedPlant3D, controller, *, q0, tau0, duration: float,
                control_period: float = 1e-3) -> SimulationResult3D:
    """Run the closed loop from rest at joints q0 (n,) rad with torques tau0 (n,) N m for
    ``duration`` s (a whole number of ``control_period`` s). The controller's chart is
    checked along the desired path first (:func:`~closedchain.control.controller3d.
    check_chart_path`: a one-line ParameterError)."""
    from ..control.controller3d import check_chart_path
    has_methods(plant, ("reset", "step", "observe"), "plant", "a ReducedPlant3D")
    has_methods(controller, ("evaluate",), "controller", "a TrajectoryForceController3D")
    duration = positive(duration, "duration", "s")
    control_period = positive(control_period, "control_period", "s")
    steps = sample_count(duration, control_period)
    system = controller.system
    check_chart_path(controller.trajectory, system.reference_rotation, duration)
    data = plant.reset(q0, tau0)
    joints = [system.mechanism.joint_names.index(j) for j in system.self_motion]
    third = np.array(system.third_order)
    rows = {k: [] for k in SimulationResult3D.__dataclass_fields__ if k != "control_period"}
    for k in range(steps + 1):
        t = k * control_period
        seen = plant.observe(data)
        output = controller.evaluate(t, seen.controller_state)
        sample, desired = output.reference, output.outputs_desired
        y = output.z[controller.linearization.layout.third[:, 0]]
        internal = internal_matrix_3d(plant.model, seen.rotation) @ seen.wrenches
        values = dict(time=t, theta=seen.theta, theta_dot=seen.theta_dot, torque=seen.torque,
                      torque_rate=output.u, com=seen.com, com_desired=sample.position,
                      com_rate=seen.velocity, com_rate_desired=sample.velocity,
                      rotation=seen.rotation, rotation_desired=sample.rotation,
                      angular_velocity=seen.angular_velocity, chart=y[3:6],
                      chart_desired=desired[0, 3:6], self_motion=seen.theta[joints],
                      self_motion_desired=desired[0, 6:len(third)], internal=internal,
                      internal_desired=output.force_desired, wrenches=seen.wrenches,
                      closure_error=seen.closure_error,
                      condition_number=output.condition_number)
        for key, value in values.items():
            rows[key].append(value)
        if k < steps:
            plant.step(data, output.u, control_period)
    return SimulationResult3D(**{k: np.array(v, dtype=float) for k, v in rows.items()},
                              control_period=control_period)
