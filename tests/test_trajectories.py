"""Trajectories: velocity, acceleration and jerk are the derivatives of the position."""

from __future__ import annotations

import numpy as np
import pytest

from closedchain import (
    CallableTrajectory,
    Circle,
    FigureEight,
    Hold,
    Line,
    ParameterError,
    ShapeError,
    Turning,
)
from closedchain.trajectories import path_distances, sampled_path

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
        for lower, upper in (
            ("position", "velocity"),
            ("velocity", "acceleration"),
            ("acceleration", "jerk"),
        ):
            numeric = _fd(lambda s: getattr(trajectory.sample(s), lower), t)
            exact = getattr(sample, upper)
            np.testing.assert_allclose(numeric, exact, rtol=1e-6, atol=1e-6 * (1 + np.abs(exact).max()))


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
        return (
            [0.5 + 0.1 * np.sin(t), 1.2],
            [0.1 * np.cos(t), 0.0],
            [-0.1 * np.sin(t), 0.0],
            [-0.1 * np.cos(t), 0.0],
        )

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
    np.testing.assert_allclose(eight.sample(3.0).position, [0.5, 1.2], atol=1e-12)  # closed
    assert eight.distance_to_path([0.5, 1.2]) < 1e-9
    top = [0.5 + 0.45 * np.sin(np.pi / 4), 1.5]  # where sin(2 w t) = 1
    # 2001 polyline samples: chord sag ~ (curve length / 2000)^2 / (8 R) << 1e-4 m.
    assert eight.distance_to_path([top[0], 1.7]) == pytest.approx(0.2, abs=1e-4)


# ------------------------------------------------- the jump convention (issue 12)
# One rule: at a jump, sample(t) is the value just after it (right-continuous), the value
# a sample held over [t_k, t_k + h) must carry. EPS: one-sided differences with step EPS
# have truncation error EPS/2 |f''| and rounding ~ 1e-16 |f| / EPS; EPS = 1e-6 s keeps
# both below 1e-4 relative for the derivatives of order 1-1e3 of these paths.
EPS = 1e-6


def _forward(trajectory, lower, t):
    """One-sided (from the right) difference of ``lower`` at t."""
    return (getattr(trajectory.sample(t + EPS), lower) - getattr(trajectory.sample(t), lower)) / EPS


def _backward(trajectory, lower, t):
    """One-sided difference from the left of t, taken at t - EPS (away from the jump)."""
    return (getattr(trajectory.sample(t - EPS), lower) - getattr(trajectory.sample(t - 2 * EPS), lower)) / EPS


def test_constant_line_jumps_carry_the_value_after():
    """s = t/T: the velocity jumps from 0 to delta/T at t = 0 and back at t = T. At 0 the
    sample has the moving velocity (the right limit; the forward difference of the
    position is delta/T exactly, the profile being linear), before 0 it is at rest at the
    start, at T at rest at the end (the right limit), just before T still moving."""
    line = Line((0.1, 0.1), (0.9, 0.1), 1.0)
    delta = np.array([0.8, 0.0])
    np.testing.assert_allclose(line.sample(0.0).velocity, delta)
    np.testing.assert_allclose(_forward(line, "position", 0.0), delta, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(line.sample(-EPS).velocity, 0.0)
    np.testing.assert_allclose(line.sample(-1.0).position, [0.1, 0.1])
    np.testing.assert_allclose(line.sample(1.0).velocity, 0.0)
    np.testing.assert_allclose(line.sample(1.0).position, [0.9, 0.1])
    np.testing.assert_allclose(line.sample(1.0 - EPS).velocity, delta)
    np.testing.assert_allclose(_backward(line, "position", 1.0), delta, rtol=1e-6, atol=1e-9)


def test_minimum_jerk_line_has_its_jerk_at_the_start():
    """s = 10 r^3 - 15 r^4 + 6 r^5: s'''(0) = s'''(1) = 60 / T^3, s' = s'' = 0 at both ends.
    At t = 0 the sample carries the jerk 60 delta / T^3 (today's code gave 0, the value
    before the start): the forward difference of the acceleration agrees within
    EPS/2 |s''''| <= EPS/2 360 / T^4 |delta|. At t = T the sample is at rest (the value
    after); just before, the jerk is 60 delta / T^3 again (backward difference)."""
    T, delta = 1.7, np.array([0.5, 0.8])
    line = Line((0.2, 0.5), (0.7, 1.3), T, "minimum_jerk")
    jerk = 60.0 * delta / T**3
    bound = EPS * 360.0 / T**4 * np.abs(delta) + 1e-6
    np.testing.assert_allclose(line.sample(0.0).jerk, jerk, rtol=1e-12)
    assert np.all(np.abs(_forward(line, "acceleration", 0.0) - jerk) <= 2 * bound)
    for name in ("velocity", "acceleration", "jerk"):
        np.testing.assert_allclose(getattr(line.sample(-EPS), name), 0.0)
        np.testing.assert_allclose(getattr(line.sample(T), name), 0.0)
    np.testing.assert_allclose(line.sample(T).position, [0.7, 1.3])
    np.testing.assert_allclose(line.sample(T - EPS).jerk, jerk, rtol=1e-5)
    assert np.all(np.abs(_backward(line, "acceleration", T) - jerk) <= 3 * bound)


def test_turning_angle_follows_the_same_rule():
    """The angle's minimum-jerk profile: angular jerk 60 turn / T^3 at t = 0 (forward
    difference of the angular acceleration, bound as for the line), rest before 0 and
    from T on; the position is its path's, the line's rule."""
    T, turn = 2.0, 0.5
    turning = Turning(Line((0.0, 0.6), (0.15, 0.7), T, "minimum_jerk"), 0.1, 0.1 + turn, T)
    first = turning.sample(0.0)
    assert first.angular_jerk == pytest.approx(60 * turn / T**3, rel=1e-12)
    forward = (turning.sample(EPS).angular_acceleration - first.angular_acceleration) / EPS
    assert forward == pytest.approx(60 * turn / T**3, abs=EPS * 360 * turn / T**4 + 1e-6)
    np.testing.assert_allclose(first.jerk, 60 * np.array([0.15, 0.1]) / T**3, rtol=1e-12)
    before, end = turning.sample(-EPS), turning.sample(T)
    assert (before.angle, before.angular_velocity, before.angular_jerk) == (0.1, 0.0, 0.0)
    assert (end.angle, end.angular_velocity, end.angular_jerk) == (0.1 + turn, 0.0, 0.0)
    constant = Turning(Hold((0.0, 0.6)), 0.0, turn, T, "constant")
    assert constant.sample(0.0).angular_velocity == pytest.approx(turn / T)
    assert constant.sample(T).angular_velocity == 0.0


@pytest.mark.parametrize("trajectory", TRAJECTORIES[2:], ids=lambda t: type(t).__name__)
def test_periodic_paths_have_no_jump_at_the_start(trajectory):
    """Circle and figure-eight are smooth for every t (periodic): at t = 0 the one-sided
    differences from both sides agree with the sample, within EPS |next derivative| (the
    largest, r w^4 ~ 1e2 here, times EPS, plus rounding)."""
    for lower, upper in (("position", "velocity"), ("velocity", "acceleration"), ("acceleration", "jerk")):
        exact = getattr(trajectory.sample(0.0), upper)
        scale = 1e-3 * (1 + np.abs(exact).max())
        np.testing.assert_allclose(_forward(trajectory, lower, 0.0), exact, atol=scale)
        np.testing.assert_allclose(_backward(trajectory, lower, 0.0), exact, atol=scale)


def test_hold_and_a_users_function_are_returned_as_they_are():
    """Hold has nothing to jump; a CallableTrajectory returns its function's values (the
    user's function follows the rule: here a velocity step at 0.5 s, right-continuous)."""
    hold = Hold((0.3, 0.4))
    for t in (-1.0, 0.0, 7.0):
        sample = hold.sample(t)
        np.testing.assert_allclose(sample.position, [0.3, 0.4])
        for name in ("velocity", "acceleration", "jerk"):
            np.testing.assert_allclose(getattr(sample, name), 0.0)

    def step(t):
        v = 1.0 if t >= 0.5 else 0.0
        return ([max(t - 0.5, 0.0), 0.0], [v, 0.0], [0.0, 0.0], [0.0, 0.0])

    user = CallableTrajectory(step)
    np.testing.assert_allclose(user.sample(0.5).velocity, [1.0, 0.0])
    np.testing.assert_allclose(user.sample(0.5 - EPS).velocity, [0.0, 0.0])


def _brute_distance(point, vertices) -> float:
    """Point-to-polyline distance written out per segment (the test's own formula: the
    foot of the perpendicular clamped to the segment, Euclid's distance to it)."""
    best = np.inf
    for a, b in zip(vertices[:-1], vertices[1:]):
        ab = b - a
        s = 0.0 if not ab @ ab else min(1.0, max(0.0, (point - a) @ ab / (ab @ ab)))
        best = min(best, float(np.hypot(*(point - (a + s * ab)))))
    return best


class _Wiggle:
    """A user's trajectory (the protocol only): path_distances must ask it point by point."""

    def sample(self, t):
        return Circle((0.1, 0.2), 0.3, 2.0).sample(t)

    def distance_to_path(self, point, duration):
        assert np.shape(point) == (2,)  # the protocol's one point
        return Circle((0.1, 0.2), 0.3, 2.0).distance_to_path(point, duration)


@pytest.mark.parametrize(
    "trajectory,duration",
    [
        (FigureEight((0.1, 0.2), 0.3, 0.2, 2.0), 3.0),
        (Circle((0.1, 0.2), 0.3, 2.0), 1.2),
        (Line((0.0, 0.0), (0.4, 0.3), 1.0), 2.0),
        (Hold((0.1, -0.2)), 1.0),
        (Turning(FigureEight((0.1, 0.2), 0.3, 0.2, 2.0), 0.0, 1.0, 1.0), 1.5),
    ],
)
def test_path_distances_are_the_distances_to_the_sampled_path(trajectory, duration):
    """path_distances (the batched, k-d-tree-pruned scan the metrics use) against the
    distance to the same polyline computed per segment by the test's own formula, at
    points on, near (1 mm) and far (0.5 m) from the path, and the figure-eight's crossing:
    the pruning is exact, so only rounding separates them (1e-15 m on a 0.3 m scene)."""
    rng = np.random.default_rng(3)
    on = np.array([trajectory.sample(t).position for t in np.linspace(0.0, duration, 60)])
    points = np.vstack(
        [
            on,
            on + 1e-3 * rng.standard_normal(on.shape),
            on + 0.5 * rng.standard_normal(on.shape),
            [[0.1, 0.2]],
        ]
    )
    batched = path_distances(trajectory, points, duration)
    assert batched.shape == (len(points),)
    path = getattr(trajectory, "path", trajectory)
    if isinstance(path, Hold):
        expected = np.hypot(*(points - np.array(path.point)).T)
    elif isinstance(path, Circle) and duration >= path.period:
        expected = np.abs(np.hypot(*(points - np.array(path.center)).T) - path.radius)
    else:
        vertices = (
            np.array([path.start, path.end])
            if isinstance(path, Line)
            else sampled_path(path, min(duration, getattr(path, "period", duration)))
        )
        expected = np.array([_brute_distance(p, vertices) for p in points])
    np.testing.assert_allclose(batched, expected, rtol=0, atol=1e-15)
    one = [trajectory.distance_to_path(p, duration) for p in points[::7]]
    np.testing.assert_allclose(batched[::7], one, rtol=0, atol=1e-15)


def test_path_distances_ask_a_user_trajectory_point_by_point():
    points = np.array([[0.4, 0.2], [0.1, 0.6], [0.0, 0.0]])
    np.testing.assert_allclose(
        path_distances(_Wiggle(), points, 3.0), np.abs(np.hypot(*(points - [0.1, 0.2]).T) - 0.3), atol=1e-15
    )
