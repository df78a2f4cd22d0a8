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
Input delay and measurement noise follow the planar rules (:mod:`._delay`); what differs:
no start-torque choice (the start state and torques are arguments), and the result is a
:class:`SimulationResult3D` (the 3-D pose as centre of mass, rotation and chart). A
failure ends the run early with the planar statuses and criteria
(:class:`~.result.RunStatus`, :mod:`.limits`): a non-finite state, a singular Phi, the
closure error over ``closure_limit_m``, or the tracking or internal-wrench error over its
divergence limit; a completed run that misses a tolerance (centre-of-mass error, the
angle of R_d^T R, |t - t_d|) is OUT_OF_TOLERANCE.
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
from ..errors import ClosedChainError, ParameterError, is_interrupt
from .limits import Criterion, Failure, RunLimits
from .result import RunStatus
from .simulate import judge
from .plant import rk4_period, saturated_torque
from ._delay import delay_split, noise_rows
from .torque_hold import TorqueHoldPlant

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
    control_period s. status: a :class:`~.result.RunStatus`; unless SUCCESS, ``message``
    (one line) says why and ``failure`` (a :class:`~.limits.Failure`) names the criterion;
    a failed run's arrays stop at the last good sample."""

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
    status: RunStatus = RunStatus.SUCCESS
    message: str = ""
    failure: Failure | None = None

    def __post_init__(self):
        object.__setattr__(self, "status", RunStatus(self.status))

    @property
    def success(self) -> bool:
        return self.status == RunStatus.SUCCESS

    @property
    def completed(self) -> bool:
        """It ran to the end (within its tolerances or not)."""
        return self.status in (RunStatus.SUCCESS, RunStatus.OUT_OF_TOLERANCE)

    @property
    def position_error(self) -> np.ndarray:
        """|com - com_d| (k,) m."""
        return np.linalg.norm(self.com - self.com_desired, axis=-1)

    @property
    def angle_error(self) -> np.ndarray:
        """The angle of R_d^T R (k,) rad: atan2(sin, cos) with sin = |vee(skew part)| and
        cos = (tr - 1) / 2 (accurate near 0, where arccos of the trace is not)."""
        relative = np.einsum("kji,kjl->kil", self.rotation_desired, self.rotation)
        skew = relative - np.swapaxes(relative, 1, 2)
        sine = 0.5 * np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=-1)
        return np.arctan2(sine, (np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0)

    @property
    def force_error(self) -> np.ndarray:
        """|t - t_d| (k,) N (N m mixed in for the internal moments: the Euclidean norm)."""
        return np.linalg.norm(self.internal - self.internal_desired, axis=-1)

def simulate_3d(plant: ReducedPlant3D, controller, *, q0, tau0, duration: float,
                control_period: float = 1e-3, limits: RunLimits | None = None,
                input_delay: float = 0.0, measurement_noise=None,
                progress=None) -> SimulationResult3D:
    """Run the closed loop from rest at joints q0 (n,) rad with torques tau0 (n,) N m for
    ``duration`` s (a whole number of ``control_period`` s). The controller's chart is
    checked along the desired path first (:func:`~closedchain.control.controller3d.
    check_chart_path`: a one-line ParameterError). limits: the failure and tolerance
    criteria (:class:`~.limits.RunLimits`; default its defaults; the module docstring).
    progress: optional ``progress(done, total)`` in control samples. Ctrl-C ends the run
    with status INTERRUPTED and the samples so far. input_delay (s), measurement_noise
    ((samples, 2 n) rad, rad/s): as :func:`~.simulate.simulate`'s (:mod:`._delay`)."""
    from ..control.controller3d import check_chart_path
    has_methods(plant, ("reset", "step", "observe"), "plant", "a ReducedPlant3D")
    has_methods(controller, ("evaluate",), "controller", "a TrajectoryForceController3D")
    duration = positive(duration, "duration", "s")
    control_period = positive(control_period, "control_period", "s")
    steps = sample_count(duration, control_period)
    whole, remainder = delay_split(input_delay, duration, control_period)
    n = plant.model.joint_count
    noise = noise_rows(measurement_noise, steps, n)
    limits = limits if limits is not None else RunLimits()
    system = controller.system
    check_chart_path(controller.trajectory, system.reference_rotation, duration)
    data = plant.reset(q0, tau0)
    joints = [system.mechanism.joint_names.index(j) for j in system.self_motion]
    third = np.array(system.third_order)
    rows: dict[str, list] = {k: [] for k in SimulationResult3D.__dataclass_fields__ if k not in (
        "control_period", "status", "message", "failure")}
    status, message, failure, t = RunStatus.SUCCESS, "", None, 0.0
    # (u, the torque state it was computed at): the command in force, then the pending ones.
    queue: list[tuple[np.ndarray, np.ndarray | None]] = [(np.zeros(n), None)] * (whole + 1)
    hold = isinstance(plant, TorqueHoldPlant)
    try:
        for k in range(steps + 1):
            t = k * control_period
            try:
                seen = plant.observe(data)
                measured = seen.controller_state
                if noise is not None:
                    measured = measured.copy()
                    measured[:2 * n] += noise[k]
                output = controller.evaluate(t, measured)
            except (ClosedChainError, FloatingPointError) as error:
                text = str(error)
                status, failure = RunStatus.FAILED, Failure(Criterion.of_error(error), t)
                message = text if text.startswith("t = ") else f"t = {t:.6g} s: {text}"
                break
            sample, desired = output.reference, output.outputs_desired
            y = output.z[controller.linearization.layout.third[:, 0]]
            internal = internal_matrix_3d(plant.model, seen.rotation) @ seen.wrenches
            failure = _sample_failure(limits, t, seen, sample, internal, output.force_desired)
            if failure is not None:
                status, message = RunStatus.FAILED, limits.message(failure)
                break
            values = dict(time=t, theta=seen.theta, theta_dot=seen.theta_dot,
                          torque=seen.torque, torque_rate=output.u, com=seen.com,
                          com_desired=sample.position, com_rate=seen.velocity,
                          com_rate_desired=sample.velocity, rotation=seen.rotation,
                          rotation_desired=sample.rotation,
                          angular_velocity=seen.angular_velocity, chart=y[3:6],
                          chart_desired=desired[0, 3:6], self_motion=seen.theta[joints],
                          self_motion_desired=desired[0, 6:len(third)], internal=internal,
                          internal_desired=output.force_desired, wrenches=seen.wrenches,
                          closure_error=seen.closure_error,
                          condition_number=output.condition_number)
            for key, value in values.items():
                rows[key].append(value)
            if progress is not None:
                progress(k + 1, steps + 1)
            if k < steps:
                queue.append((output.u, seen.torque))
                if remainder > 0.0:
                    _apply_3d(plant, data, queue.pop(0), remainder, control_period, hold)
                    _apply_3d(plant, data, queue[0], control_period - remainder, control_period,
                              hold)
                else:
                    queue.pop(0)
                    _apply_3d(plant, data, queue[0], control_period, control_period, hold)
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        if not is_interrupt(error):
            raise
        status, message = RunStatus.INTERRUPTED, f"interrupted (Ctrl-C) at t = {t:.6g} s"
        kept = min(len(value) for value in rows.values())
        rows = {key: value[:kept] for key, value in rows.items()}
    widths = _widths(plant.model, len(joints))
    result = SimulationResult3D(**{k: np.array(v, dtype=float).reshape(len(v), *widths[k])
                                   for k, v in rows.items()},
                                control_period=control_period, status=status,
                                message=message, failure=failure)
    return judge(result, limits)  # type: ignore[arg-type, return-value]  # the planar rule (duck-typed)


def _apply_3d(plant, data, command, duration: float, period: float, hold: bool) -> None:
    """Step ``plant`` for ``duration`` s under ``command`` = (u, tau it was computed at). On
    a TorqueHoldPlant u is a torque ``tau + u period`` (a baseline's) that replaces the
    torque state when it arrives (the planar rule), whatever the state is by then."""
    u, computed_at = command
    if hold and computed_at is not None and not (
            duration == period and np.array_equal(computed_at, data.tau)):
        u = (computed_at + u * period - data.tau) / duration
    plant.step(data, u, duration)


def _widths(model: Mechanism3D, n_self: int) -> dict:
    """Each result array's shape after its sample axis (so that a run that failed at its
    first sample still has its arrays' widths)."""
    n, three = (model.joint_count,), (3,)
    keys = ("com", "com_desired", "com_rate", "com_rate_desired", "angular_velocity", "chart",
            "chart_desired")
    widths: dict[str, tuple[int, ...]] = {key: three for key in keys}
    widths.update({key: n for key in ("theta", "theta_dot", "torque", "torque_rate")})
    widths.update(time=(), closure_error=(), condition_number=(), rotation=(3, 3),
                  rotation_desired=(3, 3), self_motion=(n_self,), self_motion_desired=(n_self,),
                  internal=(model.internal_count,), internal_desired=(model.internal_count,),
                  wrenches=(model.constraint_count,))
    return widths


def _sample_failure(limits: RunLimits, t, seen, sample, internal, internal_desired):
    """The failure criterion met at one sample (the closure, the divergences), or None."""
    if seen.closure_error > limits.closure_limit_m:
        return Failure(Criterion.CLOSURE_ERROR, t, float(seen.closure_error),
                       limits.closure_limit_m)
    tracking = float(np.linalg.norm(seen.com - sample.position))
    bound = limits.divergence_factor_tracking * limits.tracking_tolerance_m
    if t >= limits.tracking_after_s - 1e-12 and tracking > bound:
        return Failure(Criterion.DIVERGENCE_TRACKING, t, tracking, bound)
    force = float(np.linalg.norm(internal - internal_desired))
    bound = limits.divergence_factor_force * limits.force_tolerance_N
    if t >= limits.force_after_s - 1e-12 and force > bound:
        return Failure(Criterion.DIVERGENCE_FORCE, t, force, bound)
    return None
