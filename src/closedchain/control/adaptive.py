"""An adaptive estimate of the object's mass (issue 11, part 1).

**The parametrized model.** The controller's model is a :class:`~closedchain.model.Mechanism`
whose object mass is the CasADi symbol ``m = 1 / phi`` (``phi``: the inverse mass, 1/kg).
The same derivation as the fixed-mass controller (:func:`.lie.io_linearize` on
:class:`.outputs.ExtendedSystem`, i.e. the model's own constrained dynamics called with
symbols) gives Phi(x, phi), the drift b(x, phi), the normal coordinates z(x, phi) and, by
CasADi's AD, their derivative dz/dphi: no equation is written a second time.

**The estimator** (normalized gradient, "NLMS", on the measured acceleration). For every
motion output y the rate y' = z_1(x) is kinematic (mass-free) and is measured exactly; its
acceleration predicted by the model is yhat''(x, phi) = z_2(x, phi). Over one control
period h the measured mean acceleration (y'_k - y'_(k-1)) / h equals the mean of the true
y'' at the two ends to O(h^2) (trapezoid rule). With the regressor W = dz_2/dphi (n_y x 1),
averaged over the two ends, the prediction error is

    eps_k = (y'_k - y'_(k-1)) / h - (yhat''_k + yhat''_(k-1)) / 2 = Wbar_k (phi - phi_hat) + r_k,

and the update is ``phi_hat <- phi_hat + gain * Wbar^T eps / (mu + |Wbar|^2)``, projected
onto ``[1 / mass_max, 1 / mass_min]``. The trapezoid rule needs the torque state affine over
the period (a held u). It is, except in a period where a torque reaches its limit (the
clip bends it inside the period; a torque held at its limit, or leaving it, stays
affine): such a period is skipped, and the estimate held over it.

**Convergence (assumptions stated).** (A1) The links are massless (the paper's model) and
the object is a point mass or a rigid body of known inertia and centre of mass: then the
object's acceleration is ``(sum of grasp forces) / m - g`` with grasp forces that do not
depend on m (``w_i = J_i^-T tau_i``), so every y'' is *affine* in phi and W is exact: the
regression is linear, ``r_k = O(h^2)``. (A2) Persistent excitation: the regressor is
``W = d y''/d phi`` = the grasp forces mapped to the outputs, which carry the object's
weight, so |W| >= c > 0 at every sample whenever gravity acts (the paper's line and circle
both; on a free-floating horizontal chain excitation would need acceleration). (A3) The
true mass lies within the projection bounds. Then, with ``V_k = (phi - phi_hat_k)^2``,
the update gives ``V_(k+1) = (1 - gain |Wbar|^2 / (mu + |Wbar|^2))^2 V_k`` for r = 0, a
contraction for 0 < gain < 2 (the classical projection algorithm, Goodwin & Sin 1984,
Sec. 3.3; projection onto a convex set containing phi only shortens the step), so the
estimate converges geometrically, at a rate independent of the tracking loop; with r_k =
O(h^2) it converges to a ball of radius O(h^2 / c). Once phi_hat = phi the controller is
the exact linearization and the error follows the designed linear system; while it
converges, the error system is the designed one driven by a bias proportional to
phi - phi_hat, which decays geometrically, so the tracking error converges too (a stable
linear system driven by a vanishing input). Without (A1) (links with mass) y'' is a
rational function of phi, W is its derivative at phi_hat, and the argument holds locally
(the fixed point phi_hat = phi is the only one where eps = 0 under (A2)).

With integral action (:mod:`.integral`) as well, both run together. A rigid object's
mass *and* inertia (``parameters = ("mass", "inertia")``), and its first moment m c
(``"first_moment"``), are estimated by the least-squares law of :mod:`.inertial`, on the
object's Newton-Euler residual, which is linear in them for any links.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import is_real
from ..errors import ParameterError
from ..model._numeric import FastFunction
from .lie import io_linearize
from .outputs import ExtendedSystem

__all__ = ["MassAdaptation", "ParametricLinearization", "nlms_step"]

#: Regularization mu of the normalized gradient (units of |W|^2); only matters when the
#: regressor nearly vanishes.
NLMS_MU = 1e-9


def _positive(value, name, unit):
    if isinstance(value, bool) or not is_real(value) or not np.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} = {value!r}: expected a positive number ({unit})")
    return float(value)


@dataclass(frozen=True)
class MassAdaptation:
    """Options of the mass estimator (frozen).

    Attributes
    ----------
    gain : float
        Step of the normalized gradient, in (0, 2) (1 corrects the whole prediction error
        at once; smaller is smoother), -.
    initial_mass : float or None
        kg, the estimate at t = 0 (None: the controller's nominal mass).
    mass_bounds : tuple of float or None
        (min, max) kg of the projection (None: 0.01 and 100 times the initial mass).
    parameters : tuple of str
        The estimated parameters, ("mass",) (this module's law) or, on a rigid object, any
        of :data:`.inertial.ADAPTED_PARAMETERS` with "inertia" (the least-squares law of
        :mod:`.inertial`; ``gain`` unused; "first_moment": m c as well, and then I about
        the frame origin, so it needs "inertia").
    initial_inertia : float or None
        kg m^2 (about the centre of mass), as for the mass.
    inertia_bounds : tuple of float or None
        (min, max) kg m^2, as for the mass.
    prior_spread : float
        The inertial law's prior relative standard deviation (-).
    com_radius : float or None
        m, the centre of mass the controller uses is clipped to this distance from the
        object frame's origin (None: the farthest grasp point's, or the nominal radius of
        gyration sqrt(I / m) if larger).

    Raises
    ------
    ParameterError
        A gain outside (0, 2), a mass, inertia, spread or radius that is not positive,
        bounds that are not [min, max] with min < max, or parameters that are not distinct
        names of :data:`.inertial.ADAPTED_PARAMETERS` ("first_moment" without "inertia").
    """

    gain: float = 0.5
    initial_mass: float | None = None
    mass_bounds: tuple | None = None
    parameters: tuple = ("mass",)
    initial_inertia: float | None = None
    inertia_bounds: tuple | None = None
    prior_spread: float = 1e3
    com_radius: float | None = None

    def __post_init__(self):
        _check_parameters(self)
        gain = _positive(self.gain, "gain", "-")
        if not gain < 2.0:
            raise ParameterError(
                f"gain = {self.gain!r}: expected a number in (0, 2) (the "
                "normalized gradient diverges from 2 on)"
            )
        object.__setattr__(self, "gain", gain)
        if self.initial_mass is not None:
            object.__setattr__(self, "initial_mass", _positive(self.initial_mass, "initial_mass", "kg"))
        if self.mass_bounds is not None:
            object.__setattr__(self, "mass_bounds", _bounds(self.mass_bounds, "mass_bounds", "kg"))

    @property
    def inertial(self) -> bool:
        """Whether the inertia is estimated (the law of :mod:`.inertial`)."""
        return "inertia" in self.parameters

    @property
    def first_moment(self) -> bool:
        """Whether the first moment m c is estimated too (the law of :mod:`.inertial` on pi)."""
        return "first_moment" in self.parameters

    def start_and_bounds(self, nominal: float, which: str = "mass") -> tuple[float, float, float]:
        """The start and projection bounds of one estimated parameter.

        Parameters
        ----------
        nominal : float
            The controller's nominal value (kg or kg m^2): the start when no initial value
            is given.
        which : str
            "mass" (kg) or "inertia" (kg m^2).

        Returns
        -------
        initial, low, high : float
            The initial value, min and max (kg or kg m^2).

        Raises
        ------
        ParameterError
            The initial value lies outside the bounds.
        """
        initial, bounds = (
            (self.initial_mass, self.mass_bounds)
            if which == "mass"
            else (self.initial_inertia, self.inertia_bounds)
        )
        start = initial if initial is not None else float(nominal)
        low, high = bounds if bounds is not None else (0.01 * start, 100.0 * start)
        if not low <= start <= high:
            raise ParameterError(
                f"initial_{which} = {start!r}: expected within {which}_bounds "
                f"[{low:g}, {high:g}] {'kg' if which == 'mass' else 'kg m^2'}"
            )
        return start, low, high


def _bounds(value, name, unit):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ParameterError(f"{name} = {value!r}: expected [min, max] ({unit})")
    low, high = (_positive(b, name, unit) for b in value)
    if not low < high:
        raise ParameterError(f"{name} = {list(value)!r}: expected min < max ({unit})")
    return low, high


def _check_parameters(options: MassAdaptation) -> None:
    """The inertial law's options of :class:`MassAdaptation`, checked and normalized."""
    from .inertial import ADAPTED_PARAMETERS

    names = options.parameters
    shown = list(names) if isinstance(names, tuple) else names
    if (
        isinstance(names, (str, bytes))
        or not hasattr(names, "__len__")
        or not names
        or any(n not in ADAPTED_PARAMETERS for n in names)
        or len(set(names)) != len(names)
    ):
        raise ParameterError(
            f"parameters = {shown!r}: expected distinct names among "
            f"{', '.join(map(repr, ADAPTED_PARAMETERS))}"
        )
    if "first_moment" in names and "inertia" not in names:
        raise ParameterError(
            f"parameters = {shown!r}: expected 'inertia' with 'first_moment' "
            "(the inertia about the frame origin moves with the centre of mass)"
        )
    object.__setattr__(options, "parameters", tuple(names))
    if options.com_radius is not None:
        object.__setattr__(options, "com_radius", _positive(options.com_radius, "com_radius", "m"))
    if options.initial_inertia is not None:
        object.__setattr__(
            options, "initial_inertia", _positive(options.initial_inertia, "initial_inertia", "kg m^2")
        )
    if options.inertia_bounds is not None:
        object.__setattr__(
            options, "inertia_bounds", _bounds(options.inertia_bounds, "inertia_bounds", "kg m^2")
        )
    object.__setattr__(options, "prior_spread", _positive(options.prior_spread, "prior_spread", "-"))


@dataclass(frozen=True)
class ParametricLinearization:
    """The controller's linearization with the object's inverse mass phi (1/kg) as a
    parameter (frozen): ``evaluate(x, phi) -> (Phi (n_q, n_q), drift (n_q,), z, dz/dphi)``
    at the state x (3 n_q,).

    Attributes
    ----------
    system : ExtendedSystem
        The controller's (its mechanism's mass is replaced by the symbol 1/phi; its motion
        and internal-force definitions are kept).
    """

    system: ExtendedSystem
    _evaluate: FastFunction = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        mech = self.system.mechanism
        phi = ca.SX.sym("phi")
        # (the mass field is typed as a number; the model accepts a CasADi symbol, the objects' doc)
        body = dataclasses.replace(mech.object, mass=1.0 / phi)  # type: ignore[arg-type]
        model = dataclasses.replace(mech, object=body)
        symbolic = ExtendedSystem(model, self.system.motion, self.system.internal_forces)
        x = ca.SX.sym("x", symbolic.layout.size)
        derived = io_linearize(*symbolic.dynamics(x), x)
        z = derived.normal_coordinates
        function = ca.Function(
            "parametric_linearization",
            [x, phi],
            [derived.Phi, derived.drift, z, ca.jacobian(z, phi)],
            ["x", "phi"],
            ["Phi", "drift", "z", "dz_dphi"],
            {"cse": True},
        )
        object.__setattr__(self, "_evaluate", FastFunction(function))

    @property
    def function(self) -> ca.Function:
        """``(x, phi) -> (Phi, drift, z, dz/dphi)`` as a CasADi SX function (the compiled
        step's estimator calls it with symbols)."""
        return self._evaluate.function

    def evaluate(self, x, phi: float):
        """The linearization and dz/dphi at the state x and inverse mass phi.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        phi : float
            The inverse mass, 1/kg.

        Returns
        -------
        Phi : ndarray, shape (n_q, n_q)
            The decoupling matrix.
        drift : ndarray, shape (n_q,)
            b.
        z : ndarray, shape (n_z,)
            The normal coordinates (n_z = 3 n_third + n_int).
        dz_dphi : ndarray, shape (n_z,)
            dz/dphi, z's units times kg.
        """
        phi_, drift, z, dz = self._evaluate(x, phi)
        return (np.atleast_2d(phi_), np.atleast_1d(drift), np.atleast_1d(z), np.atleast_1d(np.ravel(dz)))


def nlms_step(
    phi_hat: float, measured, predicted, regressor, gain: float, bounds: tuple[float, float]
) -> float:
    """One projected normalized-gradient step (see the module docstring): ``phi_hat``
    moved by ``gain W^T (measured - predicted) / (mu + |W|^2)`` and clipped to ``bounds``.

    Parameters
    ----------
    phi_hat : float or casadi.SX
        The inverse-mass estimate, 1/kg (symbolic: the compiled step's).
    measured, predicted : array_like, shape (n_y,)
        The measured mean and the predicted accelerations of the motion outputs, m/s^2 or
        rad/s^2 (or CasADi columns, with a symbolic ``phi_hat``).
    regressor : array_like, shape (n_y,)
        W = dy''/dphi, m kg/s^2 or rad kg/s^2.
    gain : float
        In (0, 2), -.
    bounds : tuple of float
        (low, high), 1/kg.

    Returns
    -------
    float
        The new estimate, 1/kg (casadi.SX with a symbolic ``phi_hat``).
    """
    if isinstance(phi_hat, (ca.SX, ca.MX)):  # the compiled step: the same step
        error = measured - predicted
        step = gain * ca.dot(regressor, error) / (NLMS_MU + ca.dot(regressor, regressor))
        return ca.fmin(ca.fmax(phi_hat + step, bounds[0]), bounds[1])
    regressor = np.asarray(regressor, float)
    error = np.asarray(measured, float) - np.asarray(predicted, float)
    step = gain * float(regressor @ error) / (NLMS_MU + float(regressor @ regressor))
    return float(np.clip(phi_hat + step, bounds[0], bounds[1]))
