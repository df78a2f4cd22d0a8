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

The names below are this package's; they are defined in its private modules (``_base``:
the sample, the protocol, the profiles, :class:`CallableTrajectory`; ``_lines``:
:class:`Line`, :class:`Hold`, :class:`Turning`; ``_curves``: :class:`Circle`,
:class:`FigureEight`), which are not part of the API.
"""

from __future__ import annotations

from ._base import (
    PROFILES,
    CallableTrajectory,
    Trajectory,
    TrajectorySample,
    path_distances,
    profile_value,
    sampled_path,
)
from ._curves import Circle, FigureEight
from ._lines import Hold, Line, Turning

__all__ = [
    "TrajectorySample",
    "Trajectory",
    "Line",
    "Circle",
    "FigureEight",
    "CallableTrajectory",
    "Hold",
    "Turning",
    "path_distances",
    "profile_value",
    "sampled_path",
    "PROFILES",
]
