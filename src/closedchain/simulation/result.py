"""Result of a closed-loop run of any chain: time-major arrays, their names, the CSV writer."""

from __future__ import annotations

import os
from dataclasses import dataclass

from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .limits import Failure

__all__ = [
    "RunLayout",
    "RunStatus",
    "SimulationResult",
    "force_error",
    "timeseries_columns",
    "tracking_error",
]


class RunStatus(str, Enum):
    """How a run ended (a str, so ``status == "success"`` reads as before; ``.value`` is what
    metrics.json and the tables hold). SUCCESS: it ran to the end within its tolerances;
    FAILED: it could not go on (:mod:`.limits`: a non-finite state, a singular decoupling
    matrix, a lost closure, an assembly-mode change, an open closure on an engine, a
    divergence); OUT_OF_TOLERANCE: it ran to the end but missed a tolerance; INTERRUPTED:
    Ctrl-C stopped it (the samples so far are kept)."""

    SUCCESS = "success"
    FAILED = "failed"
    OUT_OF_TOLERANCE = "out_of_tolerance"
    INTERRUPTED = "interrupted"

    def __str__(self) -> str:
        return self.value


def tracking_error(position, desired):
    """Position error |p - p_d| (one definition for the reference and compiled loops).

    Parameters
    ----------
    position, desired : ndarray, shape (n, 2)
        Rows, m; or one CasADi 2-vector each (the compiled summary's metric).

    Returns
    -------
    ndarray, shape (n,)
        m (a CasADi scalar for CasADi input).
    """
    if isinstance(position, np.ndarray):
        return np.linalg.norm(position - desired, axis=-1)
    import casadi as ca

    return ca.norm_2(position - desired)


def force_error(internal, desired, controlled=None):
    """Internal-force error |t - t_d| (the Euclidean norm of the controlled coordinates).

    Parameters
    ----------
    internal, desired : ndarray, shape (n, n_int)
        Rows, N (N m for internal moments); or CasADi vectors.
    controlled : ndarray, shape (n, n_int), optional
        numpy only, bool: the coordinates the law controls (an actuator lost gives one
        up); only they are counted. None: all.

    Returns
    -------
    ndarray, shape (n,)
        N (N m mixed in for internal moments).
    """
    if isinstance(internal, np.ndarray):
        difference = np.asarray(internal) - desired
        if controlled is not None:
            difference = np.where(controlled, difference, 0.0)
        return np.linalg.norm(difference, axis=-1)
    import casadi as ca

    return ca.norm_2(internal - desired)


@dataclass(frozen=True)
class RunLayout:
    """Names of a run's columns.

    Attributes
    ----------
    pose : tuple of str, shape (pose_size,)
        The object pose coordinates (``x``, ``y`` [, ``angle``]).
    joints : tuple of str, shape (n_q,)
        The joints, in :attr:`Mechanism.joint_names` order (theta1..theta_n in the CSV).
    wrenches : tuple of str, shape (n_c,)
        The grasp wrenches: ``F<k>x``, ``F<k>y`` [, ``M<k>``] for grasp k from 1.
    internal : tuple of str, shape (n_int,)
        The internal coordinates.
    """

    pose: tuple[str, ...]
    joints: tuple[str, ...]
    wrenches: tuple[str, ...]
    internal: tuple[str, ...]

    @classmethod
    def of(cls, mechanism, internal_names) -> "RunLayout":
        """The layout of a run of ``mechanism`` with the given internal-coordinate names.

        Parameters
        ----------
        mechanism : Mechanism
        internal_names : sequence of str
            :func:`~closedchain.model.internal.internal_names`.

        Returns
        -------
        RunLayout
        """
        pose = ("x", "y", "angle")[: mechanism.object.pose_size]
        wrenches = []
        for k, grasp in enumerate(mechanism.grasps, start=1):
            wrenches += [f"F{k}x", f"F{k}y"] + ([f"M{k}"] if grasp.kind.constraints == 3 else [])
        return cls(pose, tuple(mechanism.joint_names), tuple(wrenches), tuple(internal_names))


def timeseries_columns(layout: RunLayout, *, closure: bool = False) -> list[str]:
    """Columns of ``timeseries.csv``, one row per control sample, SI units.

    t [s]; pose x, y [m] (angle [rad]) and the desired pose (``_d``); velocity vx, vy [m/s]
    (omega [rad/s]) and the desired one; theta1..theta_n [rad]; tau1..tau_n [N m] (the
    saturated torque state = applied torque); per grasp k the arm's wrench on the object
    F<k>x, F<k>y [N] (M<k> [N m] for a rigid grasp); the internal coordinates [N, N m] and
    their set-points (``_d``); closure_error [m] for engines.

    Parameters
    ----------
    layout : RunLayout
    closure : bool
        Add the closure_error column.

    Returns
    -------
    list of str
        1 + 4 pose_size + 2 n_q + n_c + 2 n_int names (+ 1 with ``closure``).
    """
    rates = ("vx", "vy", "omega")[: len(layout.pose)]
    joints = [f"theta{k + 1}" for k in range(len(layout.joints))]
    torques = [f"tau{k + 1}" for k in range(len(layout.joints))]
    return [
        "t",
        *layout.pose,
        *(f"{p}_d" for p in layout.pose),
        *rates,
        *(f"{r}_d" for r in rates),
        *joints,
        *torques,
        *layout.wrenches,
        *layout.internal,
        *(f"{i}_d" for i in layout.internal),
    ] + (["closure_error"] if closure else [])


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run; every array is time-major with ``n`` rows (one per control sample).

    Attributes
    ----------
    time : ndarray, shape (n,)
        s.
    pose, pose_desired : ndarray, shape (n, pose_size)
        m [, rad].
    pose_rate, pose_rate_desired : ndarray, shape (n, pose_size)
        m/s [, rad/s].
    theta, theta_dot : ndarray, shape (n, n_q)
        All joints, rad and rad/s.
    torque : ndarray, shape (n, n_q)
        N m.
    torque_rate : ndarray, shape (n, n_q)
        N m/s (u applied after the sample).
    wrenches : ndarray, shape (n, n_c)
        N [, N m].
    internal, internal_desired : ndarray, shape (n, n_int)
        N [, N m].
    condition_number : ndarray, shape (n,)
        cond(Phi) (dimensionless).
    closure_error : ndarray, shape (n,)
        m (zero for the reduced plant).
    layout : RunLayout
        The columns' names.
    torque_limit : float or tuple of float
        N m.
    control_period : float
        s.
    reports_closure : bool
        The CSV has a closure_error column (engines).
    status : RunStatus
        Unless SUCCESS, ``message`` says why and the arrays stop at the last good sample.
    message : str
    failure : Failure or None
        The :class:`~.limits.Failure` behind the status (None for a success).
    internal_controlled : ndarray of bool, shape (n, n_int), optional
        The internal coordinates the law controlled at each sample (None: all at every
        sample; an actuator lost gives one up), the ones :attr:`force_error` counts.
    controller_memory : tuple
        Per sample, the controller's memory after that sample's update
        (:class:`~closedchain.control.augmented.ControllerMemory`; empty for a controller
        without one).
    """

    time: np.ndarray
    pose: np.ndarray
    pose_desired: np.ndarray
    pose_rate: np.ndarray
    pose_rate_desired: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    torque: np.ndarray
    torque_rate: np.ndarray
    wrenches: np.ndarray
    internal: np.ndarray
    internal_desired: np.ndarray
    condition_number: np.ndarray
    closure_error: np.ndarray
    layout: RunLayout
    torque_limit: float | tuple
    control_period: float
    reports_closure: bool = False
    status: RunStatus = RunStatus.SUCCESS
    message: str = ""
    failure: Failure | None = None
    internal_controlled: np.ndarray | None = None
    controller_memory: tuple = ()

    @property
    def success(self) -> bool:
        """It ran to the end within its tolerances."""
        return self.status == RunStatus.SUCCESS

    @property
    def completed(self) -> bool:
        """It ran to the end (within its tolerances or not)."""
        return self.status in (RunStatus.SUCCESS, RunStatus.OUT_OF_TOLERANCE)

    def __post_init__(self):
        object.__setattr__(self, "status", RunStatus(self.status))

    # the paper's names
    @property
    def position(self) -> np.ndarray:
        """Object position p (n, 2) m."""
        return self.pose[:, 0:2]

    @property
    def position_desired(self) -> np.ndarray:
        """Desired object position p_d (n, 2) m."""
        return self.pose_desired[:, 0:2]

    @property
    def velocity(self) -> np.ndarray:
        """Object velocity (n, 2) m/s."""
        return self.pose_rate[:, 0:2]

    @property
    def velocity_desired(self) -> np.ndarray:
        """Desired object velocity (n, 2) m/s."""
        return self.pose_rate_desired[:, 0:2]

    @property
    def interaction_force(self) -> np.ndarray:
        """The internal coordinates (n, n_int): the paper's F_I = F1 - F2 for its five-bar."""
        return self.internal

    @property
    def interaction_force_desired(self) -> np.ndarray:
        """The internal set-points (n, n_int): the paper's F_I,d for its five-bar."""
        return self.internal_desired

    def grasp_wrench(self, k: int) -> np.ndarray:
        """Wrench of one grasp's arm on the object.

        Parameters
        ----------
        k : int
            Grasp, 0-based.

        Returns
        -------
        ndarray, shape (n, c)
            N [, N m]; c = 2 for a pin, 3 for a rigid grasp.
        """
        names = self.layout.wrenches
        columns = [i for i, name in enumerate(names) if name[1:].rstrip("xy") == str(k + 1)]
        return self.wrenches[:, columns]

    @property
    def force_left(self) -> np.ndarray:
        """F1 (n, 2): grasp 1's force (the paper's left arm)."""
        return self.grasp_wrench(0)[:, 0:2]

    @property
    def force_right(self) -> np.ndarray:
        """F2 (n, 2): grasp 2's force (the paper's right arm)."""
        return self.grasp_wrench(1)[:, 0:2]

    @property
    def position_error(self) -> np.ndarray:
        """|p - p_d| (n,) m."""
        return tracking_error(self.position, self.position_desired)

    @property
    def angle_error(self) -> np.ndarray:
        """|angle - angle_d| wrapped (n,) rad; zeros for a point object."""
        if self.pose.shape[1] < 3:
            return np.zeros(len(self.time))
        return np.abs(np.angle(np.exp(1j * (self.pose[:, 2] - self.pose_desired[:, 2]))))

    @property
    def force_error(self) -> np.ndarray:
        """|t - t_d| (n,) N (N m mixed for internal moments: the Euclidean norm) of the
        controlled internal coordinates (:attr:`internal_controlled`)."""
        return force_error(self.internal, self.internal_desired, self.internal_controlled)

    @property
    def columns(self) -> list[str]:
        """Column names of :meth:`table` (see :func:`timeseries_columns`)."""
        return timeseries_columns(self.layout, closure=self.reports_closure)

    def table(self) -> np.ndarray:
        """The rows of ``timeseries.csv`` in :attr:`columns` order.

        Returns
        -------
        ndarray, shape (n, n_columns)
            SI units; n_columns = len(:attr:`columns`).
        """
        blocks = [
            self.time,
            self.pose,
            self.pose_desired,
            self.pose_rate,
            self.pose_rate_desired,
            self.theta,
            self.torque,
            self.wrenches,
            self.internal,
            self.internal_desired,
        ]
        if self.reports_closure:
            blocks.append(self.closure_error)
        return np.column_stack(blocks)

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write ``timeseries.csv`` (header :attr:`columns`, SI units).

        Parameters
        ----------
        path : str or os.PathLike

        Raises
        ------
        ValueError
            A non-finite value (nothing is written).
        """
        table = self.table()
        if not np.all(np.isfinite(table)):
            raise ValueError("refusing to write non-finite values to timeseries.csv")
        np.savetxt(path, table, delimiter=",", header=",".join(self.columns), comments="", fmt="%.10g")
