"""The residual detector's settings, records and residual (private: the API is
:mod:`closedchain.control.failure_detection`, whose docstring derives them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..._checks import non_negative, positive, positive_integer
from ...errors import ParameterError
from ..actuator_loss import FailoverController


@dataclass(frozen=True)
class ResidualDetection:
    """How the residual detector decides (frozen).

    Attributes
    ----------
    threshold : float
        N m (> 0), on the least-squares torque error explaining the observer residual's
        change (default 3.4: 1.27 times the largest seen on the paper's healthy circle from
        0.3 s with the worst of everything a user's plant has: sensor noise of 1e-5 rad and
        1e-4 rad/s, a 2 ms input delay and +/-50 % object mass error, 2.68 N m; README "One
        actuator lost").
    consecutive : int
        Samples over it before the alarm.
    window : int
        Samples between the residual and the one it is compared with (50: 50 ms at 1 kHz,
        short against the path's 2 s period).
    armed_after : float
        s from the start before an alarm can fire (the start's transient).
    time_constant : float
        s, the observer's T = 1/K (default 0.01: the noise's residual 13 times smaller than
        unfiltered, 0.59 against 7.7 N m, a jump's alarm 1 ms later; 0: no filter, the bare
        residual of one period).
    """

    threshold: float = 3.4
    consecutive: int = 3
    window: int = 50
    armed_after: float = 0.3
    time_constant: float = 0.01

    def __post_init__(self):
        object.__setattr__(self, "threshold", positive(self.threshold, "actuator_failure threshold", "N m"))
        for name in ("consecutive", "window"):
            object.__setattr__(self, name, positive_integer(getattr(self, name), f"actuator_failure {name}"))
        object.__setattr__(
            self, "armed_after", non_negative(self.armed_after, "actuator_failure armed_after", "s")
        )
        object.__setattr__(
            self, "time_constant", non_negative(self.time_constant, "actuator_failure time_constant", "s")
        )

    def check_period(self, control_period: float) -> None:
        """Check the observer's time constant against the window it is compared over.

        Parameters
        ----------
        control_period : float
            s.

        Raises
        ------
        ParameterError
            ``time_constant`` over a third of ``window`` x ``control_period``: the
            residual's change over the window must hold 1 - exp(-3) = 95 % of a jump.
        """
        span = self.window * control_period
        if self.time_constant > span / 3 * (1 + 1e-12):
            raise ParameterError(
                f"actuator_failure time_constant = {self.time_constant:g} s: expected at most "
                f"a third of window x control_period = {self.window} x {control_period:g} s "
                f"/ 3 = {span / 3:g} s (the alarm compares the residual over the window)"
            )

    def gain(self, control_period: float) -> float:
        """The observer's per-sample gain: the exact sampling of the lag 1 / (1 + s T).

        Parameters
        ----------
        control_period : float
            h, s (the residual is held over each period).

        Returns
        -------
        float
            alpha = 1 - exp(-h / T), 1 (no filter) for T = 0.
        """
        if self.time_constant == 0.0:
            return 1.0
        return float(-np.expm1(-control_period / self.time_constant))


@dataclass(frozen=True)
class DetectedFailure:
    """What the detector found.

    Attributes
    ----------
    time, first, onset : float
        s: the alarm's (the sample the law switched at), the first of the consecutive
        samples over the threshold, the failure time of the best-fitting hypothesis
        (:mod:`closedchain.control._failure_fit`).
    joint, mode : str
        The dead joint ``arm.k``; "zero" or "stuck".
    torque, statistic : float
        N m: the dead joint's torque from then on; the statistic at the alarm.
    misfit : tuple of float, shape (n_q,)
        Per joint, relative: the single-joint fit of the residual (the identified joint's
        is the smallest).
    """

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
    """The detector's state from sample to sample.

    Attributes
    ----------
    tau, limit : ndarray, shape (n_q,)
        N m: the commanded torque state; the torque limit.
    period : float
        s, the control period.
    rate, accel, filtered : ndarray, shape (n_third,), optional
        The last sample's y' and model y'' (the outputs' units per s, s^2); this sample's
        observer residual (per s^2). None before the first sample.
    history : ndarray, shape (m, n_third), optional
        The last m observer residuals (m up to LOOK_BACK window + 1).
    commanded : ndarray, shape (m, n_q), optional
        The commanded torques at the same samples, N m.
    count : int
        Samples in a row over the threshold.
    first, statistic : float
        s, the first of them; N m, this sample's statistic (nan before it is armed).
    detected : DetectedFailure, optional
    failover : FailoverController, optional
        Both after the alarm.
    """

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
    difference of y' over ``period``) minus the trapezoid of the model's y'' at its two ends.

    Parameters
    ----------
    rate, previous_rate : array_like, shape (n_third,)
        y' now and a period before, rad/s or m/s.
    accel, previous_accel : array_like, shape (n_third,)
        The model's y'' at the same samples, rad/s^2 or m/s^2.
    period : float
        s.

    Returns
    -------
    ndarray, shape (n_third,)
        In the outputs' units per s^2.
    """
    return (np.asarray(rate) - previous_rate) / period - 0.5 * (np.asarray(accel) + previous_accel)


def single_joint_fit(matrix: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's torque error alone that best explains a residual, and its misfit.

    Parameters
    ----------
    matrix : ndarray, shape (n_third, n_q)
        A, Phi's third-order rows (the outputs' units per s^2 per N m).
    residual : ndarray, shape (n_third,)
        r (the outputs' units per s^2).

    Returns
    -------
    d : ndarray, shape (n_q,)
        d_j = A_j . r / |A_j|^2, N m.
    misfit : ndarray, shape (n_q,)
        |r - A_j d_j| / |r| (1 for a column of zeros).
    """
    norms = np.einsum("ij,ij->j", matrix, matrix)
    safe = np.where(norms > 0, norms, 1.0)
    d = np.where(norms > 0, residual @ matrix / safe, 0.0)
    size = max(float(np.linalg.norm(residual)), 1e-300)
    misfit = np.linalg.norm(residual[:, None] - matrix * d[None, :], axis=0) / size
    return d, misfit
