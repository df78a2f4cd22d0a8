"""Desired motions of a 3-D object: its centre of mass and its rotation, with derivatives.

A 3-D trajectory is any object with ``sample(t) -> PoseSample3D`` (t in s). Provided:
:class:`Hold3D` (at rest) and :class:`LineTurn3D` (the centre of mass along a straight
line while the object turns about a fixed world axis, both by one profile). They know
nothing about arms or charts: the controller turns the rotation and its angular
derivatives into its chart's derivatives (:mod:`closedchain.control.reference3d`).

The jump convention is the planar one (:mod:`closedchain.trajectories`): every trajectory
is right-continuous in t, so a sample at a jump instant sees the value just after it (at
rest before t = 0, the profile on [0, duration), at rest at the end from t = duration on).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import as_vector, positive, rotation_matrix
from .errors import ParameterError
from .trajectories import PROFILES, profile_value

__all__ = ["Hold3D", "LineTurn3D", "PoseSample3D", "axis_rotation"]


@dataclass(frozen=True)
class PoseSample3D:
    """Desired object motion at one instant, world frame: the centre of mass's
    ``position`` (3,) m and its ``velocity``, ``acceleration``, ``jerk`` (3,) (m/s, m/s^2,
    m/s^3); the ``rotation`` (3, 3) (object to world) and the angular ``angular_velocity``
    w (3,) rad/s, ``angular_acceleration`` w' (3,) rad/s^2, ``angular_jerk`` w'' (3,)
    rad/s^3, so that R' = [w]x R."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    angular_jerk: np.ndarray

    def position_jet(self) -> np.ndarray:
        """(4, 3): the position and its three derivatives as rows."""
        return np.array([self.position, self.velocity, self.acceleration, self.jerk], float)


def axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` rad about the unit ``axis`` (3,) (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _axis(value) -> tuple:
    axis = as_vector(value, 3, "axis")
    norm = float(np.linalg.norm(axis))
    if not norm > 0.0:
        raise ParameterError(f"axis = {axis.tolist()}: expected a non-zero vector")
    return tuple((axis / norm).tolist())


@dataclass(frozen=True)
class Hold3D:
    """The object at rest: centre of mass at ``position`` (3,) m, ``rotation`` (3, 3)."""

    position: tuple
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self):
        object.__setattr__(self, "position", tuple(as_vector(self.position, 3,
                                                             "position").tolist()))
        object.__setattr__(self, "rotation", rotation_matrix(self.rotation, "rotation"))

    def sample(self, t: float) -> PoseSample3D:
        zero = np.zeros(3)
        return PoseSample3D(np.array(self.position), zero, zero, zero,
                            np.array(self.rotation), zero, zero, zero)


@dataclass(frozen=True)
class LineTurn3D:
    """The centre of mass from ``start`` to ``end`` (3,) m while the object turns by
    ``angle`` rad about the world ``axis`` (3,) from ``start_rotation`` (3, 3), both with
    the path parameter s(t) of ``profile`` ("minimum_jerk", the default, or "constant")
    over ``duration`` s: p = start + s (end - start), R = Rot(axis, s angle) R_0, so
    w = s' angle axis, w' = s'' angle axis, w'' = s''' angle axis. At rest before t = 0
    and from ``duration`` on (the module's jump convention)."""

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
        object.__setattr__(self, "start_rotation", rotation_matrix(self.start_rotation,
                                                             "start_rotation"))
        if self.profile not in PROFILES:
            raise ParameterError(
                f"profile = {self.profile!r}: expected one of {', '.join(PROFILES)}")

    def sample(self, t: float) -> PoseSample3D:
        s, ds, dds, ddds = profile_value(float(t), self.duration, self.profile)
        start, delta = np.array(self.start), np.subtract(self.end, self.start)
        axis = np.array(self.axis)
        rotation = axis_rotation(axis, s * self.angle) @ np.array(self.start_rotation)
        return PoseSample3D(start + s * delta, ds * delta, dds * delta, ddds * delta, rotation,
                            ds * self.angle * axis, dds * self.angle * axis,
                            ddds * self.angle * axis)
