"""The closed loop of a 3-D chain and its result (issue 10, step 3).

:func:`simulate_3d` is the sampled-data loop of :func:`~.simulate.simulate` for the 3-D
reduced plant (:class:`~.plant3d.ReducedPlant3D`, or any plant with its reset, step and
observe; same order per sample: observe, evaluate the controller, hold its u over the
period). Input delay and measurement noise follow the planar rules (:mod:`._delay`).
What differs: no start-torque choice (the start state and torques are arguments), and the
result is a :class:`SimulationResult3D` (the 3-D pose as centre of mass, rotation and
chart). A failure ends the run early with the planar statuses and criteria
(:class:`~.result.RunStatus`, :mod:`.limits`): a non-finite state, a singular Phi, the
closure error over ``closure_limit_m``, or the tracking or internal-wrench error over its
divergence limit; a completed run that misses a tolerance (centre-of-mass error, the
angle of R_d^T R, |t - t_d|) is OUT_OF_TOLERANCE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._checks import has_methods, positive, sample_count
from ..errors import ClosedChainError, is_interrupt
from ..model.internal3d import internal_matrix_3d
from ..model.mechanism3d import Mechanism3D
from .limits import Criterion, Failure, RunLimits
from .result import RunStatus
from .simulate import judge
from ._delay import delay_split, noise_rows
from .torque_hold import TorqueHoldPlant

if TYPE_CHECKING:
    from .plant3d import ReducedPlant3D

__all__ = ["SimulationResult3D", "simulate_3d"]


@dataclass(frozen=True)
class SimulationResult3D:
    """A 3-D closed-loop run; every array is time-major with ``n`` rows (one per control
    sample). A failed run's arrays stop at the last good sample.

    Attributes
    ----------
    time : ndarray, shape (n,)
        s.
    theta, theta_dot, torque, torque_rate : ndarray, shape (n, n_q)
        rad, rad/s, N m, N m/s.
    com, com_desired : ndarray, shape (n, 3)
        The centre of mass and its desired value, m, world.
    com_rate, com_rate_desired : ndarray, shape (n, 3)
        Their velocities, m/s.
    rotation, rotation_desired : ndarray, shape (n, 3, 3)
        Object to world.
    angular_velocity : ndarray, shape (n, 3)
        rad/s, world.
    chart, chart_desired : ndarray, shape (n, 3)
        The controller's Gibbs chart of each rotation (dimensionless).
    self_motion, self_motion_desired : ndarray, shape (n, n_self)
        The self-motion joints, rad.
    internal, internal_desired : ndarray, shape (n, n_int)
        t = E w (N, N m), n_int = n_c - 6.
    wrenches : ndarray, shape (n, n_c)
        The arms' wrenches on the object, stacked in grasp order (N, N m).
    closure_error : ndarray, shape (n,)
        The largest grasp pose mismatch (m or sin of an angle).
    condition_number : ndarray, shape (n,)
        cond(Phi).
    control_period : float
        s.
    status : RunStatus
        Unless SUCCESS, ``message`` says why and ``failure`` names the criterion.
    message : str
        One line.
    failure : Failure or None
        The criterion met (:class:`~.limits.Failure`).
    """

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
        """Its status is SUCCESS."""
        return self.status == RunStatus.SUCCESS

    @property
    def completed(self) -> bool:
        """It ran to the end (within its tolerances or not)."""
        return self.status in (RunStatus.SUCCESS, RunStatus.OUT_OF_TOLERANCE)

    @property
    def position_error(self) -> np.ndarray:
        """|com - com_d| (n,) m."""
        return np.linalg.norm(self.com - self.com_desired, axis=-1)

    @property
    def angle_error(self) -> np.ndarray:
        """The angle of R_d^T R (n,) rad: atan2(sin, cos) with sin = |vee(skew part)| and
        cos = (tr - 1) / 2 (accurate near 0, where arccos of the trace is not).
        """
        relative = np.einsum("kji,kjl->kil", self.rotation_desired, self.rotation)
        skew = relative - np.swapaxes(relative, 1, 2)
        sine = 0.5 * np.linalg.norm(skew[:, [2, 0, 1], [1, 2, 0]], axis=-1)
        return np.arctan2(sine, (np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0)

    @property
    def force_error(self) -> np.ndarray:
        """|t - t_d| (n,) N (N m mixed in for the internal moments: the Euclidean norm)."""
        return np.linalg.norm(self.internal - self.internal_desired, axis=-1)


def simulate_3d(
    plant: ReducedPlant3D,
    controller,
    *,
    q0,
    tau0,
    duration: float,
    control_period: float = 1e-3,
    limits: RunLimits | None = None,
    input_delay: float = 0.0,
    measurement_noise=None,
    progress=None,
) -> SimulationResult3D:
    """Run the closed loop from rest (module docstring).

    The controller's chart is checked along the desired path first
    (:func:`~closedchain.control.controller3d.check_chart_path`). Ctrl-C ends the run with
    status INTERRUPTED and the samples so far.

    Parameters
    ----------
    plant : ReducedPlant3D
        Or any plant with reset, step and observe.
    controller : TrajectoryForceController3D
        Or a 3-D baseline (evaluate, system, trajectory, linearization).
    q0 : array_like, shape (n_q,)
        Start joints, rad (closure-consistent).
    tau0 : array_like, shape (n_q,)
        Start torques, N m.
    duration : float
        s, a whole number of ``control_period``.
    control_period : float
        s.
    limits : RunLimits, optional
        The failure and tolerance criteria (:class:`~.limits.RunLimits`; default its
        defaults).
    input_delay : float
        s, >= 0, less than the duration: each command reaches the plant that late (the
        planar rule, :mod:`._delay`; on a TorqueHoldPlant a baseline's torque target
        replaces the torque state when it arrives).
    measurement_noise : array_like, shape (n_samples, 2 n_q), optional
        rad, rad/s: added to the joints and rates the controller measures (one row per
        control sample; :class:`~.noise.SensorNoise` draws one).
    progress : callable, optional
        ``progress(done, total)`` in control samples.

    Returns
    -------
    SimulationResult3D
        Judged against ``limits`` (SUCCESS, OUT_OF_TOLERANCE, FAILED or INTERRUPTED).

    Raises
    ------
    ParameterError
        A non-positive duration or period, a duration not a whole number of periods, a
        plant or controller without the methods, or a desired path beyond the chart's limit.
    """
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
    rows: dict[str, list] = {
        k: []
        for k in SimulationResult3D.__dataclass_fields__
        if k not in ("control_period", "status", "message", "failure")
    }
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
                    measured[: 2 * n] += noise[k]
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
            values = dict(
                time=t,
                theta=seen.theta,
                theta_dot=seen.theta_dot,
                torque=seen.torque,
                torque_rate=output.u,
                com=seen.com,
                com_desired=sample.position,
                com_rate=seen.velocity,
                com_rate_desired=sample.velocity,
                rotation=seen.rotation,
                rotation_desired=sample.rotation,
                angular_velocity=seen.angular_velocity,
                chart=y[3:6],
                chart_desired=desired[0, 3:6],
                self_motion=seen.theta[joints],
                self_motion_desired=desired[0, 6 : len(third)],
                internal=internal,
                internal_desired=output.force_desired,
                wrenches=seen.wrenches,
                closure_error=seen.closure_error,
                condition_number=output.condition_number,
            )
            for key, value in values.items():
                rows[key].append(value)
            if progress is not None:
                progress(k + 1, steps + 1)
            if k < steps:
                queue.append((output.u, seen.torque))
                if remainder > 0.0:
                    _apply_3d(plant, data, queue.pop(0), remainder, control_period, hold)
                    _apply_3d(plant, data, queue[0], control_period - remainder, control_period, hold)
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
    result = SimulationResult3D(
        **{k: np.array(v, dtype=float).reshape(len(v), *widths[k]) for k, v in rows.items()},
        control_period=control_period,
        status=status,
        message=message,
        failure=failure,
    )
    return judge(result, limits)  # type: ignore[arg-type, return-value]  # the planar rule (duck-typed)


def _apply_3d(plant, data, command, duration: float, period: float, hold: bool) -> None:
    """Step ``plant`` for ``duration`` s under ``command`` = (u, tau it was computed at). On
    a TorqueHoldPlant u is a torque ``tau + u period`` (a baseline's) that replaces the
    torque state when it arrives (the planar rule), whatever the state is by then."""
    u, computed_at = command
    if (
        hold
        and computed_at is not None
        and not (duration == period and np.array_equal(computed_at, data.tau))
    ):
        u = (computed_at + u * period - data.tau) / duration
    plant.step(data, u, duration)


def _widths(model: Mechanism3D, n_self: int) -> dict:
    """Each result array's shape after its sample axis (so that a run that failed at its
    first sample still has its arrays' widths)."""
    n, three = (model.joint_count,), (3,)
    keys = (
        "com",
        "com_desired",
        "com_rate",
        "com_rate_desired",
        "angular_velocity",
        "chart",
        "chart_desired",
    )
    widths: dict[str, tuple[int, ...]] = {key: three for key in keys}
    widths.update({key: n for key in ("theta", "theta_dot", "torque", "torque_rate")})
    widths.update(
        time=(),
        closure_error=(),
        condition_number=(),
        rotation=(3, 3),
        rotation_desired=(3, 3),
        self_motion=(n_self,),
        self_motion_desired=(n_self,),
        internal=(model.internal_count,),
        internal_desired=(model.internal_count,),
        wrenches=(model.constraint_count,),
    )
    return widths


def _sample_failure(limits: RunLimits, t, seen, sample, internal, internal_desired):
    """The failure criterion met at one sample (the closure, the divergences), or None."""
    if seen.closure_error > limits.closure_limit_m:
        return Failure(Criterion.CLOSURE_ERROR, t, float(seen.closure_error), limits.closure_limit_m)
    tracking = float(np.linalg.norm(seen.com - sample.position))
    bound = limits.divergence_factor_tracking * limits.tracking_tolerance_m
    if t >= limits.tracking_after_s - 1e-12 and tracking > bound:
        return Failure(Criterion.DIVERGENCE_TRACKING, t, tracking, bound)
    force = float(np.linalg.norm(internal - internal_desired))
    bound = limits.divergence_factor_force * limits.force_tolerance_N
    if t >= limits.force_after_s - 1e-12 and force > bound:
        return Failure(Criterion.DIVERGENCE_FORCE, t, force, bound)
    return None
