"""The paper's mechanism: two planar 2-R arms holding a point mass (a five-bar).

Yun & Kumar (1991), Section II, for arbitrary link lengths. Left arm: base at
(0, 0), joints theta1 (absolute) and theta2 (elbow, relative). Right arm: base
at (l0, 0), joints theta3, theta4. Both tips hold the object (mass m) through
revolute pairs, so the tips coincide at the object position p. Links are
massless; gravity g acts along -y.

The independent coordinates are the left-arm angles ``theta_L = (theta1,
theta2)``; the right-arm angles follow from the loop closure. Every method
accepts numpy arrays (shape-checked) or CasADi/sympy symbols (not checked), so
each equation below exists once and serves numbers, code generation and the
symbolic checks alike. Units: m, kg, s, rad, N, N m.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._types import Vector
from .._checks import as_vector, mass_scale_note
from ..errors import ParameterError, SingularConfigurationError
from ._fivebar_kinematics import _FiveBarKinematics
from ._fivebar_parts import _check_fields, _inv2, _is_fivebar, _vec
from ._ops import ops_for
from .arm import TwoLinkArm

if TYPE_CHECKING:
    from .mechanism import Mechanism

__all__ = ["FiveBar"]


@dataclass(frozen=True)
class FiveBar(_FiveBarKinematics):
    """Parameters of the dual-arm five-bar linkage (frozen).

    Parameters
    ----------
    base_separation : float
        l0, distance from the left base (0, 0) to the right base (l0, 0), m.
    left_links, right_links : tuple of float, shape (2,)
        (l1, l2) and (l3, l4), m.
    object_mass : float or casadi.SX or sympy.Expr
        m, kg; a positive number, or a CasADi/sympy symbol to build graphs in which the
        mass is a runtime input (the sweep's plant does; the model's methods then take
        arguments of that back-end).
    gravity : float
        g >= 0, m/s^2, acting along -y.
    elbow_signs : tuple of int, shape (2,)
        Signs of theta2 and theta4 (assembly mode); the default (-1, 1) puts both elbows
        up and out.

    Raises
    ------
    ParameterError
        A non-positive length or mass, a negative gravity, a sign not -1 or 1.

    Notes
    -----
    The kinematics (:meth:`object_position`, :meth:`right_angles`, :meth:`inverse_kinematics`,
    the Jacobians :meth:`Gamma1`, :meth:`Gamma2`, :meth:`Gamma1_dot`, :meth:`right_rates`,
    :meth:`object_velocity`) are inherited from a private base class; the dynamics are here.
    """

    base_separation: float = 1.0
    left_links: tuple[float, float] = (1.0, 1.0)
    right_links: tuple[float, float] = (1.0, 1.0)
    object_mass: float = 10.0
    gravity: float = 9.81
    elbow_signs: tuple[int, int] = (-1, 1)
    left_arm: TwoLinkArm = field(init=False, repr=False, compare=False)
    right_arm: TwoLinkArm = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_fields(self)

    @classmethod
    def from_mechanism(cls, mechanism) -> "FiveBar":
        """The closed-form five-bar of a Mechanism that is one (the inverse of :meth:`mechanism`).

        Parameters
        ----------
        mechanism : Mechanism

        Returns
        -------
        FiveBar

        Raises
        ------
        ParameterError
            Any other chain than two massless 2-R arms on the x axis pinned to a point object.
        """
        simple = _is_fivebar(mechanism)
        if not simple:
            raise ParameterError(
                f"mechanism {mechanism.name!r}: not the paper's five-bar (two "
                "massless 2-R arms on the x axis, pins on a point object)"
            )
        left, right = mechanism.arms
        return cls(
            right.base[0],
            tuple(k.length for k in left.links),
            tuple(k.length for k in right.links),
            mechanism.object.mass,
            mechanism.gravity,
            (left.elbow, right.elbow),
        )

    def mechanism(self) -> "Mechanism":
        """This five-bar as a general :class:`~closedchain.model.Mechanism` (the paper's preset).

        Returns
        -------
        Mechanism
            Arms ``left`` (base (0, 0), links l1, l2) and ``right`` (base (l0, 0), links l3, l4),
            massless, elbows ``elbow_signs``; a point object of ``object_mass`` held by
            two pins; the reduced plant's coordinates are the left arm's joints (theta1,
            theta2), as in the paper. Joint order theta1..theta4 = left.1, left.2, right.1,
            right.2.
        """
        from .mechanism import Arm, Grasp, Link, Mechanism, PointObject

        arms = (
            Arm(
                "left",
                tuple(Link(length) for length in self.left_links),
                (0.0, 0.0),
                elbow=self.elbow_signs[0],
            ),
            Arm(
                "right",
                tuple(Link(length) for length in self.right_links),
                (self.base_separation, 0.0),
                elbow=self.elbow_signs[1],
            ),
        )
        return Mechanism(
            arms,
            PointObject(self.object_mass),
            (Grasp("left"), Grasp("right")),
            gravity=self.gravity,
            coordinates="left",
            name="five-bar",
        )

    # -------------------------------------------------------------- dynamics
    def H(self, theta_L):
        """Inertia matrix H = m Gamma1^T Gamma1, eq. (1).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2, 2)
            kg m^2.
        """
        gamma1 = self.Gamma1(theta_L)
        return self.object_mass * (gamma1.T @ gamma1)

    def C(self, theta_L, theta_L_dot):
        """Coriolis/centrifugal vector C = m Gamma1^T Gamma1_dot theta_L_dot, eq. (1).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        ndarray, shape (2,)
            N m.
        """
        theta_L_dot = _vec(theta_L_dot, 2, "theta_L_dot")
        return self.object_mass * (
            self.Gamma1(theta_L).T @ (self.Gamma1_dot(theta_L, theta_L_dot) @ theta_L_dot)
        )

    def G(self, theta_L):
        """Gravity vector G = m Gamma1^T (0, g), eq. (1).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2,)
            N m.
        """
        gamma1 = self.Gamma1(theta_L)
        weight = self.object_mass * self.gravity
        return ops_for(gamma1).vector([gamma1[1, 0] * weight, gamma1[1, 1] * weight])

    def A(self, theta_L):
        """A = [H^-1, H^-1 Gamma1^T Gamma2^-T], eq. (4).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2, 4)
            rad/(s^2 N m).
        """
        h_inv = _inv2(self.H(theta_L))
        coupling = h_inv @ (self.Gamma1(theta_L).T @ _inv2(self.Gamma2(theta_L)).T)
        return ops_for(h_inv).hstack([h_inv, coupling])

    def B(self, theta_L, theta_L_dot):
        """B = -H^-1 (C + G), eq. (4).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        ndarray, shape (2,)
            rad/s^2.
        """
        return -(_inv2(self.H(theta_L)) @ (self.C(theta_L, theta_L_dot) + self.G(theta_L)))

    def D(self, theta_L):
        """D = [Gamma1^-T, -Gamma2^-T]: interaction force F_I = D tau, eq. (6).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2, 4)
            1/m.
        """
        left = _inv2(self.Gamma1(theta_L)).T
        right = _inv2(self.Gamma2(theta_L)).T
        return ops_for(left).hstack([left, -right])

    def joint_acceleration(self, theta_L, theta_L_dot, tau: Vector):
        """theta_L_ddot = A tau + B, eq. (4).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.
        tau : array_like, shape (4,)
            (tau1, ..., tau4), the joint torques, N m.

        Returns
        -------
        ndarray, shape (2,)
            rad/s^2.
        """
        tau = _vec(tau, 4, "tau")
        return self.A(theta_L) @ tau + self.B(theta_L, theta_L_dot)

    def arm_forces(self, theta_L, tau: Vector):
        """Forces on the object (F1, F2) from arm statics, eqs. (2)-(3).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        tau : array_like, shape (4,)
            (tau1, ..., tau4), the joint torques, N m.

        Returns
        -------
        force_1 : ndarray, shape (2,)
            F1 = Gamma1^-T tau_L (left arm), N.
        force_2 : ndarray, shape (2,)
            F2 = Gamma2^-T tau_R (right arm), N.
        """
        tau = _vec(tau, 4, "tau")
        force_1 = _inv2(self.Gamma1(theta_L)).T @ tau[0:2]
        force_2 = _inv2(self.Gamma2(theta_L)).T @ tau[2:4]
        return force_1, force_2

    def interaction_force(self, theta_L, tau: Vector):
        """Interaction force F_I = F1 - F2 = D tau, eqs. (5)-(6).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        tau : array_like, shape (4,)
            (tau1, ..., tau4), the joint torques, N m.

        Returns
        -------
        ndarray, shape (2,)
            N.
        """
        return self.D(theta_L) @ _vec(tau, 4, "tau")

    def object_acceleration(self, theta_L, tau: Vector):
        """Object acceleration from Newton's law, eq. (7): m p'' = F1 + F2 - m g e_y.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        tau : array_like, shape (4,)
            (tau1, ..., tau4), the joint torques, N m.

        Returns
        -------
        ndarray, shape (2,)
            p'', m/s^2.
        """
        force_1, force_2 = self.arm_forces(theta_L, tau)
        total = (force_1 + force_2) / self.object_mass
        return ops_for(total).vector([total[0], total[1] - self.gravity])

    def mechanical_energy(self, theta_L, theta_L_dot) -> float:
        """Kinetic plus potential energy of the object (numeric only).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        float
            J.
        """
        p = self.object_position(theta_L)
        v = self.object_velocity(theta_L, theta_L_dot)
        return float(0.5 * self.object_mass * v @ v + self.object_mass * self.gravity * p[1])

    def equilibrium_torques(self, theta_L, interaction_force, *, cond_limit: float = 1e10):
        """Static torques holding the object at rest with a given interaction force.

        Solves [A; D] tau = [-B(theta_L, 0); F_I] (numeric only).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
        interaction_force : array_like, shape (2,)
            F_I, N.
        cond_limit : float
            Largest cond [A; D] accepted.

        Returns
        -------
        ndarray, shape (4,)
            tau, N m.

        Raises
        ------
        SingularConfigurationError
            cond [A; D] over ``cond_limit`` (names a mis-scaled mass where that is the cause).
        """
        theta_L = as_vector(theta_L, 2, "theta_L")
        force = as_vector(interaction_force, 2, "interaction_force")
        phi = np.vstack([self.A(theta_L), self.D(theta_L)])
        cond = np.linalg.cond(phi) if np.all(np.isfinite(phi)) else np.inf
        if not cond < cond_limit:
            note = mass_scale_note(
                lambda m: np.vstack(
                    [(model := dataclasses.replace(self, object_mass=m)).A(theta_L), model.D(theta_L)]
                ),
                self.object_mass,
                cond_limit,
            )
            where = f"configuration theta_L = ({theta_L[0]:.6g}, {theta_L[1]:.6g}) rad"
            raise SingularConfigurationError(
                f"{where}: cond [A; D] = {cond:.3g}, no static torques exist: {note}"
                if note
                else f"{where} is singular (cond [A; D] = {cond:.3g}); no static torques exist"
            )
        rhs = np.concatenate([-self.B(theta_L, np.zeros(2)), force])
        return np.linalg.solve(phi, rhs)
