"""The detecting failover controller (private: the API is
:mod:`closedchain.control.failure_detection`, whose docstring describes the detector).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..._checks import as_vector, instance_of, positive
from ...errors import ParameterError
from .._failure_fit import fit_onset
from .._wrapped import _WrappedController
from ..actuator_loss import ActuatorFailure, FailoverController, InternalSelection, select_internal
from ..controller import ControlOutput, TrajectoryForceController
from ._records import DetectedFailure, DetectionMemory, ResidualDetection, motion_residual, single_joint_fit

#: Windows of observer residuals the onset fit looks back over (:mod:`closedchain.control.
#: _failure_fit`): a stuck joint's alarm comes up to a window after its onset, and the fit
#: needs the onset inside what it sees to find the held torque.
LOOK_BACK = 2


@dataclass(frozen=True)
class DetectingFailoverController(_WrappedController):
    """The paper's law until the detector's alarm, the reduced law of the identified
    failure after it (see the module docstring). A controller with memory
    (``initial_memory``, ``evaluate(t, x, memory)``): x (3 n_q,) = [q, q_dot, tau] of which
    it reads q and q_dot; u (n_q,) N m/s.

    Attributes
    ----------
    controller : TrajectoryForceController
    detection : ResidualDetection
    selector : callable, optional
        ``selector(failure) -> InternalSelection`` for the identified failure (time: the
        alarm; the analysis layer chooses over the rest of the desired path); None: over
        the state at the alarm alone.
    keep : tuple of str, optional
        Internal coordinates to keep (names), passed to the identified failure.

    Raises
    ------
    ParameterError
        A controller, detection or selector of the wrong type.
    """

    controller: TrajectoryForceController
    detection: ResidualDetection = field(default_factory=ResidualDetection)
    selector: Callable[[ActuatorFailure], InternalSelection] | None = field(default=None, compare=False)
    keep: tuple[str, ...] | None = None

    def __post_init__(self):
        instance_of(self.controller, TrajectoryForceController, "controller")
        instance_of(self.detection, ResidualDetection, "detection")
        if self.selector is not None and not callable(self.selector):
            raise ParameterError(
                f"selector = {self.selector!r}: expected a callable selector(failure) -> InternalSelection"
            )

    def initial_memory(self, x=None, *, torque_limit=np.inf, control_period: float = 1e-3) -> DetectionMemory:
        """The detector's state at the start.

        Parameters
        ----------
        x : array_like, shape (3 n_q,), optional
            The start state; its torques (the simulator's start torques) are the commanded
            torque state (None: zeros).
        torque_limit : float or array_like
            N m, one or one per joint (n_q).
        control_period : float
            s.

        Returns
        -------
        DetectionMemory

        Raises
        ------
        ParameterError
            A non-positive period, or a time constant too long for the window
            (:meth:`ResidualDetection.check_period`).
        """
        n = self.system.layout.joints
        tau = np.zeros(n) if x is None else as_vector(x, self.state_size, "x")[self.system.layout.tau].copy()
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
        mode, onset, torque, _ = fit_onset(
            memory.history - memory.history[0],
            matrix[:, dead],
            memory.commanded[:, dead],
            self.detection.gain(memory.period),
        )
        name = self.system.mechanism.joint_names[dead]
        failure = ActuatorFailure(t, name, mode, keep=self.keep)
        if self.selector is not None:
            selection = self.selector(failure)
        else:
            selection = select_internal(self.controller, failure, self.linearization.Phi(x))
        # mode: a string in the signature, the enum after ActuatorFailure's init
        start = t - (len(memory.commanded) - onset) * memory.period
        found = DetectedFailure(
            t,
            memory.first,
            start,
            name,
            failure.mode.value,  # type: ignore[attr-defined]
            torque,
            memory.statistic,
            tuple(float(m) for m in misfit),
        )
        return found, FailoverController(self.controller, failure, selection)

    def _detect(self, t: float, x: np.ndarray, memory: DetectionMemory) -> DetectionMemory:
        """One sample of the detector on x = [q, q_dot, tau_c]."""
        system, layout, rule = self.system, self.linearization.layout, self.detection
        phi, _, z = self.linearization.evaluate(x)
        rate, accel = z[layout.third[:, 1]], z[layout.third[:, 2]]
        history, commanded, filtered = memory.history, memory.commanded, memory.filtered
        if memory.rate is not None:
            residual = motion_residual(rate, accel, memory.rate, memory.accel, memory.period)
            filtered = (
                residual if filtered is None else filtered + rule.gain(memory.period) * (residual - filtered)
            )
            tau = x[system.layout.tau]
            history = (
                filtered[None]
                if history is None
                else np.vstack([history, filtered])[-(LOOK_BACK * rule.window + 1) :]
            )
            commanded = (
                tau[None]
                if commanded is None
                else np.vstack([commanded, tau])[-(LOOK_BACK * rule.window + 1) :]
            )
        changes = {
            "rate": rate,
            "accel": accel,
            "history": history,
            "commanded": commanded,
            "filtered": filtered,
        }
        armed = t >= rule.armed_after * (1 - 1e-12) and history is not None and len(history) > rule.window
        if not armed:
            return dataclasses.replace(memory, **changes)
        assert history is not None  # armed implies a history
        matrix = phi[system.third_order]
        change = history[-1] - history[-(rule.window + 1)]
        statistic = float(np.linalg.norm(np.linalg.lstsq(matrix, change, rcond=None)[0]))
        count = memory.count + 1 if statistic > rule.threshold else 0
        first = t if count == 1 else memory.first
        memory = dataclasses.replace(memory, **changes, count=count, first=first, statistic=statistic)
        if count >= rule.consecutive:
            found, failover = self._identify(t, memory, matrix, change, x)
            memory = dataclasses.replace(memory, detected=found, failover=failover)
        return memory

    def evaluate(self, t: float, x, memory: DetectionMemory | None = None) -> ControlOutput:
        """The law's output at one sample, with the detector's next state.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            Measured [q, q_dot, tau] (rad, rad/s, N m); tau is not read.
        memory : DetectionMemory, optional
            Default: the start's (:meth:`initial_memory` of x).

        Returns
        -------
        ControlOutput
            Its ``u`` (n_q,) N m/s; its ``memory`` the next sample's.

        Raises
        ------
        ParameterError
            A memory that is not a DetectionMemory.
        SingularConfigurationError
            As the laws do.
        """
        x = as_vector(x, self.state_size, "x")
        if memory is None:
            memory = self.initial_memory(x)
        elif not isinstance(memory, DetectionMemory):
            raise ParameterError(f"memory = a {type(memory).__name__}: expected a DetectionMemory")
        layout = self.system.layout
        tau = memory.tau.copy()
        failover = memory.failover  # set together with memory.detected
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
        assert output.u is not None  # the laws wrapped here give rates
        following = np.clip(tau + output.u * memory.period, -memory.limit, memory.limit)
        return dataclasses.replace(output, memory=dataclasses.replace(memory, tau=following))

    def __call__(self, t: float, x, memory: DetectionMemory | None = None) -> np.ndarray:
        """The torque rates at one sample.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            Measured [q, q_dot, tau].
        memory : DetectionMemory, optional

        Returns
        -------
        ndarray, shape (n_q,)
            u, N m/s.
        """
        u = self.evaluate(t, x, memory).u
        assert u is not None
        return u
