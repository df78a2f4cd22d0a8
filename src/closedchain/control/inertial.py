"""An adaptive estimate of a planar rigid object's mass and inertia (issue 11, part 1).

**The parameters and the regression.** theta = (m, I): the object's mass (kg) and its
rotational inertia about its centre of mass (kg m^2), the centre of mass ``com`` known
(the model's :class:`~closedchain.model.RigidObject` field). The controller's model is its
:class:`~closedchain.model.Mechanism` with ``mass`` and ``inertia`` the CasADi symbols m
and I; the same model functions then give (i) the linearization at theta_hat
(:func:`.lie.io_linearize` on :class:`.outputs.ExtendedSystem`, as for a fixed model) and
(ii) the object's reduced Newton-Euler residual
(:func:`closedchain.model.dynamics.object_residual`)

    rho(x, a, theta) = (M_o(theta) + sum_i G_i Lambda_i G_i^T) a - sum_i G_i (w0_i - Lambda_i d_i)
                       + h_o(theta),

zero at the true acceleration a = x_o''. M_o = [[m 1, m perp(R c)], [., I + m |R c|^2]] and
h_o = m (centripetal + gravity) terms (:func:`.planar.object_terms`), while the arms'
Lambda_i, w0_i, d_i hold no object parameter, so rho is *affine* in theta: rho = rho_0(x, a)
+ Y(x, a) theta, with Y = d rho / d theta by CasADi's AD (exact, the graph is affine) and
rho_0 its value at theta = 0. No equation is written a second time. Unlike y''(theta),
which is rational in theta once the links carry mass (the inverse-mass trick of
:mod:`.adaptive` is exact only for massless links), this "forward" form is linear in
(m, I) for any links. (The first moment m c would enter linearly too, with I taken about
the frame origin; the model keeps ``com`` a number, so it is known here, not estimated.)

**The measured acceleration.** The pose rate x_o' is kinematic (from q, q') and measured
exactly; over one control period h, ``abar = (x_o'_k - x_o'_(k-1)) / h`` is the mean of the
true accelerations at both ends to O(h^2) (trapezoid rule; the torque state is affine over
a period with a held u), and with rho and Y averaged over the two ends at abar,
``Ybar theta = -rho0bar + O(h^2)`` (the cross term (A_k - A_(k-1)) (a_k - a_(k-1)) / 4 is
O(h^2)). A period in which a torque enters its limit is skipped (the clip bends the torque
inside it), as in :mod:`.adaptive`.

**The estimator: recursive least squares** (no forgetting; Goodwin & Sin 1984, Sec. 3.3;
Ljung & Soederstroem 1983). With S = 1 + Ybar P Ybar^T (rows in N and N m, weighted alike),
K = P Ybar^T S^-1: ``theta_hat <- theta_hat + K (b - Ybar theta_hat)``,
``P <- P - K Ybar P``, from P_0 = diag((spread theta_0)^2) (``prior_spread``: the prior's
relative standard deviation, default 1e3, i.e. almost no prior). Parameters not listed in
``parameters`` keep zero rows and columns in P and so keep their value. Least squares and
not the normalized gradient of :mod:`.adaptive`: the two regressor columns differ by orders
of magnitude (m g ~ 20 N against I theta'' ~ 0.02 N m on the box) and a gradient step would
move I at the ratio squared per sample; least squares is invariant to that scaling.

**Convergence (assumptions stated).** (A1) The model is exact except for theta (r_k = 0 but
for the O(h^2) of the trapezoid rule). (A2) Persistent excitation: lambda_min(sum_k Ybar_k^T
Ybar_k) grows without bound. Then P_k^-1 = P_0^-1 + sum_j Ybar_j^T Ybar_j, and the error
e_k = theta_hat_k - theta obeys e_k = (1 - K_k Ybar_k) e_(k-1) = P_k P_(k-1)^-1 e_(k-1), so

    e_k = P_k P_0^-1 e_0,   |e_k| <= |P_0^-1 e_0| / lambda_min(P_k^-1) -> 0,

and V_k = e_k^T P_k^-1 e_k is non-increasing (V_k - V_(k-1) = -|Ybar e|^2 / S <= 0): a
Lyapunov function. With r_k = O(h^2) the estimate converges to within
|P_k sum_j Ybar_j^T r_j| of theta. **Excitation:** with the frame at the centre of mass
(c = 0) Y decouples: the mass column is the force rows' (x_o'' + g e_y), excited by
gravity at every sample, and the inertia column is (0, 0, phi''), excited only by the
object's *angular acceleration*: I is learned while the object turns faster or slower
(a start transient, a rotation profile), and keeps its value while phi'' = 0. The
controller uses the estimate clipped to the projection box [low, high] per parameter,
which, the true value lying in the box (A3), never moves it farther from the truth; the
estimator's own recursion is left unclipped, so the identity above holds as stated. Once
the estimate is exact, the controller is the exact linearization; while it converges, the
error system is the designed one driven by a bias that vanishes with e_k.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..model._numeric import FastFunction
from ..model.closure import pose_from_joints, pose_rates_from_joints
from ..model.dynamics import object_residual
from .lie import io_linearize
from .outputs import ExtendedSystem

__all__ = ["INERTIAL_PARAMETERS", "InertialRegression", "rls_step"]

#: The estimated parameters, in theta's order: mass (kg), inertia about the centre of mass
#: (kg m^2).
INERTIAL_PARAMETERS = ("mass", "inertia")


@dataclass(frozen=True)
class InertialRegression:
    """The controller's model with theta = (m, I) as CasADi symbols (see the module
    docstring). ``linearize(x, theta) -> (Phi (n_q, n_q), drift (n_q,), z)`` at the state x
    (3 n_q,); ``regression(x, a) -> (pose rate (3,), rho_0 (3,), Y (3, 2))`` with a the
    object's pose acceleration (3,), m/s^2 and rad/s^2. ``system``: the controller's
    ExtendedSystem on a rigid object (its mass and inertia are replaced by the symbols)."""

    system: ExtendedSystem
    _linearize: FastFunction = field(init=False, repr=False, compare=False)
    _regression: FastFunction = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        mech = self.system.mechanism
        theta = ca.SX.sym("theta", 2)
        model = dataclasses.replace(mech, object=dataclasses.replace(
            mech.object, mass=theta[0], inertia=theta[1]))
        symbolic = ExtendedSystem(model, self.system.motion, self.system.internal_forces)
        x = ca.SX.sym("x", symbolic.layout.size)
        derived = io_linearize(*symbolic.dynamics(x), x)
        linearize = ca.Function("inertial_linearization", [x, theta],
                                [derived.Phi, derived.drift, derived.normal_coordinates],
                                ["x", "theta"], ["Phi", "drift", "z"], {"cse": True})
        layout = symbolic.layout
        q, q_dot, tau = x[layout.q], x[layout.q_dot], x[layout.tau]
        a = ca.SX.sym("a", model.object.pose_size)
        rate = ca.vertcat(*pose_rates_from_joints(model, q, q_dot, pose_from_joints(model, q)))
        residual = object_residual(model, q, q_dot, tau, a)
        regressor = ca.jacobian(residual, theta)
        at_zero = ca.substitute(residual, theta, ca.SX.zeros(2))
        regression = ca.Function("inertial_regression", [x, a], [rate, at_zero, regressor],
                                 ["x", "a"], ["rate", "rho0", "Y"], {"cse": True})
        object.__setattr__(self, "_linearize", FastFunction(linearize))
        object.__setattr__(self, "_regression", FastFunction(regression))

    def linearize(self, x, theta):
        phi, drift, z = self._linearize(x, theta)
        return np.atleast_2d(phi), np.atleast_1d(drift), np.atleast_1d(z)

    def regression(self, x, a):
        rate, rho0, regressor = self._regression(x, a)
        return np.atleast_1d(rate), np.atleast_1d(rho0), np.atleast_2d(regressor)


def rls_step(theta, covariance, regressor, target) -> tuple[np.ndarray, np.ndarray]:
    """One recursive-least-squares step (module docstring): ``(theta (p,), P (p, p))``
    updated by the rows ``regressor`` (r, p) theta = ``target`` (r,), unit weights."""
    theta = np.asarray(theta, float)
    covariance = np.asarray(covariance, float)
    regressor = np.atleast_2d(np.asarray(regressor, float))
    spread = covariance @ regressor.T
    gain = np.linalg.solve(np.eye(len(regressor)) + regressor @ spread, spread.T).T
    theta = theta + gain @ (np.asarray(target, float) - regressor @ theta)
    covariance = covariance - gain @ regressor @ covariance
    return theta, 0.5 * (covariance + covariance.T)
