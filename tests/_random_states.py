"""Test helpers: the five-bar's kinematics written again from scratch, and random states.

Nothing here calls closedchain's kinematics or dynamics: the tip position,
Jacobian and the inverse kinematics (by intersecting two circles, a different
construction from the package's law-of-cosines formula) are re-derived, so the
tests compare two independent implementations. Only :func:`make_model` touches
the package, to build the FiveBar under test (and :func:`extended_states` its closure,
to decide reachability while sampling).

:func:`extended_states` gives the paper's reduced state (theta_L, w_L, tau) (8,);
:func:`full_states` completes it to the general controller's x = [q, q_dot, tau] (12,)
with the right arm from :func:`circle_ik` and equal tip velocities.
"""

from __future__ import annotations

import math

import numpy as np

from closedchain import FiveBar
from closedchain.errors import UnreachableError

#: (l0, l1, l2, l3, l4) in m: the paper's equal lengths and two unequal sets.
LINK_SETS = (
    (1.0, 1.0, 1.0, 1.0, 1.0),
    (0.8, 0.9, 0.7, 1.1, 0.6),
    (1.3, 1.0, 1.2, 0.9, 1.1),
)

#: All four assembly modes (signs of theta2, theta4); (-1, 1) is the default.
ELBOW_SETS = ((-1, 1), (1, -1), (1, 1), (-1, -1))

MASS, GRAVITY = 10.0, 9.81


def make_model(lengths, elbow_signs=(-1, 1), mass=MASS, gravity=GRAVITY) -> FiveBar:
    l0, l1, l2, l3, l4 = lengths
    return FiveBar(
        base_separation=l0,
        left_links=(l1, l2),
        right_links=(l3, l4),
        object_mass=mass,
        gravity=gravity,
        elbow_signs=elbow_signs,
    )


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def tip(base, links, q) -> np.ndarray:
    """Tip of a 2-R arm: base + l1 (cos q1, sin q1) + l2 (cos(q1+q2), sin(q1+q2))."""
    l1, l2 = links
    return np.array(
        [
            base[0] + l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]),
            base[1] + l1 * math.sin(q[0]) + l2 * math.sin(q[0] + q[1]),
        ]
    )


def jac(links, q) -> np.ndarray:
    """d tip / d q (2, 2), differentiated by hand from :func:`tip`."""
    l1, l2 = links
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def circle_ik(base, links, point, sign) -> np.ndarray:
    """Joint angles putting the tip at ``point`` with elbow angle of sign ``sign``.

    The elbow lies on the circle of radius l1 about the base and on the circle of
    radius l2 about the point; of the two intersections the one giving
    sign(q2) = ``sign`` is kept. Returns q (2,) with q1 in [-pi, pi).
    """
    l1, l2 = links
    d = np.asarray(point, float) - np.asarray(base, float)
    r = math.hypot(d[0], d[1])
    if not abs(l1 - l2) < r < l1 + l2:
        raise ValueError(f"point {point} unreachable")
    u = d / r
    perp = np.array([-u[1], u[0]])
    along = (l1 * l1 - l2 * l2 + r * r) / (2.0 * r)
    height = math.sqrt(max(l1 * l1 - along * along, 0.0))
    for side in (1.0, -1.0):
        elbow = along * u + side * height * perp  # relative to the base
        q1 = math.atan2(elbow[1], elbow[0])
        link2 = d - elbow
        q2 = float(wrap(math.atan2(link2[1], link2[0]) - q1))
        if np.sign(q2) == sign:
            return np.array([float(wrap(q1)), q2])
    raise AssertionError("no intersection with the requested elbow sign")


def sample_state(model: FiveBar, rng: np.random.Generator, *, min_sin=0.2, max_rate=2.0):
    """A random consistent state of the five-bar, built without the package's kinematics.

    theta_L = (theta1, theta2) with sign(theta2) = model.elbow_signs[0] and
    |sin theta2| > min_sin; the object must be reachable by the right arm with
    |sin theta4| > min_sin. theta_R by :func:`circle_ik` with sign(theta4) =
    model.elbow_signs[1]; left rates uniform in +/- max_rate rad/s, right rates
    from equal tip velocities J_R w_R = J_L w_L.
    Returns (theta_L, theta_R, w_L, w_R), each (2,).
    """
    l0 = model.base_separation
    left, right = model.left_links, model.right_links
    sign_l, sign_r = model.elbow_signs
    lo = math.asin(min_sin)
    max_cos = math.sqrt(1.0 - min_sin**2)
    for _ in range(10_000):
        theta_L = np.array([rng.uniform(-math.pi, math.pi), sign_l * rng.uniform(lo, math.pi - lo)])
        p = tip((0.0, 0.0), left, theta_L)
        r2 = (p[0] - l0) ** 2 + p[1] ** 2
        cos4 = (r2 - right[0] ** 2 - right[1] ** 2) / (2.0 * right[0] * right[1])
        if abs(cos4) < max_cos:
            break
    else:  # pragma: no cover
        raise AssertionError("no reachable state found")
    theta_R = circle_ik((l0, 0.0), right, p, sign_r)
    w_L = rng.uniform(-max_rate, max_rate, 2)
    w_R = np.linalg.solve(jac(right, theta_R), jac(left, theta_L) @ w_L)
    return theta_L, theta_R, w_L, w_R


def extended_states(model, rng, n):
    """n dynamically extended states x (8,) for linearization tests: closure reachable,
    |sin theta2|, |sin theta4| > 0.2,
    rates in [-2, 2] rad/s, torques in [-100, 100] N m; theta2 has the model's left elbow sign."""
    states = []
    while len(states) < n:
        theta = np.array([rng.uniform(-np.pi, np.pi), model.elbow_signs[0] * rng.uniform(0.0, np.pi)])
        if abs(np.sin(theta[1])) <= 0.2:
            continue
        try:
            theta_right = model.right_angles(theta)
        except UnreachableError:  # sampling only: the package's closure decides reachability
            continue
        if abs(np.sin(theta_right[1])) <= 0.2:
            continue
        assert np.sign(theta_right[1]) == model.elbow_signs[1]
        states.append(np.concatenate([theta, rng.uniform(-2, 2, 2), rng.uniform(-100, 100, 4)]))
    return states


def full_state(model, x) -> np.ndarray:
    """The general controller's state [q (4), q_dot (4), tau (4)] of a five-bar state
    x = (theta_L, w_L, tau) (8,) of :func:`extended_states`: the right arm by
    :func:`circle_ik` (elbow sign model.elbow_signs[1]) and equal tip velocities
    J_R w_R = J_L w_L, without the package's kinematics."""
    x = np.asarray(x, dtype=float)
    theta_L, w_L, tau = x[0:2], x[2:4], x[4:8]
    point = tip((0.0, 0.0), model.left_links, theta_L)
    theta_R = circle_ik((model.base_separation, 0.0), model.right_links, point, model.elbow_signs[1])
    w_R = np.linalg.solve(jac(model.right_links, theta_R), jac(model.left_links, theta_L) @ w_L)
    return np.concatenate([theta_L, theta_R, w_L, w_R, tau])


def full_states(model, rng, n):
    """n states [q, q_dot, tau] (12,) of the general controller: :func:`extended_states`
    completed by :func:`full_state`."""
    return [full_state(model, x) for x in extended_states(model, rng, n)]
