"""Cartesian object trajectories with position, velocity, acceleration and jerk.

A trajectory is any object with ``sample(t) -> TrajectorySample`` (t in s) and
``distance_to_path(p, duration)`` (m). Provided: :class:`Line`, :class:`Circle`,
:class:`FigureEight`, :class:`Hold`, :class:`Turning` (an angle profile over a path)
and :class:`CallableTrajectory` (a user's function). They sit below the controllers and
know nothing about arms.

**Jump convention (one rule for every trajectory).** Where the position or one of its
derivatives jumps, ``sample(t)`` at the jump instant returns the value just *after* the
jump (every trajectory is right-continuous in t): the controller's sample at t_k is held
over [t_k, t_k + h), so it must describe that interval. Hence a :class:`Line` (and a
:class:`Turning`'s angle) is at rest at its start for t < 0, moves by its profile on
[0, duration) - the constant profile's velocity and the minimum-jerk profile's jerk
60 / duration^3 are already there at t = 0 - and is at rest at its end from t = duration
on (inclusive). :class:`Circle` and :class:`FigureEight` are smooth and periodic for
every t (no jump), :class:`Hold` is constant; a :class:`CallableTrajectory` returns what
its function returns, which should follow the same rule.

Every constructor checks its arguments: a one-line ParameterError naming the key (a
non-positive duration, radius or period, an unknown profile, a direction not +1 or -1),
ShapeError for a point that is not 2 finite numbers or a function's sample that is not 4.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ._checks import as_vector, positive
from .errors import ParameterError, ShapeError

__all__ = ["TrajectorySample", "Trajectory", "Line", "Circle", "FigureEight", "CallableTrajectory",
           "Hold", "Turning", "profile_value"]


@dataclass(frozen=True)
class TrajectorySample:
    """Desired object motion at one instant.

    Attributes
    ----------
    position, velocity, acceleration, jerk : ndarray, shape (2,)
        The position and its first three derivatives: m, m/s, m/s^2, m/s^3.
    angle, angular_velocity, angular_acceleration, angular_jerk : float
        The object angle and its derivatives: rad, rad/s, rad/s^2, rad/s^3 (zero for
        paths that do not turn).
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    angle: float = 0.0
    angular_velocity: float = 0.0
    angular_acceleration: float = 0.0
    angular_jerk: float = 0.0

    def pose_jet(self, size: int) -> np.ndarray:
        """The pose and its first three time derivatives as rows.

        Parameters
        ----------
        size : int
            pose_size: 2 (the position), or 3 (the angle appended: a rigid object).

        Returns
        -------
        ndarray, shape (4, pose_size)
            Rows: pose (m [, rad]), its rate, acceleration and jerk (per s, s^2, s^3).
        """
        rows = np.array([self.position, self.velocity, self.acceleration, self.jerk], float)
        if size == 2:
            return rows
        angles = [self.angle, self.angular_velocity, self.angular_acceleration, self.angular_jerk]
        return np.column_stack([rows, angles])


class Trajectory(Protocol):
    """What a trajectory provides: ``sample(t)`` (t in s) -> :class:`TrajectorySample`, and
    ``distance_to_path(point (2,) m, duration s)`` -> m over [0, duration] (module docstring)."""

    def sample(self, t: float) -> TrajectorySample: ...

    def distance_to_path(self, point, duration: float) -> float: ...


@functools.lru_cache(maxsize=64)
def sampled_path(trajectory, duration: float, samples: int = 2001) -> np.ndarray:
    """The polyline of a trajectory's positions over [0, duration], made once per pair.

    Parameters
    ----------
    trajectory : Trajectory
    duration : float
        s.
    samples : int
        Number of vertices.

    Returns
    -------
    ndarray, shape (samples, 2)
        Vertices, m (read-only).
    """
    times = np.linspace(0.0, duration, samples)
    vertices = np.array([trajectory.sample(t).position for t in times])
    vertices.setflags(write=False)
    return vertices


def _polyline_distance(point: np.ndarray, vertices: np.ndarray) -> float:
    """Distance (m) from ``point`` (2,) to the polyline through ``vertices`` (k, 2)."""
    if len(vertices) == 1:
        return float(np.linalg.norm(point - vertices[0]))
    starts = vertices[:-1]
    segment = vertices[1:] - starts
    length_sq = np.einsum("ij,ij->i", segment, segment)
    safe = np.where(length_sq > 0.0, length_sq, 1.0)
    s = np.clip(np.einsum("ij,ij->i", point - starts, segment) / safe, 0.0, 1.0)
    nearest = starts + s[:, None] * segment
    return float(np.min(np.linalg.norm(point - nearest, axis=1)))


PROFILES = ("constant", "minimum_jerk")


def profile_value(t: float, duration: float, profile: str) -> tuple[float, float, float, float]:
    """Path parameter s(t) in [0, 1] and its first three derivatives over ``duration``.

    "constant": s = t / duration (the velocity jumps at 0 and at the end); "minimum_jerk":
    s = 10 r^3 - 15 r^4 + 6 r^5, r = t / duration (velocity and acceleration zero at both
    ends; the jerk jumps there). At rest (s = 0) before t = 0 and (s = 1) from the end on;
    at a jump, the value just after it (the module's convention: the minimum-jerk third
    derivative is 60 / duration^3 at t = 0, and every derivative is 0 at t = duration).

    Parameters
    ----------
    t, duration : float
        s.
    profile : str
        ``"constant"`` or ``"minimum_jerk"``.

    Returns
    -------
    tuple of float, shape (4,)
        s (1), s' (1/s), s'' (1/s^2), s''' (1/s^3).
    """
    if t < 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if t >= duration:
        return 1.0, 0.0, 0.0, 0.0
    r = t / duration
    if profile == "constant":
        return r, 1.0 / duration, 0.0, 0.0
    s = 10 * r**3 - 15 * r**4 + 6 * r**5
    ds = (30 * r**2 - 60 * r**3 + 30 * r**4) / duration
    dds = (60 * r - 180 * r**2 + 120 * r**3) / duration**2
    ddds = (60 - 360 * r + 360 * r**2) / duration**3
    return s, ds, dds, ddds


@dataclass(frozen=True)
class Line:
    """Straight line from ``start`` to ``end`` in ``duration``, then at rest at ``end``.

    At a jump, the value just after it (see the module's jump convention).

    Parameters
    ----------
    start, end : tuple of float, shape (2,)
        m.
    duration : float
        s (> 0).
    profile : str
        "constant" (the default; the velocity jumps at t = 0 and t = duration) or
        "minimum_jerk" (at rest at both ends, the jerk jumps there): :func:`profile_value`.
    """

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
            raise ParameterError(
                f"profile = {self.profile!r}: expected one of {', '.join(self.PROFILES)}")

    def sample(self, t: float) -> TrajectorySample:
        start, delta = np.asarray(self.start), np.subtract(self.end, self.start)
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        return TrajectorySample(start + s * delta, ds * delta, dds * delta, ddds * delta)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance (m) from ``point`` (2,) to the segment start-end."""
        return _polyline_distance(np.asarray(point, float), np.array([self.start, self.end]))


@dataclass(frozen=True)
class Circle:
    """Circle traced once per period, periodic: phi(t) = start_angle + direction 2 pi t / period.

    Parameters
    ----------
    center : tuple of float, shape (2,)
        m.
    radius : float
        m (> 0).
    period : float
        s (> 0).
    start_angle : float
        rad.
    direction : int
        +1 counter-clockwise (the default), -1 clockwise.
    """

    center: tuple[float, float]
    radius: float
    period: float
    start_angle: float = 0.0
    direction: int = 1

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(as_vector(self.center, 2, "center").tolist()))
        object.__setattr__(self, "radius", positive(self.radius, "radius", "m"))
        object.__setattr__(self, "period", positive(self.period, "period", "s"))
        angle = as_vector([self.start_angle], 1, "start_angle")[0]
        object.__setattr__(self, "start_angle", float(angle))
        if isinstance(self.direction, bool) or self.direction not in (-1, 1):
            raise ParameterError(
                f"direction = {self.direction!r}: expected 1 (counter-clockwise) or -1 (clockwise)")

    def sample(self, t: float) -> TrajectorySample:
        omega = self.direction * 2.0 * math.pi / self.period
        phi = self.start_angle + omega * float(t)
        radial = np.array([math.cos(phi), math.sin(phi)])
        tangent = np.array([-math.sin(phi), math.cos(phi)])
        r = self.radius
        return TrajectorySample(np.asarray(self.center) + r * radial, r * omega * tangent,
                                -r * omega**2 * radial, -r * omega**3 * tangent)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance (m) from ``point`` (2,) to the circle (if traced for >= one period)."""
        if duration < self.period:
            return _polyline_distance(np.asarray(point, float), sampled_path(self, duration))
        return abs(float(np.hypot(*np.subtract(point, self.center))) - self.radius)


@dataclass(frozen=True)
class FigureEight:
    """A figure-eight (1:2 Lissajous curve) traced once per period.

    p(t) = center + (half_width sin(w t), half_height sin(2 w t)), w = 2 pi / period;
    it starts at the centre moving along +x and up, and repeats after one period.

    Parameters
    ----------
    center : tuple of float, shape (2,)
        m.
    half_width, half_height : float
        m (> 0).
    period : float
        s (> 0).
    """

    center: tuple[float, float]
    half_width: float
    half_height: float
    period: float

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(as_vector(self.center, 2, "center").tolist()))
        object.__setattr__(self, "half_width", positive(self.half_width, "half_width", "m"))
        object.__setattr__(self, "half_height", positive(self.half_height, "half_height", "m"))
        object.__setattr__(self, "period", positive(self.period, "period", "s"))

    def sample(self, t: float) -> TrajectorySample:
        w = 2.0 * math.pi / self.period
        a, b = self.half_width, self.half_height
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return TrajectorySample(np.asarray(self.center) + np.array([a * s1, b * s2]),
                                np.array([a * w * c1, 2 * b * w * c2]),
                                np.array([-a * w**2 * s1, -4 * b * w**2 * s2]),
                                np.array([-a * w**3 * c1, -8 * b * w**3 * c2]))

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance (m) from ``point`` to the curve (polyline of 2001 samples over a period)."""
        return _polyline_distance(np.asarray(point, float),
                                  sampled_path(self, min(duration, self.period)))


@dataclass(frozen=True)
class Hold:
    """The object held at rest: zero velocity, acceleration and jerk.

    Parameters
    ----------
    point : tuple of float, shape (2,)
        m.
    """

    point: tuple[float, float]

    def __post_init__(self):
        object.__setattr__(self, "point", tuple(as_vector(self.point, 2, "point").tolist()))

    def sample(self, t: float) -> TrajectorySample:
        zero = np.zeros(2)
        return TrajectorySample(np.asarray(self.point), zero, zero, zero)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        return float(np.hypot(*np.subtract(point, self.point)))


@dataclass(frozen=True)
class Turning:
    """A position trajectory while a rigid object (3-coordinate pose) turns, then holds.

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
    """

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
            raise ParameterError(
                f"profile = {self.profile!r}: expected one of {', '.join(PROFILES)}")

    def sample(self, t: float) -> TrajectorySample:
        inner = self.path.sample(t)
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        turn = self.end_angle - self.start_angle
        return TrajectorySample(inner.position, inner.velocity, inner.acceleration, inner.jerk,
                                self.start_angle + s * turn, ds * turn, dds * turn, ddds * turn)

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        return self.path.distance_to_path(point, duration)


@dataclass(frozen=True)
class CallableTrajectory:
    """A user's trajectory.

    Parameters
    ----------
    function : callable
        ``function(t) -> (p, v, a, j)``, t in s, each array-like (2,): m, m/s, m/s^2, m/s^3.
    path_samples : int
        The geometric path used for metrics is the polyline of ``path_samples`` samples of
        ``p`` over the run's duration.
    """

    function: Callable[[float], tuple]
    path_samples: int = 2001

    def __post_init__(self):
        if not callable(self.function):
            raise ParameterError(f"function = {self.function!r}: expected a callable of t")

    def sample(self, t: float) -> TrajectorySample:
        values = self.function(float(t))
        if not isinstance(values, (tuple, list)) or len(values) != 4:
            raise ShapeError(
                f"trajectory function at t = {t:g} s returned {type(values).__name__}; "
                "expected a tuple (position, velocity, acceleration, jerk)")
        names = ("position", "velocity", "acceleration", "jerk")
        p, v, a, j = (as_vector(v, 2, f"trajectory {n} at t = {t:g} s") for v, n in zip(values, names))
        return TrajectorySample(p, v, a, j)

    def distance_to_path(self, point, duration: float) -> float:
        return _polyline_distance(np.asarray(point, float),
                                  sampled_path(self, duration, self.path_samples))
