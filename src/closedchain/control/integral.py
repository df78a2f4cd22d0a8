"""Integral action on the motion (pose) channels, with anti-windup (issue 11, part 1).

The paper's outer loop (:mod:`.outer_loop`) closes each motion channel, a triple integrator
after the linearizing feedback, with ``v = y_d''' + k2 e'' + k1 e' + k0 e``. Under a wrong
load mass the controller's estimate of the acceleration (the normal coordinate y'') is
biased, and that loop leaves a steady offset ``e = k2 / k0 * bias``. Integral action adds a
state per motion channel,

    xi' = e  (e = y_d - y),      v = y_d''' + k3 e'' + k2 e' + k1 e + k0 xi,

so each motion channel becomes the fourth-order error system
``xi'''' + k3 xi''' + k2 xi'' + k1 xi' + k0 xi = 0`` whose poles are placed by
python-control (``control.place`` on the quadruple integrator, Ackermann's formula where
place refuses). A constant bias is then rejected; a bias varying at frequency w leaves
about ``k3 w / k0`` of it.

**The pole rule:** the paper's three poles are kept and one real pole is added,
``integral_pole`` (1/s; default -30, three times the paper's slowest pole -10: fast enough
that the circle's centripetal bias, 2.5 m/s^2 at w = pi rad/s, leaves less than 1 mm at a
100 % mass error, and slower than the complex pair -86.67 +/- 50j).

**Bumpless start.** With the paper's gains (k0, k1, k2) and p4(s) = (s - a) p3(s), the
quantity eta = e'' + k2 e' + k1 e + k0 xi obeys eta' = a eta exactly. The integrator starts
at xi_b = -(e'' + k2 e' + k1 e) / k0 (eta = 0): then v equals the paper's v, and (in the
linear regime) the error follows the paper's third-order response; the added mode is only
excited by the disturbance the integrator is there to reject.

**Anti-windup.** While any torque state is at its limit the loop is open (the dynamic
extension's integrators are clipped). ``anti_windup = "conditional"`` (conditional
integration, the default): the integrator is frozen, xi unchanged over a saturated
period. ``"bumpless"``: while saturated, xi is set to xi_b, so the law is the paper's law
until the torques leave the limit (a back-calculation onto eta = 0). ``"hold"``: while
saturated, eta is held at its value when the torques reached the limit (the memory keeps
the offset xi - xi_b = eta / k0 with the paper's k0, and the law uses xi_b + offset). Since
``v - v_paper = -a eta`` (p4 = (s - a) p3), eta is the integrator's disturbance estimate:
"hold" keeps the estimate and discards nothing, where "conditional" freezes xi and so lets
eta follow the error the saturation opens (on release the law adds ``-a`` times it, a push
that grows with the pole), and "bumpless" sets the estimate to zero. From the bumpless
start (eta = 0; the sampled loop leaves O(h) of it by the time the torques reach the
limit) "hold" stays near the paper's law through a saturated start at the exact mass
(0.3 mm on the circle, against 3.6 mm with "conditional"). ``"none"``
integrates always (for comparison). The controller's memory
(:class:`~.augmented.ControllerMemory`) carries xi.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import is_real
from ..errors import ParameterError

__all__ = [
    "ANTI_WINDUP",
    "DEFAULT_INTEGRAL_POLE",
    "IntegralAction",
    "QUADRUPLE_INTEGRATOR_A",
    "QUADRUPLE_INTEGRATOR_B",
    "SATURATION_TOLERANCE",
    "bumpless_integral",
    "integral_in_use",
    "integral_input",
    "integral_update",
    "quadruple_integrator_gains",
    "torques_at_limit",
]

#: Anti-windup choices: "conditional" (freeze the integrator while a torque saturates),
#: "bumpless" (hold it where the law is the paper's while saturated), "hold" (hold the
#: disturbance estimate eta while saturated), "none" (always integrate).
ANTI_WINDUP = ("conditional", "bumpless", "hold", "none")
#: The added pole (1/s): three times the paper's slowest pole.
DEFAULT_INTEGRAL_POLE = -30.0

#: A torque state within this fraction of its limit counts as saturated.
SATURATION_TOLERANCE = 1e-9

QUADRUPLE_INTEGRATOR_A = np.diag(np.ones(3), 1)
QUADRUPLE_INTEGRATOR_B = np.array([[0.0], [0.0], [0.0], [1.0]])


def quadruple_integrator_gains(poles) -> np.ndarray:
    """Gains (k0, k1, k2, k3) placing the four poles of the integrator chain
    xi'''' = v (states xi, e, e', e''): ``control.place`` on (A, B), or ``control.acker``
    where place refuses (repeated poles). Checked: s^4 + k3 s^3 + ... + k0 must be
    prod (s - p_i) to 1e-9 relative.

    Parameters
    ----------
    poles : array_like, shape (4,)
        1/s, real or complex (conjugate pairs), each with a negative real part.

    Returns
    -------
    ndarray, shape (4,)
        (k0, k1, k2, k3): 1/s^4, 1/s^3, 1/s^2, 1/s.

    Raises
    ------
    ParameterError
        Not 4 finite poles with negative real part, or neither method places them to
        1e-9.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (4,) or not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise ParameterError(f"poles = {list(poles)}: expected 4 poles with negative real part")
    import control

    wanted = np.real(np.poly(poles))[:0:-1]
    for method in (control.place, control.acker):
        try:
            gain = np.asarray(
                method(QUADRUPLE_INTEGRATOR_A, QUADRUPLE_INTEGRATOR_B, poles), dtype=float
            ).ravel()
        except ValueError:
            continue
        if np.allclose(gain, wanted, rtol=1e-9, atol=0.0):
            return gain
    raise ParameterError(f"poles = {list(poles)}: pole placement failed to 1e-9")


@dataclass(frozen=True)
class IntegralAction:
    """Integral action on every motion channel (frozen).

    Attributes
    ----------
    integral_pole : float
        The added real pole (1/s, negative), see the module docstring.
    anti_windup : str
        One of :data:`ANTI_WINDUP`.

    Raises
    ------
    ParameterError
        A pole that is not a negative number, or an unknown anti_windup.
    """

    integral_pole: float = DEFAULT_INTEGRAL_POLE
    anti_windup: str = "conditional"

    def __post_init__(self):
        pole = self.integral_pole
        if isinstance(pole, bool) or not is_real(pole) or not np.isfinite(pole) or pole >= 0.0:
            raise ParameterError(f"integral_pole = {pole!r}: expected a negative number (1/s)")
        object.__setattr__(self, "integral_pole", float(pole))
        if self.anti_windup not in ANTI_WINDUP:
            raise ParameterError(
                f"anti_windup = {self.anti_windup!r}: expected one of {', '.join(map(repr, ANTI_WINDUP))}"
            )

    def gains(self, position_poles) -> np.ndarray:
        """Gains (k0, k1, k2, k3) of each channel: its three poles plus the integral pole.

        Parameters
        ----------
        position_poles : array_like, shape (3,) or (n_channels, 3)
            1/s: one set of three, or one per channel.

        Returns
        -------
        ndarray, shape (n_channels, 4)
            (k0, k1, k2, k3) per row: 1/s^4, 1/s^3, 1/s^2, 1/s (one row for one set).
        """
        sets = np.asarray(position_poles, dtype=complex)
        sets = sets.reshape(-1, 3)
        return np.array([quadruple_integrator_gains([*p, self.integral_pole]) for p in sets])


# The law's and the update's formulas (module docstring), on numpy arrays and Python
# booleans (the numpy controller, :mod:`.augmented`) and on CasADi symbols alike (the
# compiled step, :mod:`closedchain.simulation.compiled_step`): one path for both.
def _numeric(*flags) -> bool:
    return all(isinstance(flag, (bool, np.bool_)) for flag in flags)


def bumpless_integral(k0, k1, k2, error, error_dot, error_ddot):
    """xi_b: the integrator value at which the law equals the paper's law (eta = 0),
    ``-(e'' + k2 e' + k1 e) / k0`` (module docstring, "Bumpless start"). numpy arrays, or
    CasADi SX columns (the compiled step's).

    Parameters
    ----------
    k0, k1, k2 : ndarray, shape (n_motion,)
        The paper's gains of the motion channels: 1/s^3, 1/s^2, 1/s.
    error, error_dot, error_ddot : ndarray, shape (n_motion,)
        e, e', e'': m or rad, per s, per s^2.

    Returns
    -------
    ndarray, shape (n_motion,)
        xi_b, m s or rad s.
    """
    return -(error_ddot + k2 * error_dot + k1 * error) / k0


def integral_input(gains, reference_dddot, error, error_dot, error_ddot, integral):
    """v of the motion channels, ``y_d''' + k3 e'' + k2 e' + k1 e + k0 xi`` (the module
    docstring's law). numpy arrays, or CasADi SX columns (the compiled step's).

    Parameters
    ----------
    gains : array_like, shape (4, n_motion)
        The four columns (k0, k1, k2, k3) of :meth:`IntegralAction.gains` (its transpose):
        1/s^4, 1/s^3, 1/s^2, 1/s.
    reference_dddot : ndarray, shape (n_motion,)
        y_d''': m/s^3 or rad/s^3.
    error, error_dot, error_ddot : ndarray, shape (n_motion,)
        e, e', e'': m or rad, per s, per s^2.
    integral : ndarray, shape (n_motion,)
        xi: m s or rad s.

    Returns
    -------
    ndarray, shape (n_motion,)
        v: m/s^3 or rad/s^3.
    """
    k0, k1, k2, k3 = gains
    return reference_dddot + k3 * error_ddot + k2 * error_dot + k1 * error + k0 * integral


def integral_in_use(integral, bumpless, *, started, saturated, anti_windup: str):
    """The xi the law uses at a sample: xi_b at the first one (``started`` false); while a
    torque was at its limit at the previous sample (``saturated``), xi_b with
    ``anti_windup = "bumpless"`` and xi_b plus the held offset ``integral`` with "hold";
    else the integrator ``integral`` (module docstring, "Anti-windup").

    Parameters
    ----------
    integral : ndarray or None, shape (n_motion,)
        The memory's xi (with "hold" while saturated: the held offset xi - xi_b), m s or
        rad s; None (numpy, not started) at the first sample.
    bumpless : ndarray, shape (n_motion,)
        xi_b of this sample (:func:`bumpless_integral`), m s or rad s.
    started : bool or casadi.SX
        Whether a sample came before.
    saturated : bool or casadi.SX
        Whether a torque was at its limit at the previous sample.
    anti_windup : str
        One of :data:`ANTI_WINDUP`.

    Returns
    -------
    ndarray, shape (n_motion,)
        xi in use, m s or rad s (CasADi SX with symbolic flags).
    """
    reset, hold = anti_windup == "bumpless", anti_windup == "hold"
    if _numeric(started, saturated):
        if not started or (saturated and reset):
            return bumpless
        return bumpless + integral if saturated and hold else integral
    import casadi as ca

    condition = ca.logic_or(ca.logic_not(started), saturated) if reset else ca.logic_not(started)
    if hold:
        integral = ca.if_else(saturated, bumpless + integral, integral)
    return ca.if_else(condition, bumpless, integral)


def integral_update(integral, error, period, *, saturated, anti_windup: str, bumpless=None):
    """The integrator one ``period`` later, ``xi + h e``: frozen while a torque is at
    its limit (``saturated``) unless ``anti_windup = "none"``; with "hold", while
    saturated, the offset ``xi - xi_b`` from this sample's ``bumpless`` xi_b (the held
    eta / k0, which :func:`integral_in_use` adds to the next xi_b; module docstring).

    Parameters
    ----------
    integral : ndarray, shape (n_motion,)
        xi in use at this sample, m s or rad s.
    error : ndarray, shape (n_motion,)
        e, m or rad.
    period : float
        h, s.
    saturated : bool or casadi.SX
        Whether a torque is at its limit at this sample.
    anti_windup : str
        One of :data:`ANTI_WINDUP`.
    bumpless : ndarray or None, shape (n_motion,)
        This sample's xi_b, m s or rad s (used with "hold").

    Returns
    -------
    ndarray, shape (n_motion,)
        xi at the next sample (with "hold" while saturated: the offset), m s or rad s
        (CasADi SX with a symbolic flag).
    """
    if anti_windup == "none":
        return integral + period * error
    held = integral - bumpless if anti_windup == "hold" else integral
    if _numeric(saturated):
        return held if saturated else integral + period * error
    import casadi as ca

    return ca.if_else(saturated, held, integral + period * error)


def torques_at_limit(tau, limit):
    """Which torque states are at their ``limit``, within :data:`SATURATION_TOLERANCE`
    of it.

    Parameters
    ----------
    tau : ndarray or casadi.SX, shape (n_q,)
        Torque states, N m.
    limit : float or ndarray, shape (n_q,)
        N m (one, or one per joint).

    Returns
    -------
    ndarray of bool, shape (n_q,)
        True at a limit (CasADi 0/1 for an SX tau).
    """
    if isinstance(tau, np.ndarray):
        return np.abs(tau) >= limit * (1.0 - SATURATION_TOLERANCE)
    import casadi as ca

    return ca.fabs(tau) >= limit * (1.0 - SATURATION_TOLERANCE)
