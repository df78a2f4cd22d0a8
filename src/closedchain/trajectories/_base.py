"""The trajectories' common parts (private: the API is :mod:`closedchain.trajectories`).

The sample every trajectory returns, the :class:`Trajectory` protocol, the path
parameter's profiles, the polyline path and distance, and :class:`CallableTrajectory`. The
jump convention every trajectory follows is the package's (:mod:`closedchain.trajectories`):
right-continuous in t, the value just after a jump at the jump instant.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable, Protocol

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


def _polyline_distance(point: np.ndarray, vertices: np.ndarray):
    """Distance (m) from ``point`` (2,) to the polyline through ``vertices`` (k, 2): a
    float; or, for points (m, 2), the (m,) distances. Many points against many vertices
    are pruned, exactly: the nearest vertex (a k-d tree) bounds the distance by d_v, and
    the point of a segment nearer than d_v lies within half the segment's length of one
    of its ends, so only segments with an end within d_v + L_max / 2 can hold the minimum.
    Where the 16 nearest vertices cover that ball (all but a few points of a run near its
    path), their adjacent segments are evaluated; elsewhere every segment is."""
    points = np.reshape(point, (-1, 2))
    if len(vertices) == 1:
        distances = np.linalg.norm(points - vertices[0], axis=1)
    elif len(points) == 1 or len(vertices) <= 64:
        distances = _full_scan(points, vertices)
    else:
        from scipy.spatial import cKDTree  # (scipy: imported only where a run is measured)

        half = 0.5 * float(np.max(np.linalg.norm(np.diff(vertices, axis=0), axis=1)))
        near, index = cKDTree(vertices).query(points, k=16)  # (m, 16)
        # slack: the bound's own rounding (ulps of the scene's size), never a lost segment
        covered = near[:, -1] > near[:, 0] + half + 1e-9 * (1.0 + float(np.max(np.abs(vertices))))
        segments = np.clip(np.concatenate([index - 1, index], axis=1), 0, len(vertices) - 2)
        starts = vertices[segments]  # (m, 32, 2)
        segment = vertices[segments + 1] - starts
        length_sq = np.einsum("mki,mki->mk", segment, segment)
        safe = np.where(length_sq > 0.0, length_sq, 1.0)
        relative = points[:, None, :] - starts
        s = np.clip(np.einsum("mki,mki->mk", relative, segment) / safe, 0.0, 1.0)
        distances = np.min(np.linalg.norm(relative - s[..., None] * segment, axis=2), axis=1)
        far = np.flatnonzero(~covered)
        distances[far] = _full_scan(points[far], vertices)
    return float(distances[0]) if np.ndim(point) == 1 else distances


def _full_scan(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(m,) distances (m) from points (m, 2) to every segment of the polyline through
    ``vertices`` (k, 2), in blocks of 128 points."""
    starts = vertices[:-1]
    segment = vertices[1:] - starts
    length_sq = np.einsum("ki,ki->k", segment, segment)
    safe = np.where(length_sq > 0.0, length_sq, 1.0)
    distances = np.empty(len(points))
    for first in range(0, len(points), 128):
        relative = points[first : first + 128, None, :] - starts  # (c, k, 2)
        s = np.clip(np.einsum("cki,ki->ck", relative, segment) / safe, 0.0, 1.0)
        distances[first : first + 128] = np.min(
            np.linalg.norm(relative - s[..., None] * segment, axis=2), axis=1
        )
    return distances


def _point_distance(point, centre) -> Any:  # float, or (m,) for (m, 2) points
    """|point - centre| (m): a float for a point (2,), (m,) for points (m, 2)."""
    offset = np.subtract(point, centre)
    distance = np.hypot(offset[..., 0], offset[..., 1])
    return float(distance) if np.ndim(distance) == 0 else distance


def path_distances(trajectory, points, duration: float) -> np.ndarray:
    """Distances (m) from each of ``points`` to ``trajectory``'s path over [0, duration].

    The provided trajectories (:class:`Line`, :class:`Hold`, :class:`Circle`,
    :class:`FigureEight`, :class:`CallableTrajectory`, and a :class:`Turning` over one of
    them) take all points in one ``distance_to_path`` call (vectorized); any other
    :class:`Trajectory` is asked point by point (the protocol's one point).

    Parameters
    ----------
    trajectory : Trajectory
    points : array_like, shape (m, 2)
        m.
    duration : float
        s.

    Returns
    -------
    ndarray, shape (m,)
        m.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    inner = trajectory
    while getattr(type(inner), "_turns", False):  # a Turning: its path's distance
        inner = inner.path
    if getattr(type(inner), "_batched_distance", False):
        return np.asarray(trajectory.distance_to_path(points, duration), float).reshape(len(points))
    return np.array([trajectory.distance_to_path(p, duration) for p in points]).reshape(len(points))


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

    #: distance_to_path also takes points (m, 2), giving (m,) (:func:`path_distances`)
    _batched_distance = True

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
                "expected a tuple (position, velocity, acceleration, jerk)"
            )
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
        return _polyline_distance(np.asarray(point, float), sampled_path(self, duration, self.path_samples))
