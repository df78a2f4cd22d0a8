"""A plant whose one actuator fails at a known time: any plant, through the Plant protocol.

:class:`FailingPlant` wraps a plant (reduced, MuJoCo, Pinocchio) and applies an
:class:`~closedchain.control.actuator_loss.ActuatorFailure`: from the failure time on, the
dead joint's torque *state* is zero (mode "zero") or held at its value at the failure time
(mode "stuck"), and whatever rate the controller commands for it is ignored. It is the
torque state that fails, not only what reaches the motors (the project's saturation rule):
the observation reports the torque the joint really applies, and a torque-commanding
controller's write to it is overridden. A failure inside a control period splits that
period: the plant runs to the failure time with the held command, the failure applies, and
the rest of the period follows. The observation at the failure time already shows the
failed torque (the value just after the jump, the trajectories' convention).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import has_methods, instance_of
from ..control.actuator_loss import TIME_TOLERANCE, ActuatorFailure, FailureMode
from .plant import Observation

__all__ = ["FailingPlant", "FailingPlantData"]


@dataclass
class FailingPlantData:
    """Mutable data of a :class:`FailingPlant`. ``tau`` (n_q,) N m is the inner torque
    state (writable: a written torque keeps the dead joint's failed value).

    Attributes
    ----------
    inner : object
        The wrapped plant's data.
    joint : int
        The dead joint's index.
    time : float
        Time since the start, s.
    failed : bool
        Whether the actuator has failed.
    held : float
        The dead joint's torque from then on, N m.
    """

    inner: Any  # the wrapped plant's own data (whatever its reset returns)
    joint: int
    time: float = 0.0
    failed: bool = False
    held: float = 0.0

    @property
    def tau(self) -> np.ndarray:
        return self.inner.tau

    @tau.setter
    def tau(self, value) -> None:
        value = np.array(value, dtype=float)
        if self.failed:
            value[self.joint] = self.held
        self.inner.tau = value


@dataclass(frozen=True)
class FailingPlant:
    """``plant`` with ``failure`` applied (see the module docstring). The Plant protocol:
    ``reset(q, pose, tau)``, ``step(data, u (n_q,) N m/s, period s)``, ``observe(data)``;
    ``model``, ``torque_limit`` and ``reports_closure`` are the wrapped plant's.

    Attributes
    ----------
    plant : Plant
        The wrapped plant (reduced, MuJoCo, Pinocchio).
    failure : ActuatorFailure
        Which joint fails, when (s) and how.
    joint : int
        The dead joint's index (set at init).
    """

    plant: Any  # any Plant (checked by has_methods; duck-typed like simulate's)
    failure: ActuatorFailure
    joint: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        has_methods(self.plant, ("reset", "step", "observe"), "plant", "a Plant (reset, step, observe)")
        instance_of(self.failure, ActuatorFailure, "failure")
        object.__setattr__(self, "joint", self.failure.joint_index(self.plant.model))

    @property
    def model(self):
        return self.plant.model

    @property
    def torque_limit(self):
        return self.plant.torque_limit

    @property
    def reports_closure(self) -> bool:
        return self.plant.reports_closure

    def _fail(self, data: FailingPlantData) -> None:
        """The failure happens now: the dead joint's torque state drops to zero or is held."""
        tau = np.array(data.inner.tau, dtype=float)
        data.held = 0.0 if self.failure.mode is FailureMode.ZERO else float(tau[self.joint])
        data.failed = True
        data.tau = tau

    def reset(self, q, pose, tau) -> FailingPlantData:
        """The wrapped plant's start; a failure at t = 0 applies at once.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            rad.
        pose : array_like, shape (pose_size,)
            m [, rad].
        tau : array_like, shape (n_q,)
            N m.

        Returns
        -------
        FailingPlantData
        """
        data = FailingPlantData(self.plant.reset(q, pose, tau), self.joint)
        if self.failure.active(0.0):
            self._fail(data)
        return data

    def step(self, data: FailingPlantData, u, period: float) -> None:
        """Advance by ``period`` of held torque rate ``u``; the dead joint's rate is zero
        once it has failed (a period the failure falls in is split there).

        Parameters
        ----------
        data : FailingPlantData
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.
        """
        u = np.array(u, dtype=float)
        end, shortest = data.time + period, TIME_TOLERANCE * period  # shorter: rounding
        if not data.failed and self.failure.active(end):
            before = self.failure.time - data.time
            if before >= period - shortest:  # at the end of this period
                self.plant.step(data.inner, u, period)
                period = 0.0
            elif before > shortest:  # inside it: split there
                self.plant.step(data.inner, u, before)
                period -= before
            self._fail(data)
        if data.failed:
            u[self.joint] = 0.0
            data.tau = data.inner.tau  # held exactly, whatever was written
        if period > 0.0:
            self.plant.step(data.inner, u, period)
        if data.failed:
            data.tau = data.inner.tau
        data.time = end

    def observe(self, data: FailingPlantData) -> Observation:
        """The wrapped plant's observation (its torque: the failed joint's real torque).

        Parameters
        ----------
        data : FailingPlantData

        Returns
        -------
        Observation
        """
        return self.plant.observe(data.inner)
