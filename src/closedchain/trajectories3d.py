"""Desired motions of a 3-D object: its centre of mass and its rotation, with derivatives.

A 3-D trajectory is any object with ``sample(t) -> PoseSample3D`` (t in s). Provided:
:class:`Hold3D` (at rest), :class:`LineTurn3D` (the centre of mass along a straight
line while the object turns about a fixed world axis, both by one profile) and
:class:`Circle3D` (the centre of mass once around a circle in any plane, with an optional
turn about a fixed world axis, both by one profile). They know
nothing about arms or charts: the controller turns the rotation and its angular
derivatives into its chart's derivatives (:mod:`closedchain.control.reference3d`).

The jump convention is the planar one (:mod:`closedchain.trajectories`): every trajectory
is right-continuous in t, so a sample at a jump instant sees the value just after it (at
rest before t = 0, the profile on [0, duration), at rest at the end from t = duration on).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ._checks import as_vector, positive, rotation_matrix
from .errors import ParameterError
from .trajectories import PROFILES, profile_value

__all__ = ["Circle3D", "Hold3D", "LineTurn3D", "PoseSample3D", "Trajectory3D", "axis_rotation", "plane_axes"]


@dataclass(frozen=True)
class PoseSample3D:
    """Desired object motion at one instant, world frame, so that R' = [w]x R.

    Attributes
    ----------
    position : ndarray, shape (3,)
        The centre of mass, m.
    velocity, acceleration, jerk : ndarray, shape (3,)
        Its derivatives, m/s, m/s^2, m/s^3.
    rotation : ndarray, shape (3, 3)
        Object to world.
    angular_velocity : ndarray, shape (3,)
        w, rad/s.
    angular_acceleration : ndarray, shape (3,)
        w', rad/s^2.
    angular_jerk : ndarray, shape (3,)
        w'', rad/s^3.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    angular_jerk: np.ndarray

    def position_jet(self) -> np.ndarray:
        """The position and its three derivatives as rows.

        Returns
        -------
        ndarray, shape (4, 3)
            m, m/s, m/s^2, m/s^3.
        """
        return np.array([self.position, self.velocity, self.acceleration, self.jerk], float)


class Trajectory3D(Protocol):
    """What a 3-D trajectory provides: its sample at a time (:class:`Hold3D`,
    :class:`LineTurn3D`, :class:`Circle3D`, or any object with this method)."""

    def sample(self, t: float) -> PoseSample3D:
        """The desired motion at time ``t`` (the value just after a jump at a jump instant).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        PoseSample3D
            The centre of mass (3,) m, the rotation (3, 3) and their derivatives.
        """
        ...


def axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about a unit axis (Rodrigues).

    Parameters
    ----------
    axis : array_like, shape (3,)
        Unit axis (not normalized here).
    angle : float
        rad.

    Returns
    -------
    ndarray, shape (3, 3)
        The rotation.
    """
    a = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _axis(value, name: str = "axis") -> tuple:
    axis = as_vector(value, 3, name)
    norm = float(np.linalg.norm(axis))
    if not norm > 0.0:
        raise ParameterError(f"{name} = {axis.tolist()}: expected a non-zero vector")
    return tuple((axis / norm).tolist())


@dataclass(frozen=True)
class Hold3D:
    """The object at rest.

    Parameters
    ----------
    position : array_like, shape (3,)
        The centre of mass, m.
    rotation : array_like, shape (3, 3)
        Object to world (a rotation matrix).

    Raises
    ------
    ShapeError
        A position of the wrong size.
    ParameterError
        A rotation that is not a rotation matrix.
    """

    position: tuple
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self):
        object.__setattr__(self, "position", tuple(as_vector(self.position, 3, "position").tolist()))
        object.__setattr__(self, "rotation", rotation_matrix(self.rotation, "rotation"))

    def sample(self, t: float) -> PoseSample3D:
        """The desired motion at time ``t``.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        PoseSample3D
            The pose, every derivative zero.
        """
        zero = np.zeros(3)
        return PoseSample3D(
            np.array(self.position), zero, zero, zero, np.array(self.rotation), zero, zero, zero
        )


@dataclass(frozen=True)
class LineTurn3D:
    """The centre of mass along a line while the object turns about a fixed world axis.

    Both follow the path parameter s(t) of ``profile`` over ``duration``:
    p = start + s (end - start), R = Rot(axis, s angle) R_0, so w = s' angle axis,
    w' = s'' angle axis, w'' = s''' angle axis. At rest before t = 0 and from ``duration`` on
    (the module's jump convention).

    Parameters
    ----------
    start, end : array_like, shape (3,)
        The centre of mass's ends, m.
    duration : float
        s, positive.
    axis : array_like, shape (3,)
        The world turn axis (normalized; non-zero).
    angle : float
        The turn, rad.
    start_rotation : array_like, shape (3, 3)
        R_0, object to world.
    profile : str
        "minimum_jerk" (the default) or "constant".

    Raises
    ------
    ParameterError
        A non-positive duration, a zero axis, an unknown profile, a non-rotation.
    ShapeError
        A vector of the wrong size.
    """

    start: tuple
    end: tuple
    duration: float = 1.0
    axis: tuple = (0.0, 0.0, 1.0)
    angle: float = 0.0
    start_rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    profile: str = "minimum_jerk"

    def __post_init__(self):
        for key in ("start", "end"):
            object.__setattr__(self, key, tuple(as_vector(getattr(self, key), 3, key).tolist()))
        object.__setattr__(self, "duration", positive(self.duration, "duration", "s"))
        object.__setattr__(self, "axis", _axis(self.axis))
        object.__setattr__(self, "angle", float(as_vector([self.angle], 1, "angle")[0]))
        object.__setattr__(self, "start_rotation", rotation_matrix(self.start_rotation, "start_rotation"))
        if self.profile not in PROFILES:
            raise ParameterError(f"profile = {self.profile!r}: expected one of {', '.join(PROFILES)}")

    def sample(self, t: float) -> PoseSample3D:
        """The desired motion at time ``t``.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        PoseSample3D
            Pose, twist and their derivatives.
        """
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        start, delta = np.array(self.start), np.subtract(self.end, self.start)
        axis = np.array(self.axis)
        rotation = axis_rotation(axis, s * self.angle) @ np.array(self.start_rotation)
        return PoseSample3D(
            start + s * delta,
            ds * delta,
            dds * delta,
            ddds * delta,
            rotation,
            ds * self.angle * axis,
            dds * self.angle * axis,
            ddds * self.angle * axis,
        )


def plane_axes(normal) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal pair spanning the plane of a normal, with (u, v, normal) right-handed:
    u is the first of the world axes x, y, z least aligned with the normal, made orthogonal
    to it, and v = normal x u.

    Parameters
    ----------
    normal : array_like, shape (3,)
        Non-zero (normalized here).

    Returns
    -------
    u, v : ndarray, shape (3,)
        Unit vectors.

    Raises
    ------
    ParameterError
        A zero normal.
    """
    n = np.asarray(_axis(normal, "normal"))
    axis = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = axis - axis.dot(n) * n
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


@dataclass(frozen=True)
class Circle3D:
    """The centre of mass once around a circle in any plane, with a turn about a fixed world
    axis, both with the path parameter s(t) of ``profile``.

    With (u, v) of :func:`plane_axes`, e1 = cos(phi) u + sin(phi) v and
    e2 = -sin(phi) u + cos(phi) v (so e1' = phi' e2, e2' = -phi' e1), phi = start_angle +
    2 pi s and

        p = center + radius e1,   p' = radius phi' e2,   p'' = radius (phi'' e2 - phi'^2 e1),
        p''' = radius ((phi''' - phi'^3) e2 - 3 phi' phi'' e1);

    R = Rot(turn_axis, s turn_angle) R_0 and w = s' turn_angle turn_axis (w', w'' likewise
    from the second and third derivatives of s). At rest before t = 0 and from ``period``
    on (the module's jump convention).

    Parameters
    ----------
    center : array_like, shape (3,)
        m.
    radius : float
        m, positive.
    normal : array_like, shape (3,)
        The circle's plane normal (non-zero).
    period : float
        s, positive.
    start_angle : float
        rad, from u.
    turn_axis : array_like, shape (3,)
        The world turn axis (non-zero).
    turn_angle : float
        rad.
    start_rotation : array_like, shape (3, 3)
        R_0, object to world.
    profile : str
        "minimum_jerk" (the default: it starts and ends at rest) or "constant".

    Raises
    ------
    ParameterError
        A non-positive radius or period, a zero axis, an unknown profile, a non-rotation.
    ShapeError
        A vector of the wrong size.
    """

    center: tuple
    radius: float
    normal: tuple = (1.0, 0.0, 0.0)
    period: float = 1.0
    start_angle: float = 0.0
    turn_axis: tuple = (0.0, 0.0, 1.0)
    turn_angle: float = 0.0
    start_rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    profile: str = "minimum_jerk"

    def __post_init__(self):
        object.__setattr__(self, "center", tuple(as_vector(self.center, 3, "center").tolist()))
        object.__setattr__(self, "radius", positive(self.radius, "radius", "m"))
        object.__setattr__(self, "period", positive(self.period, "period", "s"))
        object.__setattr__(self, "normal", _axis(self.normal, "normal"))
        object.__setattr__(self, "turn_axis", _axis(self.turn_axis, "turn_axis"))
        for key in ("start_angle", "turn_angle"):
            object.__setattr__(self, key, float(as_vector([getattr(self, key)], 1, key)[0]))
        object.__setattr__(self, "start_rotation", rotation_matrix(self.start_rotation, "start_rotation"))
        if self.profile not in PROFILES:
            raise ParameterError(f"profile = {self.profile!r}: expected one of {', '.join(PROFILES)}")

    def sample(self, t: float) -> PoseSample3D:
        """The desired motion at time ``t``.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        PoseSample3D
            Pose, twist and their derivatives.
        """
        s, ds, dds, ddds = profile_value(float(t), self.period, self.profile)
        u, v = plane_axes(self.normal)
        phi = self.start_angle + 2 * np.pi * s
        d1, d2, d3 = 2 * np.pi * ds, 2 * np.pi * dds, 2 * np.pi * ddds
        e1, e2 = np.cos(phi) * u + np.sin(phi) * v, -np.sin(phi) * u + np.cos(phi) * v
        r, axis = self.radius, np.array(self.turn_axis)
        rotation = axis_rotation(axis, s * self.turn_angle) @ np.array(self.start_rotation)
        return PoseSample3D(
            np.array(self.center) + r * e1,
            r * d1 * e2,
            r * (d2 * e2 - d1 * d1 * e1),
            r * ((d3 - d1**3) * e2 - 3 * d1 * d2 * e1),
            rotation,
            ds * self.turn_angle * axis,
            dds * self.turn_angle * axis,
            ddds * self.turn_angle * axis,
        )
