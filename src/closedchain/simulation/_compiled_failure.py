"""A declared actuator failure in the compiled closed loop (see :mod:`.compiled_loop`).

The loop with a :class:`~closedchain.control.actuator_loss.FailoverController` (told the
failure time) on a :class:`~.failing_plant.FailingPlant` is two rollouts: the healthy
loop up to the failure sample K, then, from the state at K with the dead joint's torque
failed (zero, or held: "stuck"), the loop whose plant applies no rate to that joint and
whose law is the reduced one (:func:`closedchain.control.compiled.failover_law_function`;
the full law where the failure does not switch). A failure inside a control period
(:class:`~.failing_plant.FailingPlant` splits that period) and the residual detector are
refused with one line.
"""

from __future__ import annotations

import numpy as np

from ..control.actuator_loss import TIME_TOLERANCE, FailoverController, FailureMode
from ..errors import ParameterError
from .failing_plant import FailingPlant

__all__ = ["FailureRun", "unwrap"]


def unwrap(plant, controller) -> tuple:
    """(plant, controller, failover or None) of :func:`~.compiled_loop.simulate_compiled`'s
    arguments: a FailingPlant with the FailoverController of the same failure gives its
    wrapped plant and controller and the failover; either alone, or the residual
    detector, raises ParameterError with one line."""
    failing, failover = isinstance(plant, FailingPlant), isinstance(controller, FailoverController)
    if hasattr(controller, "detection") and hasattr(controller, "selector"):
        raise ParameterError(
            f"controller = {type(controller).__name__}: the compiled loop "
            "runs a declared failure (FailoverController); run the residual "
            "detector with simulate"
        )
    if not (failing or failover):
        return plant, controller, None
    if not (failing and failover) or plant.failure != controller.failure:
        raise ParameterError(
            f"plant = {type(plant).__name__}, controller = "
            f"{type(controller).__name__}: the compiled loop needs the "
            "FailingPlant and the FailoverController of one failure"
        )
    return plant.plant, controller.controller, controller


class FailureRun:
    """The failure's parts of a compiled run: the dead joint, the failure sample and the
    reduced output set's mask (see the module docstring)."""

    def __init__(self, failover: FailoverController, plant, period: float):
        if not isinstance(failover, FailoverController):
            raise ParameterError(
                f"failover = {type(failover).__name__}: expected a FailoverController (a declared failure)"
            )
        base = failover.controller
        if getattr(base, "integral", None) is not None or getattr(base, "adaptation", None) is not None:
            raise ParameterError(
                "[actuator_failure] with integral action or [adaptation]: the "
                "compiled loop switches the paper's law only; run it with "
                "simulate"
            )
        failure = failover.failure
        self.failover, self.failure = failover, failure
        self.dead = failure.joint_index(plant.model)
        k = int(np.ceil(failure.time / period - TIME_TOLERANCE))
        if not failure.active(k * period) or k * period - failure.time > TIME_TOLERANCE * period:
            raise ParameterError(
                f"actuator_failure time = {failure.time:g} s: the compiled "
                f"loop fails a joint at a control sample (a multiple of the "
                f"{period:g} s period); run it with simulate"
            )
        self.sample = k
        internal = base.system.internal
        selection = failover.selection  # set where the failure switches
        kept = set(selection.rows) if failure.switch and selection else set(internal)
        self.kept = np.array([i in kept for i in internal])

    def law(self):
        """The controller of the loop after the failure: the failover (its reduced law) or,
        without switching, the base controller."""
        return self.failover if self.failure.switch else self.failover.controller

    def failed(self, x, layout) -> np.ndarray:
        """The state x at the failure sample with the dead joint's torque failed."""
        x = np.array(x, dtype=float)
        if self.failure.mode is FailureMode.ZERO:
            x[layout.tau.start + self.dead] = 0.0
        return x

    def controlled(self, n: int, count: int) -> np.ndarray:
        """(n, count) bool: the internal coordinates the law controls at each sample."""
        mask = np.ones((n, count), dtype=bool)
        mask[min(self.sample, n) :] = self.kept
        return mask
