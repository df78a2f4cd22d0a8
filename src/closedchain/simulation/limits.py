"""One definition of a failed run, and of one that only missed its tolerances.

A run **fails** (status FAILED; it stops at the last good sample) at the first sample where

* ``non_finite``: the plant's state is not finite;
* ``singular``: the decoupling matrix is singular (cond(Phi) over the controller's limit);
* ``closure_lost``: the reduced plant's closure has no solution (an arm cannot reach);
* ``assembly_mode``: an arm's branch flips: the sign of the angle between its two
  inverse-kinematics segments (:func:`~closedchain.model.closure.arm_branch`) is no longer
  its ``elbow`` (an engine can carry an arm through its stretched pose between samples);
* ``closure_error``: an engine's grasp residual exceeds ``closure_limit_m``;
* ``divergence_tracking`` / ``divergence_force``: after its window, the tracking error
  exceeds ``divergence_factor_tracking`` x its tolerance, or the internal-force error
  ``divergence_factor_force`` x its tolerance.

A run that completes is **out of tolerance** (status OUT_OF_TOLERANCE) when, after its
window, the tracking error exceeds ``tracking_tolerance_m``, the angle error
``angle_tolerance_rad`` (rigid objects) or the internal-force error ``force_tolerance_N``.

Why the defaults: the paper's runs stay below 1 mm and 7 mN after the transient; a 100 %
mass error costs ~20 mm (the position loop has no integral action: out of tolerance, not
failed). Forces legitimately reach hundreds of newtons while torques saturate (the paper's
own line: ~100 N in its first 0.1 s; 2 kg links under a massless-link controller: 310 N),
so the force divergence sits at 1 kN, which a sampled force loop gone unstable passes in
well under a second; 0.1 m of tracking error is 40 % of the paper's circle: the path is
lost. The limits are settable per scenario (``[limits]`` in a scenario file).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from .._checks import positive
from ..errors import SingularConfigurationError, UnreachableError
from ..model.closure import arm_branches

__all__ = ["Criterion", "Failure", "RunLimits"]


class Criterion(str, Enum):
    """Why a run failed, or missed a tolerance (see the module docstring)."""

    NON_FINITE = "non_finite"
    SINGULAR = "singular"
    CLOSURE_LOST = "closure_lost"
    ASSEMBLY_MODE = "assembly_mode"
    CLOSURE_ERROR = "closure_error"
    DIVERGENCE_TRACKING = "divergence_tracking"
    DIVERGENCE_FORCE = "divergence_force"
    TOLERANCE_TRACKING = "tolerance_tracking"
    TOLERANCE_ANGLE = "tolerance_angle"
    TOLERANCE_FORCE = "tolerance_force"

    def __str__(self) -> str:
        return self.value

    @classmethod
    def of_error(cls, error: BaseException) -> "Criterion":
        """The criterion an exception of a plant or a controller stands for.

        Parameters
        ----------
        error : BaseException
            What a plant or a controller raised.

        Returns
        -------
        Criterion
            SINGULAR for a :class:`~closedchain.errors.SingularConfigurationError`,
            CLOSURE_LOST for an :class:`~closedchain.errors.UnreachableError`, else
            NON_FINITE.
        """
        if isinstance(error, SingularConfigurationError):
            return cls.SINGULAR
        if isinstance(error, UnreachableError):
            return cls.CLOSURE_LOST
        return cls.NON_FINITE


@dataclass(frozen=True)
class Failure:
    """The first criterion a run met: at ``time_s`` (s), with ``value`` against ``limit``
    (SI units of the criterion; None where it has no number).

    Attributes
    ----------
    criterion : Criterion
        Which criterion.
    time_s : float
        The sample where it was met, s.
    value : float, optional
        The criterion's value there (m, rad, N, or the branch sine), None without a number.
    limit : float, optional
        The threshold it crossed (same unit), None without a number.
    detail : str
        What met it (e.g. the arm whose elbow flipped).
    """

    criterion: Criterion
    time_s: float
    value: float | None = None
    limit: float | None = None
    detail: str = ""

    def as_dict(self) -> dict:
        """JSON-ready (metrics.json's ``failure``).

        Returns
        -------
        dict
            ``criterion`` (its value string), ``time_s``, ``value``, ``limit``, ``detail``.
        """
        return {
            "criterion": self.criterion.value,
            "time_s": self.time_s,
            "value": self.value,
            "limit": self.limit,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class RunLimits:
    """The thresholds of the failure and tolerance criteria (SI units; see the module
    docstring for their meaning and defaults).

    Attributes
    ----------
    tracking_tolerance_m : float
        Tolerance on the tracking error after ``tracking_after_s``, m (> 0).
    angle_tolerance_rad : float
        Tolerance on a rigid object's angle error after ``tracking_after_s``, rad (> 0).
    force_tolerance_N : float
        Tolerance on the internal-force error after ``force_after_s``, N (> 0).
    tracking_after_s, force_after_s : float
        The windows before the tracking (and angle) and force criteria apply, s (>= 0).
    divergence_factor_tracking, divergence_factor_force : float
        The divergence limits as multiples of the tolerances (> 0).
    closure_limit_m : float
        The largest grasp residual of an engine, m (> 0).

    Raises
    ------
    ParameterError
        A threshold that is not positive, or a window that is negative or not finite.
    """

    tracking_tolerance_m: float = 5e-3
    angle_tolerance_rad: float = 0.05
    force_tolerance_N: float = 1.0
    tracking_after_s: float = 0.5
    force_after_s: float = 0.1
    divergence_factor_tracking: float = 20.0
    divergence_factor_force: float = 1000.0
    closure_limit_m: float = 1e-4

    def __post_init__(self):
        for name, unit in (
            ("tracking_tolerance_m", "m"),
            ("angle_tolerance_rad", "rad"),
            ("force_tolerance_N", "N"),
            ("divergence_factor_tracking", "-"),
            ("divergence_factor_force", "-"),
            ("closure_limit_m", "m"),
        ):
            object.__setattr__(self, name, positive(getattr(self, name), name, unit))
        for name in ("tracking_after_s", "force_after_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not np.isfinite(value) or value < 0:
                from ..errors import ParameterError

                raise ParameterError(f"{name} = {value!r}: expected a non-negative number (s)")
            object.__setattr__(self, name, float(value))

    def sample_failure(
        self, mechanism, t: float, theta, closure_error: float, tracking: float, force: float
    ) -> Failure | None:
        """The failure criterion met at one sample (time t s, joint angles theta (n_q,) rad,
        closure error m, tracking and internal-force errors m, N), or None.

        Parameters
        ----------
        mechanism : Mechanism
            The chain (its arms' ``elbow`` signs).
        t : float
            The sample's time, s.
        theta : array_like, shape (n_q,)
            Joint angles, rad.
        closure_error : float
            The engine's grasp residual, m (0 for the reduced plant).
        tracking : float
            The tracking error, m.
        force : float
            The internal-force error, N.

        Returns
        -------
        Failure or None
            The first criterion met (assembly mode, closure, tracking then force
            divergence), None where none is.
        """
        elbow = np.array([arm.elbow for arm in mechanism.arms])
        sines = np.sin(arm_branches(mechanism, theta))
        flipped = np.flatnonzero(elbow * sines < 0.0)
        if len(flipped):
            arm = mechanism.arms[flipped[0]]
            return Failure(
                Criterion.ASSEMBLY_MODE,
                t,
                float(sines[flipped[0]]),
                0.0,
                f"arm {arm.name}: elbow {arm.elbow:+d}",
            )
        if closure_error > self.closure_limit_m:
            return Failure(Criterion.CLOSURE_ERROR, t, float(closure_error), self.closure_limit_m)
        limit = self.divergence_factor_tracking * self.tracking_tolerance_m
        if t >= self.tracking_after_s - 1e-12 and tracking > limit:
            return Failure(Criterion.DIVERGENCE_TRACKING, t, float(tracking), limit)
        limit = self.divergence_factor_force * self.force_tolerance_N
        if t >= self.force_after_s - 1e-12 and force > limit:
            return Failure(Criterion.DIVERGENCE_FORCE, t, float(force), limit)
        return None

    def tolerance_miss(self, time, tracking, angle, force) -> Failure | None:
        """The first tolerance a completed run misses (its worst sample), or None; arrays
        (n,) of time s and tracking, angle and internal-force errors (m, rad, N).

        Parameters
        ----------
        time : ndarray, shape (n,)
            Sample times, s.
        tracking : ndarray, shape (n,)
            Tracking errors, m.
        angle : ndarray, shape (n,)
            Angle errors, rad.
        force : ndarray, shape (n,)
            Internal-force errors, N.

        Returns
        -------
        Failure or None
            The first tolerance missed (tracking, angle, force), at its worst sample.
        """
        late = time >= self.tracking_after_s - 1e-12
        settled = time >= self.force_after_s - 1e-12
        for criterion, errors, mask, limit in (
            (Criterion.TOLERANCE_TRACKING, tracking, late, self.tracking_tolerance_m),
            (Criterion.TOLERANCE_ANGLE, angle, late, self.angle_tolerance_rad),
            (Criterion.TOLERANCE_FORCE, force, settled, self.force_tolerance_N),
        ):
            if mask.any() and np.max(errors[mask]) > limit:
                k = np.flatnonzero(mask)[int(np.argmax(errors[mask]))]
                return Failure(criterion, float(time[k]), float(errors[k]), limit)
        return None

    def message(self, failure: Failure) -> str:
        """The one-line message of a failure met by :meth:`sample_failure`.

        Parameters
        ----------
        failure : Failure
            A failure of :meth:`sample_failure`.

        Returns
        -------
        str
            One line: the time, what was met, its value and limit with units.
        """
        t = f"t = {failure.time_s:.6g} s"
        if failure.criterion is Criterion.ASSEMBLY_MODE:
            return (
                f"{t}: assembly mode changed: {failure.detail} flipped (the arm passed its "
                "stretched or folded pose between samples)"
            )
        if failure.criterion is Criterion.CLOSURE_ERROR:
            return f"{t}: the closure opened by {failure.value:.3g} m (limit {failure.limit:.3g} m)"
        what = (
            "tracking error" if failure.criterion is Criterion.DIVERGENCE_TRACKING else "internal-force error"
        )
        unit = "m" if failure.criterion is Criterion.DIVERGENCE_TRACKING else "N"
        return (
            f"{t}: diverged: {what} {failure.value:.3g} {unit} > {failure.limit:.3g} {unit} "
            "(the divergence limit)"
        )
