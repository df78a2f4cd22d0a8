"""Straight lines, holds and turns (private: the API is :mod:`closedchain.trajectories`).

:class:`Line` and :class:`Turning`'s angle move by a profile (:func:`~._base.profile_value`)
and follow the package's jump convention: at rest before t = 0 and from t = duration on,
the value just after a jump at the jump instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_vector, positive
from ..errors import ParameterError
from ._base import PROFILES, Trajectory, TrajectorySample, _point_distance, _polyline_distance, profile_value


@dataclass(frozen=True)
class Line:
    """Straight line from ``start`` to ``end`` in ``duration``, then at rest at ``end``.

    At a jump, the value just after it (see the package's jump convention).

    Parameters
    ----------
    start, end : tuple of float, shape (2,)
        m.
    duration : float
        s (> 0).
    profile : str
        "constant" (the default; the velocity jumps at t = 0 and t = duration) or
        "minimum_jerk" (at rest at both ends, the jerk jumps there): :func:`profile_value`.

    Raises
    ------
    ParameterError
        A non-positive duration or an unknown profile.
    ShapeError
        ``start`` or ``end`` not 2 finite numbers.
    """

    #: distance_to_path also takes points (m, 2), giving (m,) (:func:`path_distances`)
    _batched_distance = True

    start: tuple[float, float]
    end: tuple[float, float]
    duration: float = 1.0
    profile: str = "constant"

    PROFILES = PROFILES

    def __post_init__(self):
        object.__setattr__(self, "start", tuple(as_vector(self.start, 2, "start").tolist()))
        object.__setattr__(self, "end", tuple(as_vector(self.end, 2, "end").tolist()))
        object.__setattr__(self, "duration", positive(self.duration, "duration", "s"))
        if self.profile not in self.PROFILES:
            raise ParameterError(f"profile = {self.profile!r}: expected one of {', '.join(self.PROFILES)}")

    def sample(self, t: float) -> TrajectorySample:
        """The point along the line at time ``t``: start + s(t) (end - start).

        Parameters
        ----------
        t : float
            s (at rest at ``start`` for t < 0 and at ``end`` from ``duration`` on).

        Returns
        -------
        TrajectorySample
            position, velocity, acceleration, jerk (2,) each (m, m/s, m/s^2, m/s^3); the
            angle and its derivatives zero.
        """
        start, delta = np.asarray(self.start), np.subtract(self.end, self.start)
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        return TrajectorySample(start + s * delta, ds * delta, dds * delta, ddds * delta)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance from a point to the segment start-end.

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s; unused (the whole segment is the path).

        Returns
        -------
        float
            m.
        """
        return _polyline_distance(np.asarray(point, float), np.array([self.start, self.end]))


@dataclass(frozen=True)
class Hold:
    """The object held at rest: zero velocity, acceleration and jerk.

    Parameters
    ----------
    point : tuple of float, shape (2,)
        m.

    Raises
    ------
    ShapeError
        ``point`` not 2 finite numbers.
    """

    #: distance_to_path also takes points (m, 2), giving (m,) (:func:`path_distances`)
    _batched_distance = True

    point: tuple[float, float]

    def __post_init__(self):
        object.__setattr__(self, "point", tuple(as_vector(self.point, 2, "point").tolist()))

    def sample(self, t: float) -> TrajectorySample:
        """The held point, at every time.

        Parameters
        ----------
        t : float
            s (unused).

        Returns
        -------
        TrajectorySample
            position (2,) m; velocity, acceleration, jerk (2,) zero; the angle zero.
        """
        zero = np.zeros(2)
        return TrajectorySample(np.asarray(self.point), zero, zero, zero)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance from a point to the held point.

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s (unused).

        Returns
        -------
        float
            m.
        """
        return _point_distance(point, self.point)


@dataclass(frozen=True)
class Turning:
    """A position trajectory while a rigid object (3-coordinate pose) turns, then holds.

    The angle moves from ``start_angle`` to ``end_angle`` by ``profile`` over [0, duration)
    (the package's jump convention); the position is ``path``'s.

    Parameters
    ----------
    path : Trajectory
        The position's trajectory.
    start_angle, end_angle : float
        rad.
    duration : float
        s (> 0), of the turn.
    profile : str
        "minimum_jerk" (the default) or "constant" (:func:`profile_value`).

    Raises
    ------
    ParameterError
        ``path`` without ``sample``, a non-positive duration or an unknown profile.
    ShapeError
        An angle that is not a finite number.
    """

    #: its distance is its path's (:func:`path_distances` looks through it)
    _turns = True

    path: Trajectory
    start_angle: float = 0.0
    end_angle: float = 0.0
    duration: float = 1.0
    profile: str = "minimum_jerk"

    def __post_init__(self):
        if not hasattr(self.path, "sample"):
            raise ParameterError(f"path = {self.path!r}: expected a trajectory (Line, Circle, ...)")
        for key in ("start_angle", "end_angle"):
            object.__setattr__(self, key, float(as_vector([getattr(self, key)], 1, key)[0]))
        object.__setattr__(self, "duration", positive(self.duration, "duration", "s"))
        if self.profile not in PROFILES:
            raise ParameterError(f"profile = {self.profile!r}: expected one of {', '.join(PROFILES)}")

    def sample(self, t: float) -> TrajectorySample:
        """The path's sample at time ``t`` with the turn's angle and its derivatives.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        TrajectorySample
            position, velocity, acceleration, jerk (2,) each (m, m/s, m/s^2, m/s^3) from
            ``path``; angle, angular_velocity, angular_acceleration, angular_jerk (rad,
            rad/s, rad/s^2, rad/s^3) of the turn.
        """
        inner = self.path.sample(t)
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        turn = self.end_angle - self.start_angle
        return TrajectorySample(
            inner.position,
            inner.velocity,
            inner.acceleration,
            inner.jerk,
            self.start_angle + s * turn,
            ds * turn,
            dds * turn,
            ddds * turn,
        )

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance from a point to ``path``'s path (the turn does not move the position).

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s, passed on to ``path``.

        Returns
        -------
        float
            m.
        """
        return self.path.distance_to_path(point, duration)
