"""What a wrapper of a :class:`~closedchain.control.TrajectoryForceController` forwards to
it (private: a base class of the failover controllers, which switch its law but keep its
task, channels and linearization)."""

from __future__ import annotations

from typing import Any


class _WrappedController:
    """The controller protocol's properties (and what the simulator and the metrics read)
    of the wrapped ``controller``: its force set-point, internal-force definition,
    extended system, linearization and state size."""

    controller: Any  # the wrapper's field: the TrajectoryForceController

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
