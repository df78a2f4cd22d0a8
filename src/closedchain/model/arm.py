"""Planar two-link (2-R) arm: kinematics, Jacobian and its time derivatives.

Angles: ``q = (q1, q2)`` with ``q1`` absolute from +x and ``q2`` the elbow angle
relative to link 1 (the paper's theta1, theta2 for the left arm and theta3,
theta4 for the right arm). Lengths in m, angles in rad, time in s.

Notation used below: ``a1 = l1 (cos q1, sin q1)`` and ``a2 = l2 (cos(q1+q2),
sin(q1+q2))`` are the link vectors, ``perp(v) = (-v_y, v_x)``. The tip is
``p = base + a1 + a2`` and the Jacobian (paper Section II, Gamma1/Gamma2) is
``Gamma = [perp(a1 + a2), perp(a2)]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from .._checks import as_vector, positive
from ..errors import ParameterError, SingularConfigurationError, UnreachableError
from ._ops import is_symbolic, ops_for

__all__ = ["TwoLinkArm"]

#: Relative margin inside the reachable annulus below which the inverse
#: kinematics reports the point as unreachable instead of returning a
#: stretched/folded (singular) pose: 1e-12 of the outer reach.
REACH_MARGIN = 1e-12


def _vec2(value, name):
    return value if is_symbolic(value) else as_vector(value, 2, name)


@dataclass(frozen=True)
class TwoLinkArm:
    """A planar 2-R arm (the paper's; see the module docstring for the notation).

    Parameters
    ----------
    base : tuple of float, shape (2,)
        Base position, m.
    links : tuple of float, shape (2,)
        Link lengths (l1, l2), m (> 0).
    elbow_sign : int
        +1 or -1: the sign of the elbow angle ``q2`` chosen by the inverse kinematics
        (the assembly mode).
    name : str
        Used in error messages.

    Raises
    ------
    ParameterError
        A non-positive length or a sign not -1 or 1.
    """

    base: tuple[float, float] = (0.0, 0.0)
    links: tuple[float, float] = (1.0, 1.0)
    elbow_sign: int = 1
    name: str = "arm"

    def __post_init__(self):
        base = tuple(float(b) for b in as_vector(self.base, 2, f"{self.name} base"))
        links = tuple(
            positive(length, f"{self.name} link {i + 1} length", "m")
            for i, length in enumerate(_pair(self.links, f"{self.name} links"))
        )
        if self.elbow_sign not in (-1, 1) or isinstance(self.elbow_sign, bool):
            raise ParameterError(f"{self.name} elbow sign = {self.elbow_sign!r}: expected -1 or 1")
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "elbow_sign", int(self.elbow_sign))

    # ------------------------------------------------------------------ reach
    @property
    def reach(self) -> tuple[float, float]:
        """Inner and outer radius (m) of the annulus the tip can reach."""
        l1, l2 = self.links
        return abs(l1 - l2), l1 + l2

    def check_reachable(self, point: Vector, *, what: str = "point") -> np.ndarray:
        """Check that a point is strictly inside the reachable annulus.

        Parameters
        ----------
        point : array_like, shape (2,)
            m.
        what : str
            How the point is named in the message.

        Returns
        -------
        ndarray, shape (2,)
            The point, m.

        Raises
        ------
        UnreachableError
            The point is not strictly reachable (names it, its distance and the reach).
        """
        p = as_vector(point, 2, what)
        inner, outer = self.reach
        r = float(np.hypot(p[0] - self.base[0], p[1] - self.base[1]))
        margin = REACH_MARGIN * outer
        if not (inner + margin < r < outer - margin):
            raise UnreachableError(
                f"{what} ({p[0]:.6g}, {p[1]:.6g}) m is at distance {r:.6g} m from the "
                f"{self.name} base ({self.base[0]:.6g}, {self.base[1]:.6g}); the {self.name} "
                f"reaches only distances strictly between {inner:.6g} and {outer:.6g} m"
            )
        return p

    # ------------------------------------------------------------- kinematics
    def _link_vectors(self, q: Vector):
        ops = ops_for(q)
        l1, l2 = self.links
        q12 = q[0] + q[1]
        a1 = ops.vector([l1 * ops.cos(q[0]), l1 * ops.sin(q[0])])
        a2 = ops.vector([l2 * ops.cos(q12), l2 * ops.sin(q12)])
        return ops, a1, a2

    def forward_kinematics(self, q: Vector):
        """Tip position ``p = base + a1 + a2``.

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles, rad.

        Returns
        -------
        ndarray, shape (2,)
            p, m.
        """
        q = _vec2(q, "q")
        ops, a1, a2 = self._link_vectors(q)
        return ops.vector([self.base[0] + a1[0] + a2[0], self.base[1] + a1[1] + a2[1]])

    def joint_positions(self, q: Vector) -> np.ndarray:
        """Base, elbow and tip positions (for drawing).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles, rad.

        Returns
        -------
        ndarray, shape (3, 2)
            m.
        """
        q = as_vector(q, 2, "q")
        _, a1, a2 = self._link_vectors(q)
        base = np.asarray(self.base)
        return np.array([base, base + a1, base + a1 + a2])

    def jacobian(self, q: Vector):
        """Jacobian Gamma: tip velocity = Gamma @ q_dot (paper Section II).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles, rad.

        Returns
        -------
        ndarray, shape (2, 2)
            m/rad.
        """
        q = _vec2(q, "q")
        ops, a1, a2 = self._link_vectors(q)
        return ops.matrix([[-(a1[1] + a2[1]), -a2[1]], [a1[0] + a2[0], a2[0]]])

    def jacobian_rate(self, q: Vector, q_dot: Vector):
        """d/dt Gamma along a joint velocity.

        Parameters
        ----------
        q, q_dot : array_like, shape (2,)
            Joint angles (rad) and rates (rad/s).

        Returns
        -------
        ndarray, shape (2, 2)
            m/(rad s).
        """
        q, q_dot = _vec2(q, "q"), _vec2(q_dot, "q_dot")
        ops, a1, a2 = self._link_vectors(q)
        w1, w12 = q_dot[0], q_dot[0] + q_dot[1]
        # d/dt perp(a_i) = -w_i a_i
        return ops.matrix(
            [[-(w1 * a1[0] + w12 * a2[0]), -w12 * a2[0]], [-(w1 * a1[1] + w12 * a2[1]), -w12 * a2[1]]]
        )

    def jacobian_second_rate(self, q: Vector, q_dot: Vector, q_ddot: Vector):
        """d^2/dt^2 Gamma given the joint velocity and acceleration.

        Parameters
        ----------
        q, q_dot, q_ddot : array_like, shape (2,)
            rad, rad/s, rad/s^2.

        Returns
        -------
        ndarray, shape (2, 2)
            m/(rad s^2).
        """
        q, q_dot, q_ddot = _vec2(q, "q"), _vec2(q_dot, "q_dot"), _vec2(q_ddot, "q_ddot")
        ops, a1, a2 = self._link_vectors(q)
        w1, w12 = q_dot[0], q_dot[0] + q_dot[1]
        e1, e12 = q_ddot[0], q_ddot[0] + q_ddot[1]
        # d/dt (-w a) = -e a - w^2 perp(a), perp(a) = (-a_y, a_x)
        c1 = [-(e1 * a1[0] - w1**2 * a1[1]), -(e1 * a1[1] + w1**2 * a1[0])]
        c2 = [-(e12 * a2[0] - w12**2 * a2[1]), -(e12 * a2[1] + w12**2 * a2[0])]
        return ops.matrix([[c1[0] + c2[0], c2[0]], [c1[1] + c2[1], c2[1]]])

    def inverse_kinematics(self, point: Vector):
        """Joint angles placing the tip at a point.

        The elbow angle takes the sign ``elbow_sign``; ``q1`` is wrapped to (-pi, pi].

        Parameters
        ----------
        point : array_like, shape (2,)
            m; numeric or symbolic (not checked).

        Returns
        -------
        ndarray, shape (2,)
            q, rad.

        Raises
        ------
        UnreachableError
            A numeric point outside the open annulus of :attr:`reach`.
        """
        if not is_symbolic(point):
            point = self.check_reachable(point)
        ops = ops_for(point)
        l1, l2 = self.links
        dx, dy = point[0] - self.base[0], point[1] - self.base[1]
        cos_q2 = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        q2 = self.elbow_sign * ops.arccos(cos_q2)
        q1 = ops.arctan2(dy, dx) - ops.arctan2(l2 * ops.sin(q2), l1 + l2 * ops.cos(q2))
        if not is_symbolic(point):
            q1 = float(np.angle(np.exp(1j * q1)))
        return ops.vector([q1, q2])

    def inverse_kinematics_derivatives(
        self, p: Vector, v: Vector, a: Vector, j: Vector, *, cond_limit: float = 1e8
    ):
        """Joint angles and their first three time derivatives for a tip motion.

        From differentiating ``p = fk(q)`` three times: ``v = Gamma q'``,
        ``a = Gamma q'' + Gamma' q'``, ``j = Gamma q''' + 2 Gamma' q'' + Gamma'' q'``.

        Parameters
        ----------
        p, v, a, j : array_like, shape (2,)
            Tip position (m), velocity (m/s), acceleration (m/s^2) and jerk (m/s^3).
        cond_limit : float
            Largest cond(Gamma) accepted.

        Returns
        -------
        q : ndarray, shape (2,)
            rad.
        q_dot : ndarray, shape (2,)
            rad/s.
        q_ddot : ndarray, shape (2,)
            rad/s^2.
        q_dddot : ndarray, shape (2,)
            rad/s^3.

        Raises
        ------
        SingularConfigurationError
            cond(Gamma) > ``cond_limit`` (arm stretched or folded).
        UnreachableError
            ``p`` out of reach.
        """
        v, a, j = (as_vector(x, 2, n) for x, n in ((v, "v"), (a, "a"), (j, "j")))
        q = self.inverse_kinematics(p)
        gamma = self.jacobian(q)
        cond = np.linalg.cond(gamma)
        if not cond < cond_limit:
            raise SingularConfigurationError(
                f"{self.name} Jacobian at q = ({q[0]:.6g}, {q[1]:.6g}) rad has condition "
                f"number {cond:.3g} > {cond_limit:.3g} (arm stretched or folded)"
            )
        q_dot = np.linalg.solve(gamma, v)
        gamma_dot = self.jacobian_rate(q, q_dot)
        q_ddot = np.linalg.solve(gamma, a - gamma_dot @ q_dot)
        gamma_ddot = self.jacobian_second_rate(q, q_dot, q_ddot)
        q_dddot = np.linalg.solve(gamma, j - 2.0 * gamma_dot @ q_ddot - gamma_ddot @ q_dot)
        return q, q_dot, q_ddot, q_dddot


def _pair(value, name):
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 2:
        raise ParameterError(f"{name} = {value!r}: expected two lengths (m)")
    return tuple(value)
