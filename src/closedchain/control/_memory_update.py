"""The augmented controller's memory update (a base class of
:class:`~closedchain.control.augmented.AugmentedController`): the integrators, the mass
estimate's normalized-gradient step (:mod:`.adaptive`) and the inertial law's
least-squares step (:mod:`.inertial`) over the period that ends at a sample."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from .adaptive import MassAdaptation, ParametricLinearization, nlms_step
from .inertial import InertialRegression, estimate_in_use, rls_step
from .integral import IntegralAction, integral_update, torques_at_limit

if TYPE_CHECKING:
    from .augmented import ControllerMemory
    from .feedback import LinearizingFeedback
    from .outputs import ExtendedSystem


class _MemoryUpdate:
    """AugmentedController's next memory; the fields are AugmentedController's."""

    # AugmentedController's fields and properties, declared for the type checker
    integral: IntegralAction | None
    adaptation: MassAdaptation | None
    parametric: ParametricLinearization | None
    mass_range: tuple | None
    inertial: InertialRegression | None
    inertial_range: np.ndarray | None
    com_radius: float | None
    linearization: LinearizingFeedback

    if TYPE_CHECKING:

        @property
        def system(self) -> ExtendedSystem: ...

    def _next_memory(self, memory: ControllerMemory, x, error, y, dz) -> ControllerMemory:
        h = memory.control_period
        tau = x[self.system.layout.tau]
        at_limit = torques_at_limit(tau, memory.torque_limit)
        saturated = bool(np.any(at_limit))
        integral = memory.integral
        if self.integral is not None:
            integral = integral_update(
                integral,
                error,
                h,
                saturated=saturated,
                anti_windup=self.integral.anti_windup,
                bumpless=memory.bumpless,
            )
        changes = {"integral": integral, "at_limit": at_limit}
        if self.inertial is not None:
            changes.update(self._inertial_update(memory, x, at_limit))
        if self.parametric is not None:
            rate, acceleration = y[:, 1], y[:, 2]
            regressor = dz[self.linearization.layout.third[:, 2]]
            estimate = memory.inverse_mass
            entered = memory.at_limit is not None and bool(np.any(at_limit & ~memory.at_limit))
            if memory.rate is not None and not entered:
                # (type: ignore: the regressor, rates and mass range are set with the adaptation)
                earlier = memory.acceleration + memory.regressor * (  # type: ignore[operator]
                    estimate - memory.inverse_mass_then  # type: ignore[operator]
                )
                low, high = self.mass_range[1:]  # type: ignore[index]  # set with its option (__post_init__)
                estimate = nlms_step(
                    estimate,
                    (rate - memory.rate) / h,
                    0.5 * (acceleration + earlier),
                    0.5 * (regressor + memory.regressor),
                    self.adaptation.gain,  # type: ignore[union-attr]
                    (1.0 / high, 1.0 / low),
                )
            changes.update(
                rate=rate,
                acceleration=acceleration,
                regressor=regressor,
                inverse_mass_then=memory.inverse_mass,
                inverse_mass=estimate,
            )
        return dataclasses.replace(memory, **changes)

    def _inertial_update(self, memory: ControllerMemory, x, at_limit) -> dict:
        """The least-squares step of :mod:`.inertial` over the period that ends at x: the
        regression averaged over both ends at the measured mean pose acceleration."""
        # (type: ignore[union-attr]: inertial and its range are set together, __post_init__)
        rate = self.inertial.regression(x, np.zeros(3))[0]  # type: ignore[union-attr]
        changes = {"rate": rate, "state": x.copy()}
        entered = memory.at_limit is not None and bool(np.any(at_limit & ~memory.at_limit))
        if memory.state is None or entered:
            return changes
        mean = (rate - memory.rate) / memory.control_period
        _, rho_now, y_now = self.inertial.regression(x, mean)  # type: ignore[union-attr]
        _, rho_then, y_then = self.inertial.regression(memory.state, mean)  # type: ignore[union-attr]
        theta, covariance = rls_step(
            memory.parameters, memory.covariance, 0.5 * (y_now + y_then), -0.5 * (rho_now + rho_then)
        )
        mass, inertia, com = estimate_in_use(theta, self.inertial_range, self.com_radius)
        changes.update(
            parameters=theta, covariance=covariance, inverse_mass=1.0 / mass, inertia=inertia, com=com
        )
        return changes
