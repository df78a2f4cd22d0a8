"""Periodic closed curves (private: the API is :mod:`closedchain.trajectories`).

:class:`Circle` and :class:`FigureEight` are smooth and periodic for every t: no jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_vector, positive
from ..errors import ParameterError
from ._base import TrajectorySample, _point_distance, _polyline_distance, sampled_path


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

    Raises
    ------
    ParameterError
        A non-positive radius or period, a direction not +1 or -1.
    ShapeError
        ``center`` not 2 finite numbers, ``start_angle`` not a finite number.
    """

    #: distance_to_path also takes points (m, 2), giving (m,) (:func:`path_distances`)
    _batched_distance = True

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
                f"direction = {self.direction!r}: expected 1 (counter-clockwise) or -1 (clockwise)"
            )

    def sample(self, t: float) -> TrajectorySample:
        """The point on the circle at angle phi(t), with its derivatives.

        Parameters
        ----------
        t : float
            s (any: the circle is periodic).

        Returns
        -------
        TrajectorySample
            position, velocity, acceleration, jerk (2,) each (m, m/s, m/s^2, m/s^3); the
            angle and its derivatives zero.
        """
        omega = self.direction * 2.0 * math.pi / self.period
        phi = self.start_angle + omega * float(t)
        radial = np.array([math.cos(phi), math.sin(phi)])
        tangent = np.array([-math.sin(phi), math.cos(phi)])
        r = self.radius
        return TrajectorySample(
            np.asarray(self.center) + r * radial,
            r * omega * tangent,
            -r * omega**2 * radial,
            -r * omega**3 * tangent,
        )

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance from a point to the circle, or to the arc traced in a shorter run.

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s: at least one period, the whole circle (closed form); less, the polyline of
            2001 samples of the arc over [0, duration].

        Returns
        -------
        float
            m.
        """
        if duration < self.period:
            return _polyline_distance(np.asarray(point, float), sampled_path(self, duration))
        return abs(_point_distance(point, self.center) - self.radius)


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

    Raises
    ------
    ParameterError
        A non-positive half width, half height or period.
    ShapeError
        ``center`` not 2 finite numbers.
    """

    #: distance_to_path also takes points (m, 2), giving (m,) (:func:`path_distances`)
    _batched_distance = True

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
        """The point p(t) on the curve, with its derivatives.

        Parameters
        ----------
        t : float
            s (any: the curve is periodic).

        Returns
        -------
        TrajectorySample
            position, velocity, acceleration, jerk (2,) each (m, m/s, m/s^2, m/s^3); the
            angle and its derivatives zero.
        """
        w = 2.0 * math.pi / self.period
        a, b = self.half_width, self.half_height
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return TrajectorySample(
            np.asarray(self.center) + np.array([a * s1, b * s2]),
            np.array([a * w * c1, 2 * b * w * c2]),
            np.array([-a * w**2 * s1, -4 * b * w**2 * s2]),
            np.array([-a * w**3 * c1, -8 * b * w**3 * c2]),
        )

    def distance_to_path(self, point, duration: float = math.inf) -> float:
        """Distance from a point to the curve traced over [0, min(duration, period)].

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        duration : float
            s.

        Returns
        -------
        float
            m, to the polyline of 2001 samples of the curve.
        """
        return _polyline_distance(np.asarray(point, float), sampled_path(self, min(duration, self.period)))
