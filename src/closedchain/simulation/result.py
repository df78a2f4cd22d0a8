"""Result of a closed-loop run: time-major arrays, a status, and the CSV writer."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

__all__ = ["SimulationResult", "TIMESERIES_COLUMNS"]

#: Columns of ``timeseries.csv``, one row per control sample, SI units:
#: t [s]; x, y, x_d, y_d [m]; vx, vy, vx_d, vy_d [m/s]; theta1..4 [rad];
#: tau1..4 [N m] (the saturated torque state = applied torque);
#: F1x, F1y (left arm on object), F2x, F2y (right arm on object),
#: FIx, FIy = F1 - F2 and the set-point FIx_d, FIy_d [N].
TIMESERIES_COLUMNS = (
    "t,x,y,x_d,y_d,vx,vy,vx_d,vy_d,theta1,theta2,theta3,theta4,tau1,tau2,tau3,tau4,"
    "F1x,F1y,F2x,F2y,FIx,FIy,FIx_d,FIy_d"
).split(",")


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run; every array is time-major with ``n`` rows (one per control sample).

    time (n,) s; position, position_desired (n, 2) m; velocity, velocity_desired
    (n, 2) m/s; theta (n, 4) rad; theta_dot (n, 2) rad/s (left arm); torque (n, 4)
    N m; torque_rate (n, 4) N m/s (u applied after the sample); force_left,
    force_right, interaction_force, interaction_force_desired (n, 2) N;
    condition_number (n,) of Phi; closure_error (n,) m, the distance between the right
    tip and the object (zero for the reduced model). ``status`` is "success" or "failed"; on
    failure ``message`` says why and the arrays stop at the last good sample.
    """

    time: np.ndarray
    position: np.ndarray
    position_desired: np.ndarray
    velocity: np.ndarray
    velocity_desired: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    torque_rate: np.ndarray
    force_left: np.ndarray
    force_right: np.ndarray
    interaction_force: np.ndarray
    interaction_force_desired: np.ndarray
    condition_number: np.ndarray
    closure_error: np.ndarray
    torque_limit: float
    control_period: float
    reports_closure: bool = False
    status: str = "success"
    message: str = ""

    @property
    def success(self) -> bool:
        return self.status == "success"

    @property
    def position_error(self) -> np.ndarray:
        """|p - p_d| (n,) m."""
        return np.linalg.norm(self.position - self.position_desired, axis=1)

    @property
    def force_error(self) -> np.ndarray:
        """|F_I - F_I,d| (n,) N."""
        return np.linalg.norm(self.interaction_force - self.interaction_force_desired, axis=1)

    @property
    def columns(self) -> list[str]:
        """Column names of :meth:`table`: :data:`TIMESERIES_COLUMNS`, plus ``closure_error``
        (m) for plants that enforce the closure numerically (the engines)."""
        return TIMESERIES_COLUMNS + (["closure_error"] if self.reports_closure else [])

    def table(self) -> np.ndarray:
        """The rows of ``timeseries.csv`` as an (n, len(columns)) array in :attr:`columns` order."""
        blocks = [self.time, self.position, self.position_desired, self.velocity,
                  self.velocity_desired, self.theta, self.torque, self.force_left,
                  self.force_right, self.interaction_force, self.interaction_force_desired]
        if self.reports_closure:
            blocks.append(self.closure_error)
        return np.column_stack(blocks)

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write ``timeseries.csv`` (header :attr:`columns`, SI units)."""
        table = self.table()
        if not np.all(np.isfinite(table)):
            raise ValueError("refusing to write non-finite values to timeseries.csv")
        np.savetxt(path, table, delimiter=",", header=",".join(self.columns),
                   comments="", fmt="%.10g")
