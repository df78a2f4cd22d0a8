"""Detecting the lost actuator from a motion residual, instead of being told its time.

:class:`~.actuator_loss.FailoverController` switches at the *declared* failure time.
:class:`DetectingFailoverController` is not told: it finds the failure from what it
commanded against what it measures, identifies the joint and the mode, and only then
switches to the same reduced output set (:func:`~.actuator_loss.select_internal`).

The residual. The torque state is the dynamic extension's integrator of u, so the
controller knows the torque it *commanded*: ``tau_c[k+1] = clip(tau_c[k] + h u[k])`` (its
own integrator, saturated at the plant's torque limit as the plant's is). It does not read
the torque state of x (a measured torque would show the failure at once; a lost motor is
not seen in the command). With the measured q, q_dot and tau_c, the controller's own
normal coordinates z = T(x) (eq. (17)) give each third-order output's y' (a function of
q, q_dot) and the y'' the model predicts for the commanded torque; the measured y'' is the
difference of y' over the period. The residual

    r[k] = (y'[k] - y'[k-1]) / h - (y''_model[k] + y''_model[k-1]) / 2      (n_third,)

is zero for the exact model up to the trapezoid's O(h^2) (y'' is nearly linear in t over a
period: tau ramps at the held u). A torque error d = tau_actual - tau_c enters it as
``r = A d`` with A = Phi's third-order rows (Phi = d(y''')/du = d(y'')/d(tau): the same
matrix the law inverts, nothing derived again).

The observer (rate noise). r[k] differences the measured y' over one period, so rate noise
of sigma enters it as sigma / h (1e-4 rad/s peaks at 7.7 N m). The detector uses instead
the generalized-momentum observer of De Luca & Mattone (ICRA 2003; Haddadin, De Luca &
Albu-Schaeffer, IEEE T-RO 33(6), 2017: the momentum observer) written in the output coordinates, where
the "momentum" is y' itself and the model's y'' for the commanded torque is its modelled
rate: ``rho = K (y' - y'(0) - integral(y''_model + rho) dt)``, i.e. ``rho' = K (y''_meas -
y''_model - rho)``: rho follows r through the lag 1 / (1 + s/K) and never differentiates
q_dot (no acceleration; the noise enters as K sigma). Sampled exactly for r held over each
period: ``rho[k] = rho[k-1] + alpha (r[k] - rho[k-1])``, alpha = 1 - exp(-h K)
(:meth:`ResidualDetection.gain`; K = 1 / time_constant, no filter at 0). Everything in it
is the controller's own z and Phi: no equation is retyped.

Why a per-joint torque residual isolates the joint, and why it needs the single-fault
hypothesis. The chain has more actuators (n_q) than motion outputs: A is n_third x n_q
and its null space is the internal squeeze, which moves nothing. The motion alone cannot
tell every torque error apart; it can tell *one* joint's error apart, because the columns
A_j are pairwise independent (each joint pushes the outputs in its own direction). Under
"joint j alone failed", d_j = A_j . r / |A_j|^2 (N m) and the misfit |r - A_j d_j|; the
identified joint is the one whose column fits (the failed joint's misfit is 0.1 % on the
paper's circle, the others' 23-52 %).

Robust to the model's own mass error. A nominal-versus-plant mass error gives a residual
too, of the size of the failure's (32 N m at +/-50 % on the paper's circle, the lost
joint's torque 45 N m). But it varies slowly (it is the gravity and inertia of a wrong
mass along the path), the failure is a jump: the detector uses the observer residual's change over
``window`` samples, ``r[k] - r[k - window]``, which removes the slowly varying part. Its
size in torque is the smallest torque error that explains it (least squares, N m). An
alarm is ``consecutive`` samples over ``threshold``, from ``armed_after`` s (the start's
transient is itself a fast change of a mass error's residual).

Onset and mode (:mod:`._failure_fit`): after the alarm the lagged residual holds only
part of a jump, so the mode is not read from its size. Each hypothesis "joint j failed at
sample s, zero or stuck" predicts the residual's change over the last LOOK_BACK windows
from the detector's own commanded torques (the dead joint's error is -tau_c or tau_c(s) -
tau_c, through the observer's lag), up to a scale (a mass error scales the plant's
response) and a linear drift (a mass error's residual); the best fit gives the onset,
the mode, and for "stuck" the held torque tau_c(s) that the law then uses for the dead
joint (its commanded rate is zero from then on).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._checks import as_vector, instance_of, non_negative, positive, positive_integer
from ..errors import ParameterError
from ._failure_fit import fit_onset
from .actuator_loss import ActuatorFailure, FailoverController, InternalSelection, select_internal
from .controller import ControlOutput, TrajectoryForceController

#: Windows of observer residuals the onset fit looks back over (:mod:`._failure_fit`): a
#: stuck joint's alarm comes up to a window after its onset, and the fit needs the onset
#: inside what it sees to find the held torque.
LOOK_BACK = 2

__all__ = ["DetectedFailure", "DetectingFailoverController", "DetectionMemory",
           "ResidualDetection", "motion_residual"]


@dataclass(frozen=True)
class ResidualDetection:
    """How the residual detector decides (frozen). threshold: N m, on the least-squares
    torque error explaining the observer residual's change (default 3.4: 1.27 times the
    largest seen on the paper's healthy circle from 0.3 s with the worst of everything a
    user's plant has: sensor noise of 1e-5 rad and 1e-4 rad/s, a 2 ms input delay and
    +/-50 % object mass error, 2.68 N m; README "One actuator lost"). consecutive:
    samples over it before the alarm. window: samples between the residual and the one
    it is compared with (50: 50 ms at 1 kHz, short against the path's 2 s period).
    armed_after: s from the start before an alarm can fire (the start's transient).
    time_constant: s, the observer's T = 1/K (default 0.01: the noise's residual 13
    times smaller than unfiltered, 0.59 against 7.7 N m, a jump's alarm 1 ms later; 0:
    no filter, the bare residual of one period)."""

    threshold: float = 3.4
    consecutive: int = 3
    window: int = 50
    armed_after: float = 0.3
    time_constant: float = 0.01

    def __post_init__(self):
        object.__setattr__(self, "threshold", positive(self.threshold,
                                                       "actuator_failure threshold", "N m"))
        for name in ("consecutive", "window"):
            object.__setattr__(self, name, positive_integer(getattr(self, name),
                                                            f"actuator_failure {name}"))
        object.__setattr__(self, "armed_after", non_negative(
            self.armed_after, "actuator_failure armed_after", "s"))
        object.__setattr__(self, "time_constant", non_negative(
            self.time_constant, "actuator_failure time_constant", "s"))

    def check_period(self, control_period: float) -> None:
        """The observer's time constant against the window it is compared over: at most a
        third of ``window`` x ``control_period`` (s), so the residual's change over the
        window holds 1 - exp(-3) = 95 % of a jump. Raises ParameterError (one line)."""
        span = self.window * control_period
        if self.time_constant > span / 3 * (1 + 1e-12):
            raise ParameterError(
                f"actuator_failure time_constant = {self.time_constant:g} s: expected at most "
                f"a third of window x control_period = {self.window} x {control_period:g} s "
                f"/ 3 = {span / 3:g} s (the alarm compares the residual over the window)")

    def gain(self, control_period: float) -> float:
        """The observer's per-sample gain alpha = 1 - exp(-h / T) (1 without a filter,
        T = 0): the exact sampling of the lag 1 / (1 + s T) for a residual held over each
        period h s."""
        if self.time_constant == 0.0:
            return 1.0
        return float(-np.expm1(-control_period / self.time_constant))


@dataclass(frozen=True)
class DetectedFailure:
    """What the detector found: the alarm's ``time`` (s, the sample the law switched at),
    ``first`` (s, the first of the consecutive samples over the threshold), ``onset`` (s,
    the failure time of the best-fitting hypothesis, :mod:`._failure_fit`), the ``joint``
    (``arm.k``), ``mode`` ("zero" or "stuck"), ``torque`` (N m, the dead joint's torque from
    then on), ``statistic`` (N m, at the alarm) and ``misfit`` (per joint, relative: the
    single-joint fit of the residual; the identified joint's is the smallest)."""

    time: float
    first: float
    onset: float
    joint: str
    mode: str
    torque: float
    statistic: float
    misfit: tuple[float, ...]


@dataclass(frozen=True)
class DetectionMemory:
    """The detector's state from sample to sample: ``tau`` (n_q,) N m the commanded torque
    state; ``rate`` and ``accel`` (n_third,) the last sample's y' and model y''; ``history``
    (m, n_third) the last window + 1 observer residuals and ``commanded`` (m, n_q) N m
    the commanded torques at the same samples; ``filtered`` (n_third,) this sample's
    observer residual; ``count`` samples in a row over the
    threshold; ``statistic`` N m this sample's (nan before it is armed); ``detected`` and
    ``failover`` after the alarm; ``limit`` (n_q,) N m, ``period`` s."""

    tau: np.ndarray
    limit: np.ndarray
    period: float
    rate: np.ndarray | None = None
    accel: np.ndarray | None = None
    history: np.ndarray | None = None
    commanded: np.ndarray | None = None
    filtered: np.ndarray | None = None
    count: int = 0
    first: float = float("nan")
    statistic: float = float("nan")
    detected: DetectedFailure | None = None
    failover: FailoverController | None = field(default=None, repr=False, compare=False)


def motion_residual(rate, accel, previous_rate, previous_accel, period: float) -> np.ndarray:
    """The residual of one period (see the module docstring): the measured y'' (the
    difference of y' over ``period`` s) minus the trapezoid of the model's y'' at its two
    ends. rate, previous_rate: y' (n_third,) rad/s or m/s; accel, previous_accel: y''
    (n_third,) rad/s^2 or m/s^2. Returns (n_third,) in the outputs' units per s^2."""
    return (np.asarray(rate) - previous_rate) / period - 0.5 * (np.asarray(accel) + previous_accel)


def single_joint_fit(matrix: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d, misfit) per joint: d_j (n_q,) N m = A_j . r / |A_j|^2, the torque error of joint j
    alone that best explains ``residual`` r (n_third,) through ``matrix`` A (n_third, n_q),
    and misfit_j (n_q,) = |r - A_j d_j| / |r| (1 for a column of zeros)."""
    norms = np.einsum("ij,ij->j", matrix, matrix)
    safe = np.where(norms > 0, norms, 1.0)
    d = np.where(norms > 0, residual @ matrix / safe, 0.0)
    size = max(float(np.linalg.norm(residual)), 1e-300)
    misfit = np.linalg.norm(residual[:, None] - matrix * d[None, :], axis=0) / size
    return d, misfit


@dataclass(frozen=True)
class DetectingFailoverController:
    """The paper's law until the detector's alarm, the reduced law of the identified
    failure after it (see the module docstring). controller: the
    :class:`TrajectoryForceController`. detection: :class:`ResidualDetection`. selector:
    ``selector(failure) -> InternalSelection`` for the identified failure (time: the alarm;
    the analysis layer chooses over the rest of the desired path); None: over the state at
    the alarm alone. keep: internal coordinates to keep (names), passed to the identified
    failure. A controller with memory (``initial_memory``, ``evaluate(t, x, memory)``):
    x (3 n_q,) = [q, q_dot, tau] of which it reads q and q_dot; u (n_q,) N m/s."""

    controller: TrajectoryForceController
    detection: ResidualDetection = field(default_factory=ResidualDetection)
    selector: Callable[[ActuatorFailure], InternalSelection] | None = field(
        default=None, compare=False)
    keep: tuple[str, ...] | None = None

    def __post_init__(self):
        instance_of(self.controller, TrajectoryForceController, "controller")
        instance_of(self.detection, ResidualDetection, "detection")
        if self.selector is not None and not callable(self.selector):
            raise ParameterError(f"selector = {self.selector!r}: expected a callable "
                                 "selector(failure) -> InternalSelection")

    @property
    def force_setpoint(self):
        return self.controller.force_setpoint

    @property
    def internal_forces(self):
        return self.controller.internal_forces

    @property
    def system(self):
        return self.controller.system

    @property
    def linearization(self):
        return self.controller.linearization

    @property
    def state_size(self) -> int:
        return self.controller.state_size

    def initial_memory(self, x=None, *, torque_limit=np.inf,
                       control_period: float = 1e-3) -> DetectionMemory:
        """The start: the commanded torque state is x's (the start torques the simulator
        chose); torque_limit N m (one or one per joint); control_period s."""
        n = self.system.layout.joints
        tau = (np.zeros(n) if x is None else
               as_vector(x, self.state_size, "x")[self.system.layout.tau].copy())
        limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)).copy()
        period = positive(control_period, "control_period", "s")
        self.detection.check_period(period)
        return DetectionMemory(tau, limit, period)

    def _identify(self, t: float, memory: DetectionMemory, matrix, change, x):
        """The alarm: the joint whose column fits the residual's change, its mode and
        torque, and the reduced law (selector) for it."""
        _, misfit = single_joint_fit(matrix, change)
        dead = int(np.argmin(misfit))
        assert memory.history is not None and memory.commanded is not None
        mode, onset, torque, _ = fit_onset(memory.history - memory.history[0], matrix[:, dead],
                                           memory.commanded[:, dead],
                                           self.detection.gain(memory.period))
        name = self.system.mechanism.joint_names[dead]
        failure = ActuatorFailure(t, name, mode, keep=self.keep)
        if self.selector is not None:
            selection = self.selector(failure)
        else:
            selection = select_internal(self.controller, failure, self.linearization.Phi(x))
        # mode: a string in the signature, the enum after ActuatorFailure's init
        start = t - (len(memory.commanded) - onset) * memory.period
        found = DetectedFailure(t, memory.first, start, name,
                                failure.mode.value,  # type: ignore[attr-defined]
                                torque,
                                memory.statistic, tuple(float(m) for m in misfit))
        return found, FailoverController(self.controller, failure, selection)

    def _detect(self, t: float, x: np.ndarray, memory: DetectionMemory) -> DetectionMemory:
        """One sample of the detector on x = [q, q_dot, tau_c]."""
        system, layout, rule = self.system, self.linearization.layout, self.detection
        phi, _, z = self.linearization.evaluate(x)
        rate, accel = z[layout.third[:, 1]], z[layout.third[:, 2]]
        history, commanded, filtered = memory.history, memory.commanded, memory.filtered
        if memory.rate is not None:
            residual = motion_residual(rate, accel, memory.rate, memory.accel, memory.period)
            filtered = residual if filtered is None else \
                filtered + rule.gain(memory.period) * (residual - filtered)
            tau = x[system.layout.tau]
            history = (filtered[None] if history is None else
                       np.vstack([history, filtered])[-(LOOK_BACK * rule.window + 1):])
            commanded = (tau[None] if commanded is None else
                         np.vstack([commanded, tau])[-(LOOK_BACK * rule.window + 1):])
        changes = {"rate": rate, "accel": accel, "history": history, "commanded": commanded,
                   "filtered": filtered}
        armed = t >= rule.armed_after * (1 - 1e-12) and history is not None and \
            len(history) > rule.window
        if not armed:
            return dataclasses.replace(memory, **changes)
        assert history is not None                        # armed implies a history
        matrix = phi[system.third_order]
        change = history[-1] - history[-(rule.window + 1)]
        statistic = float(np.linalg.norm(np.linalg.lstsq(matrix, change, rcond=None)[0]))
        count = memory.count + 1 if statistic > rule.threshold else 0
        first = t if count == 1 else memory.first
        memory = dataclasses.replace(memory, **changes, count=count, first=first,
                                     statistic=statistic)
        if count >= rule.consecutive:
            found, failover = self._identify(t, memory, matrix, change, x)
            memory = dataclasses.replace(memory, detected=found, failover=failover)
        return memory

    def evaluate(self, t: float, x, memory: DetectionMemory | None = None) -> ControlOutput:
        """Output at time t (s), measured x (3 n_q,) and ``memory`` (default: the start's);
        the output's ``memory`` is the next sample's. Raises SingularConfigurationError as
        the laws do."""
        x = as_vector(x, self.state_size, "x")
        if memory is None:
            memory = self.initial_memory(x)
        elif not isinstance(memory, DetectionMemory):
            raise ParameterError(f"memory = a {type(memory).__name__}: expected a "
                                 "DetectionMemory")
        layout = self.system.layout
        tau = memory.tau.copy()
        failover = memory.failover                       # set together with memory.detected
        if memory.detected is not None:
            assert failover is not None
            tau[failover.failure.joint_index(self.system.mechanism)] = memory.detected.torque
        own = np.concatenate([x[layout.q], x[layout.q_dot], tau])
        if memory.detected is None:
            memory = self._detect(t, own, memory)
        if memory.detected is None:
            output = self.controller.evaluate(t, own)
        else:
            failover = memory.failover
            assert failover is not None
            dead = failover.failure.joint_index(self.system.mechanism)
            tau[dead] = memory.detected.torque
            own[layout.tau] = tau
            output = failover.evaluate(t, own)
        assert output.u is not None                      # the laws wrapped here give rates
        following = np.clip(tau + output.u * memory.period, -memory.limit, memory.limit)
        return dataclasses.replace(output, memory=dataclasses.replace(memory, tau=following))

    def __call__(self, t: float, x, memory: DetectionMemory | None = None) -> np.ndarray:
        """Torque rates u (n_q,) N m/s."""
        u = self.evaluate(t, x, memory).u
        assert u is not None
        return u
