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
(m, I) for any links; the centre of mass ``com`` is known in this form.

**The first moment** (``first_moment=True``): theta = pi = (m, m c_x, m c_y, I_o), the
mass, the first moment h = m c (kg m, object frame) and the inertia about the object
frame's ORIGIN, I_o = I_c + m |c|^2 (parallel axes). The rigid body's Newton-Euler
equations are linear in these (Atkeson, An & Hollerbach 1986, "Estimation of inertial
parameters of manipulator loads and links", IJRR 5(3): the load's equations in m, m c and
the inertia about the sensor frame; Khalil & Dombre 2002, Ch. 9, the standard inertial
parameters about the link frame), not in (m, c, I_c): M_o's
angular entry is I_c + m |R c|^2 = I_c + |h|^2 / m. The controller's model is the
Mechanism whose object has mass pi_0, com h / m and inertia I_o - |h|^2 / m (symbols; the
model's RigidObject accepts them), so rho(pi) is the model's own residual; it is
mathematically affine in pi, but its graph is rational, so Y = d rho / d pi is evaluated at
the controller's nominal pi_ref and rho_0 = rho(pi_ref) - Y pi_ref. Linearity is checked, not
assumed: Y from other pi_ref is the same, and rho_0 + Y pi equals the numeric residual of
an object with any (m, c, I_c) (tests). pi from an object is read off the model's own
M_o at angle 0 (:func:`barycentric`), its inverse is :func:`physical`.
In world components u = R h the rows read (a: the origin's acceleration, g e_y added):
force ``m a - phi'' perp(u) - phi'^2 u``, moment ``u x a + I_o phi''``, so gravity excites
u_x through the moment at every sample, u_y only through a_x, phi'' and phi'^2: the two
body components of h separate as the object turns (R changes), I_o with phi''.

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

from ..errors import ParameterError
from ..model._numeric import FastFunction
from ..model._ops import NUMPY, is_symbolic, ops_for
from ..model.mechanism import RigidObject
from ..model.planar import object_terms
from ._inertial_graphs import inertial_functions
from .outputs import ExtendedSystem

__all__ = [
    "ADAPTED_PARAMETERS",
    "FIRST_MOMENT_PARAMETERS",
    "INERTIAL_PARAMETERS",
    "InertialRegression",
    "barycentric",
    "estimate_in_use",
    "physical",
    "rigid_object",
    "rls_step",
]

#: The estimated parameters, in theta's order: mass (kg), inertia about the centre of mass
#: (kg m^2).
INERTIAL_PARAMETERS = ("mass", "inertia")
#: With the first moment, pi's order: mass (kg), first moment m c_x, m c_y (kg m, object
#: frame), inertia about the object frame's origin (kg m^2).
FIRST_MOMENT_PARAMETERS = ("mass", "first_moment_x", "first_moment_y", "inertia_origin")
#: The names an estimator's ``parameters`` may list (``first_moment``: both entries of h).
ADAPTED_PARAMETERS = ("mass", "first_moment", "inertia")


def barycentric(obj: RigidObject) -> np.ndarray:
    """pi of a rigid object, read off the model's pose-space inertia M_o at angle 0
    (:func:`.planar.object_terms`):
    ``M_o[0][0] = m``, ``M_o[:2][2] = m perp(c)``, ``M_o[2][2] = I_c + m |c|^2 = I_o``.

    Parameters
    ----------
    obj : RigidObject
        Of numbers, or of CasADi entries (the compiled step's).

    Returns
    -------
    ndarray, shape (4,)
        pi = (m kg, m c_x, m c_y kg m, I_o kg m^2); a (4, 1) casadi.SX for CasADi entries.
    """
    inertia = object_terms(obj, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0)[0]
    entries = [inertia[0][0], inertia[1][2], -inertia[0][2], inertia[2][2]]
    if any(is_symbolic(entry) for entry in entries):
        return ca.vertcat(*entries)
    return np.array(entries, float)


def physical(pi) -> tuple:
    """The physical parameters of pi = (m, m c_x, m c_y, I_o): com h / m and inertia about
    it I_o - |h|^2 / m, the inverse of :func:`barycentric`.

    Parameters
    ----------
    pi : array_like, shape (4,)
        (m kg, m c_x, m c_y kg m, I_o kg m^2): numbers or CasADi entries.

    Returns
    -------
    mass : float
        m, kg.
    com : tuple of float, shape (2,)
        (c_x, c_y), m, object frame.
    inertia : float
        I_c, kg m^2, about the centre of mass (CasADi entries give expressions).
    """
    mass, first_x, first_y, origin = (pi[k] for k in range(4))
    return (mass, (first_x / mass, first_y / mass), origin - (first_x * first_x + first_y * first_y) / mass)


def rigid_object(obj: RigidObject, pi) -> RigidObject:
    """``obj`` with the mass, com and inertia of pi (:func:`physical`).

    Parameters
    ----------
    obj : RigidObject
    pi : array_like, shape (4,)
        (m kg, m c_x, m c_y kg m, I_o kg m^2); CasADi entries: the object carries the
        expressions.

    Returns
    -------
    RigidObject
    """
    mass, com, inertia = physical(pi)
    return dataclasses.replace(obj, mass=mass, com=com, inertia=inertia)


def estimate_in_use(theta, ranges, com_radius: float | None = None) -> tuple:
    """The (m, I_c, com) the controller uses from the raw estimate theta: m and I_c
    clipped to ``ranges``, and with pi the com h / m (m clipped) clipped to the disc of
    radius ``com_radius`` about the object frame's origin. Each clip is onto a convex set
    of the physical (m, c, I_c) that holds the truth (A3): an estimate inside is used
    unchanged.

    Parameters
    ----------
    theta : array_like, shape (p,)
        p = 2: (m kg, I_c kg m^2); p = 4: pi = (m kg, m c_x, m c_y kg m, I_o kg m^2).
        Numbers, or a CasADi SX column (the compiled step's: the same clips as fmin/fmax
        and if_else, SX entries back).
    ranges : array_like, shape (2, 3)
        Rows mass (kg), inertia (kg m^2); columns start, low, high.
    com_radius : float or None
        m (None: the com is not clipped).

    Returns
    -------
    mass : float
        m in use, kg.
    inertia : float
        I_c in use, kg m^2.
    com : tuple of float, shape (2,), or None
        The com in use (c_x, c_y), m, object frame; None for p = 2.
    """
    symbolic = is_symbolic(theta)
    theta = theta if symbolic else np.asarray(theta, float)

    def clip(value, row):
        low, high = ranges[row][1], ranges[row][2]
        return ca.fmin(ca.fmax(value, low), high) if symbolic else float(np.clip(value, low, high))

    mass = clip(theta[0], 0)
    if theta.shape[0] == 2:
        return mass, clip(theta[1], 1), None
    com_x, com_y = physical((mass, theta[1], theta[2], theta[3]))[1]
    if com_radius is not None:
        if symbolic:
            distance = ca.sqrt(com_x * com_x + com_y * com_y)
            scale = ca.if_else(distance > com_radius, com_radius / distance, 1.0)
        else:
            distance = float(np.hypot(com_x, com_y))
            scale = com_radius / distance if distance > com_radius else 1.0
        com_x, com_y = com_x * scale, com_y * scale
    inertia = physical((mass, mass * com_x, mass * com_y, theta[3]))[2]
    com = (com_x, com_y) if symbolic else (float(com_x), float(com_y))
    return mass, clip(inertia, 1), com


@dataclass(frozen=True)
class InertialRegression:
    """The controller's model with theta = (m, I) as CasADi symbols (see the module
    docstring; frozen). ``linearize(x, theta) -> (Phi (n_q, n_q), drift (n_q,), z)`` at the
    state x (3 n_q,); ``regression(x, a) -> (pose rate (3,), rho_0 (3,), Y (3, p))`` with a
    the object's pose acceleration (3,), m/s^2 and rad/s^2.

    Attributes
    ----------
    system : ExtendedSystem
        The controller's, on a rigid object (its mass and inertia are replaced by the
        symbols; its motion and internal-force definitions are kept).
    first_moment : bool
        Keyword: theta = pi of :data:`FIRST_MOMENT_PARAMETERS` (p = 4), else (m, I_c) of
        :data:`INERTIAL_PARAMETERS` (p = 2).

    Raises
    ------
    ParameterError
        The system's object is a point mass (no first moment or inertia to estimate).
    """

    system: ExtendedSystem
    first_moment: bool = field(default=False, kw_only=True)
    _linearize: FastFunction = field(init=False, repr=False, compare=False)
    _regression: FastFunction = field(init=False, repr=False, compare=False)

    @property
    def names(self) -> tuple[str, ...]:
        """theta's entries: :data:`FIRST_MOMENT_PARAMETERS` or :data:`INERTIAL_PARAMETERS`."""
        return FIRST_MOMENT_PARAMETERS if self.first_moment else INERTIAL_PARAMETERS

    def __post_init__(self):
        mech = self.system.mechanism
        obj = mech.object
        if not isinstance(obj, RigidObject):
            raise ParameterError(
                f"system.mechanism.object = {obj!r}: expected a RigidObject (a point mass has no "
                "first moment or inertia to estimate)"
            )
        linearize, regression = inertial_functions(self.system, len(self.names), self.first_moment)
        object.__setattr__(self, "_linearize", FastFunction(linearize))
        object.__setattr__(self, "_regression", FastFunction(regression))

    def linearize(self, x, theta):
        """The linearization at the state x with the object's parameters theta.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        theta : array_like, shape (p,)
            (m kg, I_c kg m^2), or pi (:data:`FIRST_MOMENT_PARAMETERS`).

        Returns
        -------
        Phi : ndarray, shape (n_q, n_q)
            The decoupling matrix.
        drift : ndarray, shape (n_q,)
            b.
        z : ndarray, shape (n_z,)
            The normal coordinates (n_z = 3 n_third + n_int).
        """
        phi, drift, z = self._linearize(x, theta)
        return np.atleast_2d(phi), np.atleast_1d(drift), np.atleast_1d(z)

    def regression(self, x, a):
        """The object's Newton-Euler residual as rho_0 + Y theta (module docstring).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        a : array_like, shape (pose_size,)
            The object's pose acceleration: m/s^2, rad/s^2.

        Returns
        -------
        rate : ndarray, shape (pose_size,)
            The object's pose rate from (q, q_dot): m/s, rad/s.
        rho0 : ndarray, shape (pose_size,)
            The residual at theta = 0 (first moment: rho(pi_ref) - Y pi_ref): N, N m.
        Y : ndarray, shape (pose_size, p)
            d rho / d theta: the force rows per kg (m/s^2) and so on, per entry of theta.
        """
        rate, rho0, regressor = self._regression(x, a)
        return np.atleast_1d(rate), np.atleast_1d(rho0), np.atleast_2d(regressor)

    @property
    def functions(self) -> tuple[ca.Function, ca.Function]:
        """(linearize, regression) as CasADi SX functions (the compiled step calls them
        with symbols)."""
        return self._linearize.function, self._regression.function


def rls_step(theta, covariance, regressor, target) -> tuple[np.ndarray, np.ndarray]:
    """One recursive-least-squares step (module docstring): (theta, P) updated by the rows
    ``regressor`` theta = ``target``, unit weights. numpy arrays, or CasADi SX (theta and
    target columns): the compiled step's same step on symbols (the solve by the back-end's
    own, :mod:`closedchain.model._ops`).

    Parameters
    ----------
    theta : array_like, shape (p,)
        The estimate (the units of :data:`INERTIAL_PARAMETERS` or
        :data:`FIRST_MOMENT_PARAMETERS`).
    covariance : array_like, shape (p, p)
        P, in theta's units squared.
    regressor : array_like, shape (r, p)
        Ybar: N or N m per unit of each entry of theta.
    target : array_like, shape (r,)
        -rho0bar: N, N m.

    Returns
    -------
    theta : ndarray, shape (p,)
        The updated estimate (SX: a column).
    covariance : ndarray, shape (p, p)
        The updated P, symmetrized.
    """
    ops = ops_for(theta, covariance, regressor, target)
    if ops is NUMPY:
        theta, covariance = np.asarray(theta, float), np.asarray(covariance, float)
        regressor = np.atleast_2d(np.asarray(regressor, float))
        target = np.asarray(target, float)
    rows = regressor.shape[0]
    spread = covariance @ regressor.T
    identity = ops.matrix([[float(i == j) for j in range(rows)] for i in range(rows)])
    gain = ops.solve(identity + regressor @ spread, spread.T).T
    theta = theta + gain @ (target - regressor @ theta)
    covariance = covariance - gain @ regressor @ covariance
    return theta, 0.5 * (covariance + covariance.T)
