"""The trajectories' common parts (private: the API is :mod:`closedchain.trajectories`).

The sample every trajectory returns, the :class:`Trajectory` protocol, the path
parameter's profiles, the polyline path and distance, and :class:`CallableTrajectory`. The
jump convention every trajectory follows is the package's (:mod:`closedchain.trajectories`):
right-continuous in t, the value just after a jump at the jump instant.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from .._checks import as_vector
from ..errors import ParameterError, ShapeError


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
    """What a trajectory provides: its sample at a time and its path's distance to a point.

    Every trajectory follows the package's jump convention (:mod:`closedchain.trajectories`).
    """

    def sample(self, t: float) -> TrajectorySample:
        """The desired motion at time ``t`` (the value just after a jump at a jump instant).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        TrajectorySample
            Position (2,) m and its derivatives (the angle's where the path turns).
        """
        ...

    def distance_to_path(self, point, duration: float) -> float:
        """Distance from a point to the path traced over [0, ``duration``].

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s.

        Returns
        -------
        float
            m.
        """
        ...


@functools.lru_cache(maxsize=64)
def sampled_path(trajectory, duration: float, samples: int = 2001) -> np.ndarray:
    """The polyline of a trajectory's positions over [0, duration], made once per pair.

    Parameters
    ----------
    trajectory : Trajectory
        Hashable (the path is cached per (trajectory, duration, samples)).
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
class CallableTrajectory:
    """A user's trajectory.

    Parameters
    ----------
    function : callable
        ``function(t) -> (p, v, a, j)``, t in s, each array-like (2,): m, m/s, m/s^2, m/s^3.
    path_samples : int
        The geometric path used for metrics is the polyline of ``path_samples`` samples of
        ``p`` over the run's duration.

    Raises
    ------
    ParameterError
        ``function`` is not callable.
    """

    function: Callable[[float], tuple]
    path_samples: int = 2001

    def __post_init__(self):
        if not callable(self.function):
            raise ParameterError(f"function = {self.function!r}: expected a callable of t")

    def sample(self, t: float) -> TrajectorySample:
        """The function's values at time ``t``, checked.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        TrajectorySample
            position, velocity, acceleration, jerk (2,) each (m, m/s, m/s^2, m/s^3); the
            angle and its derivatives zero.

        Raises
        ------
        ShapeError
            The function returned no 4-tuple, or an entry that is not 2 finite numbers.
        """
        values = self.function(float(t))
        if not isinstance(values, (tuple, list)) or len(values) != 4:
            raise ShapeError(
                f"trajectory function at t = {t:g} s returned {type(values).__name__}; "
                "expected a tuple (position, velocity, acceleration, jerk)")
        names = ("position", "velocity", "acceleration", "jerk")
        p, v, a, j = (as_vector(v, 2, f"trajectory {n} at t = {t:g} s") for v, n in zip(values, names))
        return TrajectorySample(p, v, a, j)

    def distance_to_path(self, point, duration: float) -> float:
        """Distance from a point to the polyline of ``path_samples`` positions over the run.

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s, the run's (the polyline samples [0, duration]).

        Returns
        -------
        float
            m.
        """
        return _polyline_distance(np.asarray(point, float),
                                  sampled_path(self, duration, self.path_samples))
