"""Trajectories: velocity, acceleration and jerk are the derivatives of the position."""

from __future__ import annotations

import numpy as np
import pytest

from closedchain import CallableTrajectory, Circle, FigureEight, Line, ParameterError, ShapeError

# Central differences with step H have truncation error ~ H^2/6 |f'''| and
# rounding ~ eps |f| / H; with H = 1e-5 s and derivatives of order 1-1e3 in SI
# units both stay below 1e-6 relative to the scale used as atol.
H = 1e-5


def _fd(function, t):
    return (function(t + H) - function(t - H)) / (2 * H)


TRAJECTORIES = [
    Line((0.1, 0.1), (0.9, 0.1), 1.0),
    Line((0.2, 0.5), (0.7, 1.3), 1.7, "minimum_jerk"),
    Circle((0.5, 1.55), 0.25, 2.0),
    Circle((0.3, 1.2), 0.1, 0.7, start_angle=1.0, direction=-1),
    FigureEight((0.5, 1.2), 0.45, 0.3, 3.0),
]


@pytest.mark.parametrize("trajectory", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_derivatives_match_finite_differences(trajectory):
    times = np.linspace(0.05, 0.95, 13)  # inside the motion, away from the line's end points
    for t in times:
        sample = trajectory.sample(t)
        for lower, upper in (("position", "velocity"), ("velocity", "acceleration"),
                             ("acceleration", "jerk")):
            numeric = _fd(lambda s: getattr(trajectory.sample(s), lower), t)
            exact = getattr(sample, upper)
            np.testing.assert_allclose(numeric, exact, rtol=1e-6,
                                       atol=1e-6 * (1 + np.abs(exact).max()))


def test_line_profiles_start_end_and_rest():
    line = Line((0.1, 0.1), (0.9, 0.1), 1.0)
    np.testing.assert_allclose(line.sample(0.0).velocity, [0.8, 0.0])  # constant 0.8 m/s
    np.testing.assert_allclose(line.sample(1.5).position, [0.9, 0.1])
    np.testing.assert_allclose(line.sample(1.5).velocity, [0.0, 0.0])
    smooth = Line((0.1, 0.1), (0.9, 0.1), 1.0, "minimum_jerk")
    for t in (0.0, 1.0):
        np.testing.assert_allclose(smooth.sample(t).velocity, 0.0, atol=1e-12)
        np.testing.assert_allclose(smooth.sample(t).acceleration, 0.0, atol=1e-12)
    np.testing.assert_allclose(smooth.sample(0.5).position, [0.5, 0.1])  # symmetric profile
    assert line.distance_to_path([0.5, 0.3]) == pytest.approx(0.2)
    assert line.distance_to_path([1.2, 0.5]) == pytest.approx(0.5)  # beyond the end: to the end


def test_circle_geometry_and_direction():
    ccw = Circle((0.5, 1.55), 0.25, 2.0)
    cw = Circle((0.5, 1.55), 0.25, 2.0, direction=-1)
    np.testing.assert_allclose(ccw.sample(0.0).position, [0.75, 1.55])
    np.testing.assert_allclose(ccw.sample(0.5).position, [0.5, 1.80], atol=1e-12)
    np.testing.assert_allclose(cw.sample(0.5).position, [0.5, 1.30], atol=1e-12)
    speed = np.linalg.norm(ccw.sample(0.3).velocity)
    assert speed == pytest.approx(2 * np.pi * 0.25 / 2.0)
    assert ccw.distance_to_path([0.8, 1.55], 2.0) == pytest.approx(0.05)


def test_callable_trajectory_and_errors():
    def figure(t):
        return ([0.5 + 0.1 * np.sin(t), 1.2], [0.1 * np.cos(t), 0.0],
                [-0.1 * np.sin(t), 0.0], [-0.1 * np.cos(t), 0.0])

    user = CallableTrajectory(figure)
    np.testing.assert_allclose(user.sample(0.0).velocity, [0.1, 0.0])
    assert user.distance_to_path([0.5, 1.3], 1.0) == pytest.approx(0.1, rel=1e-6)
    with pytest.raises(ShapeError, match="trajectory velocity at t = 0 s"):
        CallableTrajectory(lambda t: ([0, 0], [0, 0, 0], [0, 0], [0, 0])).sample(0.0)
    with pytest.raises(ParameterError, match="profile = 'fast'"):
        Line((0, 0), (1, 1), 1.0, "fast")
    with pytest.raises(ParameterError, match="radius = -1"):
        Circle((0, 0), -1, 1.0)
    with pytest.raises(ParameterError, match="direction = 0"):
        Circle((0, 0), 1, 1.0, direction=0)


def test_figure_eight_geometry():
    eight = FigureEight((0.5, 1.2), 0.45, 0.3, 3.0)
    np.testing.assert_allclose(eight.sample(0.0).position, [0.5, 1.2])
    np.testing.assert_allclose(eight.sample(0.75).position, [0.95, 1.2], atol=1e-12)  # quarter
    np.testing.assert_allclose(eight.sample(3.0).position, [0.5, 1.2], atol=1e-12)   # closed
    assert eight.distance_to_path([0.5, 1.2]) < 1e-9
    top = [0.5 + 0.45 * np.sin(np.pi / 4), 1.5]          # where sin(2 w t) = 1
    # 2001 polyline samples: chord sag ~ (curve length / 2000)^2 / (8 R) << 1e-4 m.
    assert eight.distance_to_path([top[0], 1.7]) == pytest.approx(0.2, abs=1e-4)
