"""Dynamic extension and input-output linearizing feedback of the five-bar.

Yun & Kumar (1991), Section III. The torques become states and their rates the
inputs (dynamic extension, eq. (8)-(9)):

    x = [theta1, theta2, theta1_dot, theta2_dot, tau1, tau2, tau3, tau4]   (8,)
    u = tau_dot                                                              (4,)
    x_dot = f(x) + g u,  f = [x2; A(x1) x3 + B(x1, x2); 0],  g = [0; 0; I4]
    y = h(x) = [theta1, theta2, F_Ix, F_Iy] = [x1; D(x1) x3]          eq. (10)

The Lie derivatives are *derived* by :func:`closedchain.control.lie.io_linearize`
from the model's own A, B, D (through CasADi), never typed in. The feedback
``u = alpha(x) + beta(x) v`` (eq. (14)) with ``Phi alpha = -b`` (eq. (15)) and
``Phi beta = I`` (eq. (16)) makes ``theta''' = v[0:2]`` and ``F_I' = v[2:4]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import as_vector
from ..model import FiveBar
from .lie import IOLinearization, io_linearize

__all__ = ["LinearizingFeedback", "extended_dynamics"]

STATE_SIZE = 8
INPUT_SIZE = 4


def extended_dynamics(model: FiveBar, x: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Symbolic f (8, 1), g (8, 4) and h (4, 1) of the dynamically extended system, eqs. (8)-(10)."""
    theta, theta_dot, tau = x[0:2], x[2:4], x[4:8]
    f = ca.vertcat(theta_dot, model.joint_acceleration(theta, theta_dot, tau), ca.SX(4, 1))
    g = ca.vertcat(ca.SX(4, 4), ca.SX.eye(4))
    h = ca.vertcat(theta, model.interaction_force(theta, tau))
    return f, g, h


@dataclass(frozen=True)
class LinearizingFeedback:
    """Decoupling matrix and linearizing feedback of ``model`` (the controller's nominal model).

    Call :meth:`Phi`, :meth:`alpha`, :meth:`beta`, :meth:`drift` and
    :meth:`normal_coordinates` with a numeric state ``x`` (8,) as in the
    module docstring (rad, rad/s, N m). :meth:`control` evaluates eq. (14)
    without forming the inverse explicitly.
    """

    model: FiveBar
    symbolic: IOLinearization = field(init=False, repr=False, compare=False)
    _evaluate: ca.Function = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        x = ca.SX.sym("x", STATE_SIZE)
        f, g, h = extended_dynamics(self.model, x)
        derived = io_linearize(f, g, h, x)
        evaluate = ca.Function(
            "linearization", [x], [derived.Phi, derived.drift, derived.normal_coordinates],
            ["x"], ["Phi", "drift", "z"],
        )
        object.__setattr__(self, "symbolic", derived)
        object.__setattr__(self, "_evaluate", evaluate)

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """Relative degrees of (theta1, theta2, F_Ix, F_Iy): (3, 3, 1, 1), eq. (11)."""
        return self.symbolic.relative_degrees

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Phi (4, 4), drift b (4,), z = T(x) (8,)) at the state ``x`` (8,) in one call."""
        x = as_vector(x, STATE_SIZE, "x")
        phi, drift, z = self._evaluate(x)
        return np.asarray(phi), np.asarray(drift).ravel(), np.asarray(z).ravel()

    def Phi(self, x) -> np.ndarray:
        """Decoupling matrix Phi = [A; D] (4, 4), eq. (13)."""
        return self.evaluate(x)[0]

    def drift(self, x) -> np.ndarray:
        """b = [L_f^3 h1; L_f^3 h2; L_f h3; L_f h4] (4,), the right side of eq. (15) (sign flipped)."""
        return self.evaluate(x)[1]

    def normal_coordinates(self, x) -> np.ndarray:
        """z = T(x) (8,), eq. (17): [theta1, theta1', theta1'', theta2, theta2', theta2'', F_Ix, F_Iy]."""
        return self.evaluate(x)[2]

    def alpha(self, x) -> np.ndarray:
        """alpha(x) (4,), N m/s: Phi alpha = -b, eq. (15)."""
        phi, drift, _ = self.evaluate(x)
        return -np.linalg.solve(phi, drift)

    def beta(self, x) -> np.ndarray:
        """beta(x) (4, 4): Phi beta = I, eq. (16)."""
        return np.linalg.inv(self.Phi(x))

    def control(self, x, v) -> np.ndarray:
        """u = alpha(x) + beta(x) v = Phi^-1 (v - b) (4,) N m/s, eq. (14), for v (4,)."""
        phi, drift, _ = self.evaluate(x)
        return np.linalg.solve(phi, as_vector(v, INPUT_SIZE, "v") - drift)
