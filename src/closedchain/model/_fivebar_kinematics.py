"""The five-bar's kinematics (private: :class:`~closedchain.model.fivebar.FiveBar` is the API).

Yun & Kumar (1991), Section II: the object position, the loop closure and the arms'
Jacobians Gamma1, Gamma2 as functions of the left-arm angles theta_L. A base class of
:class:`~closedchain.model.fivebar.FiveBar` (whose fields it reads: ``left_arm``,
``right_arm``), so that the five-bar's module stays small; each method accepts numpy
arrays (shape-checked) or CasADi/sympy symbols (not checked). Units: m, s, rad.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._checks import as_vector
from .._types import Vector
from ._fivebar_parts import _inv2, _vec
from ._ops import is_symbolic, ops_for

if TYPE_CHECKING:
    from .arm import TwoLinkArm


class _FiveBarKinematics:
    """The five-bar's closed-form kinematics; the fields are :class:`FiveBar`'s."""

    # FiveBar's fields, declared for the type checker (not dataclass fields of this mixin)
    left_arm: TwoLinkArm
    right_arm: TwoLinkArm

    def object_position(self, theta_L):
        """Object position p = the left-arm tip.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2,)
            p, m.
        """
        return self.left_arm.forward_kinematics(_vec(theta_L, 2, "theta_L"))

    def right_angles(self, theta_L):
        """Loop closure: the right-arm angles putting the right tip on the left tip.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2,)
            (theta3, theta4), rad.

        Raises
        ------
        UnreachableError
            The left tip is out of the right arm's reach (numeric input).
        """
        return self.right_arm.inverse_kinematics(self.object_position(theta_L))

    def inverse_kinematics(self, point: Vector):
        """Chain inverse kinematics: the joint angles placing the object at a point.

        Parameters
        ----------
        point : array_like, shape (2,)
            Object position, m.

        Returns
        -------
        ndarray, shape (4,)
            (theta1, ..., theta4), rad.

        Raises
        ------
        UnreachableError
            Names the point and the arm's reach.
        """
        if not is_symbolic(point):
            point = as_vector(point, 2, "object position")
            self.right_arm.check_reachable(point, what="object position")
        theta_L = self.left_arm.inverse_kinematics(point)
        theta_R = self.right_arm.inverse_kinematics(point)
        return (
            ops_for(point).vstack([theta_L, theta_R])
            if is_symbolic(point)
            else np.concatenate([theta_L, theta_R])
        )

    def Gamma1(self, theta_L):
        """Left-arm Jacobian Gamma1 (paper Section II).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2, 2)
            m/rad.
        """
        return self.left_arm.jacobian(_vec(theta_L, 2, "theta_L"))

    def Gamma2(self, theta_L):
        """Right-arm Jacobian Gamma2 at the closure of theta_L (paper Section II).

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.

        Returns
        -------
        ndarray, shape (2, 2)
            m/rad.
        """
        return self.right_arm.jacobian(self.right_angles(theta_L))

    def Gamma1_dot(self, theta_L, theta_L_dot):
        """d/dt Gamma1.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        ndarray, shape (2, 2)
            m/(rad s).
        """
        return self.left_arm.jacobian_rate(_vec(theta_L, 2, "theta_L"), _vec(theta_L_dot, 2, "theta_L_dot"))

    def right_rates(self, theta_L, theta_L_dot):
        """Right-arm rates from equal tip velocities Gamma2 w_R = Gamma1 w_L.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        ndarray, shape (2,)
            (theta3_dot, theta4_dot), rad/s.
        """
        theta_L_dot = _vec(theta_L_dot, 2, "theta_L_dot")
        return _inv2(self.Gamma2(theta_L)) @ (self.Gamma1(theta_L) @ theta_L_dot)

    def object_velocity(self, theta_L, theta_L_dot):
        """Object velocity p_dot = Gamma1 theta_L_dot.

        Parameters
        ----------
        theta_L : array_like, shape (2,)
            (theta1, theta2), the left arm's angles, rad.
        theta_L_dot : array_like, shape (2,)
            (theta1_dot, theta2_dot), rad/s.

        Returns
        -------
        ndarray, shape (2,)
            m/s.
        """
        return self.Gamma1(theta_L) @ _vec(theta_L_dot, 2, "theta_L_dot")
