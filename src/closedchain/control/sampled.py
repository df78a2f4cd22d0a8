"""The outer loop as the sampled, delayed loop it really is, and gains designed for it.

After the linearizing feedback each channel is an integrator chain (Yun & Kumar 1991,
eqs. (19), (24)): a third-order motion channel ``y''' = v`` and a first-order force
channel ``t' = v_F``. The controller computes ``v`` from the state sampled every ``h`` s,
holds it (zero-order hold), and the plant receives it ``d`` s later, ``d = (m + f) h``
with ``m`` whole periods and ``0 <= f < 1``: over ``[t_k, t_k + f h)`` the input is
``v_(k-m-1)``, over ``[t_k + f h, t_(k+1))`` it is ``v_(k-m)``. The error dynamics of
each channel are then linear and periodic, and their transition over one period decides
stability (spectral radius below 1):

* force channel, ``v_F = t_d' + k_F (t_d - t)``:
  ``e_(k+1) = e_k - k_F h ((1 - f) e_(k-m) + f e_(k-m-1))``, characteristic polynomial
  ``z^(m+2) - z^(m+1) + k_F h (1 - f) z + k_F h f`` (:func:`force_loop_polynomial`);
  without delay the loop is stable iff ``k_F h < 2``, and for small ``h`` iff
  ``k_F (d + h/2) < pi/2`` (the continuous delay margin);
* motion channel, ``v = y_d''' + k2 e'' + k1 e' + k0 e``: the triple integrator's exact
  discretization with the split, delayed input (:func:`motion_loop_matrix`), state
  ``(e, e', e'', v_(k-1), ..., v_(k-m-1))``.

The approximation is the hold: between samples the real loop holds the torque rate
``u``, not ``v``, so ``y'''`` drifts within a period as ``Phi`` and the drift change. The
comparison study measures how well the prediction holds (the paper's map: all 24 cells).

**Design rule** (:func:`sampled_outer_loop`): for a known period and delay, each channel
keeps its continuous design where that is already the best choice, and is slowed down
otherwise; "best" is the smallest *worst-case* spectral radius while the channel's loop
gain is off by any factor in :data:`GAIN_MARGIN` = [0.5, 1.5] (the stated margin: the
linearization's input gain is only as right as the controller's model, and a wrong object
mass or grasp matrix scales it). The force gain is ``k_F* = argmin over 0 < k <= k_F``;
the motion poles are scaled by ``alpha* = argmin over 0 < alpha <= 1`` (same damping,
slower), for each pole set. Without the margin the minimum sits at the edge where another
mode turns unstable (at 20 ms the nominal optimum is 0.01 in alpha from a radius of 1.4),
and the saturated start rings there; with it the design keeps its distance. At the paper's
1 ms and no delay this keeps k_F = 300 1/s and the poles -10, -86.67 +/- 50j.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ParameterError
from ._sampled import GAIN_MARGIN, _argmin, _check, _companion, _held_input_response, _worst_radius
from .outer_loop import OuterLoop, _pole_sets, triple_integrator_gains

__all__ = [
    "GAIN_MARGIN",
    "delay_split",
    "force_loop_polynomial",
    "force_loop_radius",
    "loop_radii",
    "motion_loop_matrix",
    "motion_loop_radius",
    "sampled_force_gain",
    "sampled_outer_loop",
    "sampled_pole_scale",
    "spectral_radius",
]


def delay_split(period: float, delay: float) -> tuple[int, float]:
    """(m, f): the delay ``d = (m + f) h`` in whole periods m and a fraction 0 <= f < 1 (a
    fraction within 1e-9 of 1 is the next whole period).

    Parameters
    ----------
    period : float
        h, s (> 0).
    delay : float
        d, s (>= 0).

    Returns
    -------
    m : int
        Whole periods of the delay.
    f : float
        The remaining fraction of a period, in [0, 1).

    Raises
    ------
    ParameterError
        A period not positive or a delay negative (or either not finite).
    """
    _check(period, delay)
    whole, fraction = divmod(delay / period, 1.0)
    if 1.0 - fraction < 1e-9:
        whole, fraction = whole + 1.0, 0.0
    if fraction < 1e-9:
        fraction = 0.0
    return int(round(whole)), float(fraction)


def spectral_radius(matrix_or_polynomial) -> float:
    """Largest |eigenvalue| of a square matrix, or largest |root| of a polynomial's
    coefficients (highest power first).

    Parameters
    ----------
    matrix_or_polynomial : array_like, shape (k, k) or (k + 1,)
        A transition matrix, or a polynomial's coefficients.

    Returns
    -------
    float
        The spectral radius (dimensionless; the loop is stable below 1).
    """
    a = np.asarray(matrix_or_polynomial, dtype=float)
    values = np.linalg.eigvals(a) if a.ndim == 2 else np.roots(a)
    return float(np.max(np.abs(values)))


def force_loop_polynomial(gain: float, period: float, delay: float) -> np.ndarray:
    """Coefficients, highest power first, of the sampled, delayed force loop's
    characteristic polynomial ``z^(m+2) - z^(m+1) + k_F h (1 - f) z + k_F h f`` (module
    docstring).

    Parameters
    ----------
    gain : float
        k_F, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    ndarray, shape (m + 3,)
        The coefficients (dimensionless), m the delay's whole periods (:func:`delay_split`).

    Raises
    ------
    ParameterError
        A bad period or delay (:func:`delay_split`).
    """
    m, f = delay_split(period, delay)
    coefficients = np.zeros(m + 3)
    coefficients[0], coefficients[1] = 1.0, -1.0
    coefficients[m + 1] += gain * period * (1.0 - f)
    coefficients[m + 2] += gain * period * f
    return coefficients


def force_loop_radius(gain: float, period: float, delay: float) -> float:
    """Spectral radius of the sampled, delayed force loop (stable below 1).

    Parameters
    ----------
    gain : float
        k_F, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    float
        The radius of :func:`force_loop_polynomial`'s roots (dimensionless).
    """
    return spectral_radius(force_loop_polynomial(gain, period, delay))


def motion_loop_matrix(gains, period: float, delay: float) -> np.ndarray:
    """Transition over one period of a motion channel's error under
    ``v = -(k0 e + k1 e' + k2 e'')`` (the feed-forward ``y_d'''`` cancels), sampled, held
    and delayed (module docstring); state ``(e, e', e'', v_(k-1), ..., v_(k-m-1))``.

    Parameters
    ----------
    gains : array_like, shape (3,)
        (k0, k1, k2), 1/s^3, 1/s^2, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    ndarray, shape (m + 4, m + 4)
        The transition (mixed units: m, m/s, m/s^2 and m/s^3 for the held inputs), m the
        delay's whole periods (:func:`delay_split`).

    Raises
    ------
    ParameterError
        A bad period or delay (:func:`delay_split`).
    """
    k = np.asarray(gains, dtype=float).reshape(3)
    m, f = delay_split(period, delay)
    phi, _ = _held_input_response(float(period))
    late_phi, late_gamma = _held_input_response(float((1.0 - f) * period))  # v_(k-m), last
    _, early_gamma = _held_input_response(float(f * period))  # v_(k-m-1), first
    early_gamma = late_phi @ early_gamma
    size = 3 + m + 1
    matrix = np.zeros((size, size))
    matrix[:3, :3] = phi

    def enter(lag: int, gamma: np.ndarray) -> None:  # v_(k-lag) drives x_(k+1)
        if lag == 0:
            matrix[:3, :3] -= np.outer(gamma, k)
        else:
            matrix[:3, 3 + lag - 1] += gamma

    enter(m, late_gamma)
    enter(m + 1, early_gamma)
    matrix[3, :3] = -k  # v_k, stored as v_((k+1)-1)
    for lag in range(2, m + 2):
        matrix[3 + lag - 1, 3 + lag - 2] = 1.0
    return matrix


def motion_loop_radius(gains, period: float, delay: float) -> float:
    """Spectral radius of :func:`motion_loop_matrix` (stable below 1).

    Parameters
    ----------
    gains : array_like, shape (3,)
        (k0, k1, k2), 1/s^3, 1/s^2, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    float
        Dimensionless.
    """
    return spectral_radius(motion_loop_matrix(gains, period, delay))


def loop_radii(outer_loop: OuterLoop, period: float, delay: float) -> tuple[float, float]:
    """(force, motion): the largest spectral radius over the outer loop's force gains and
    over its motion (and self-motion) pole sets, sampled every ``period`` s and delayed by
    ``delay`` s; the loop is predicted stable where both are below 1.

    Parameters
    ----------
    outer_loop : OuterLoop
        Its force gains (1/s) and pole sets (1/s).
    period, delay : float
        h and d, s.

    Returns
    -------
    force, motion : float
        The two radii (dimensionless).
    """
    forces = np.atleast_1d(np.asarray(outer_loop.force_gain, dtype=float))
    sets = list(_pole_sets(outer_loop.position_poles, "position_poles"))
    if outer_loop.self_motion_poles is not None:
        sets += list(_pole_sets(outer_loop.self_motion_poles, "self_motion_poles"))
    return (
        max(force_loop_radius(k, period, delay) for k in forces),
        max(motion_loop_radius(triple_integrator_gains(p), period, delay) for p in sets),
    )


def sampled_force_gain(gain: float, period: float, delay: float) -> float:
    """The design rule's force gain: the k in (0, gain] of the smallest worst-case
    spectral radius of the sampled, delayed force loop (:func:`force_loop_radius`) over
    the loop-gain errors of :data:`GAIN_MARGIN`.

    Parameters
    ----------
    gain : float
        The continuous design's k_F, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    float
        k_F*, 1/s.

    Raises
    ------
    ParameterError
        A bad period or delay (:func:`delay_split`).
    """
    _check(period, delay)
    open_loop = _companion(force_loop_polynomial(0.0, period, delay))
    return float(
        _argmin(
            lambda k: _worst_radius(open_loop, _companion(force_loop_polynomial(k, period, delay))),
            float(gain),
        )
    )


def sampled_pole_scale(poles, period: float, delay: float) -> float:
    """The design rule's scale alpha in (0, 1] of a motion channel's three poles:
    the smallest worst-case spectral radius of :func:`motion_loop_matrix` with the poles
    alpha p, over the loop-gain errors of :data:`GAIN_MARGIN`.

    Parameters
    ----------
    poles : array_like of complex, shape (3,)
        p, 1/s.
    period, delay : float
        h and d, s.

    Returns
    -------
    float
        alpha* (dimensionless).

    Raises
    ------
    ParameterError
        A bad period or delay (:func:`delay_split`).
    """
    _check(period, delay)
    poles = np.asarray(poles, dtype=complex)
    open_loop = motion_loop_matrix(np.zeros(3), period, delay)
    return float(
        _argmin(
            lambda a: _worst_radius(
                open_loop, motion_loop_matrix(np.real(np.poly(a * poles))[:0:-1], period, delay)
            ),
            1.0,
        )
    )


def _scaled(sets, period, delay, name):
    scaled = tuple(
        tuple(complex(sampled_pole_scale(p, period, delay)) * complex(x) for x in p)
        for p in _pole_sets(sets, name)
    )
    for poles in scaled:
        triple_integrator_gains(poles)
    return scaled[0] if len(scaled) == 1 else scaled


def sampled_outer_loop(outer_loop: OuterLoop, period: float, delay: float = 0.0) -> OuterLoop:
    """``outer_loop`` designed for control period ``period`` and input delay ``delay`` by
    the module's rule: each force gain by :func:`sampled_force_gain`, each pole set scaled
    by :func:`sampled_pole_scale` (self-motion poles likewise).

    Parameters
    ----------
    outer_loop : OuterLoop
        The continuous design (gains 1/s, poles 1/s).
    period : float
        h, s.
    delay : float
        d, s.

    Returns
    -------
    OuterLoop
        A copy with the sampled design's gains and poles.

    Raises
    ------
    ParameterError
        ``outer_loop`` not an OuterLoop, a bad period or delay, or a scaled pole set
        :func:`~.outer_loop.triple_integrator_gains` rejects.
    """
    if not isinstance(outer_loop, OuterLoop):
        raise ParameterError(f"outer_loop = {outer_loop!r}: expected an OuterLoop")
    gain = outer_loop.force_gain  # a float or one per internal channel
    force = (
        sampled_force_gain(gain, period, delay)  # type: ignore[arg-type]
        if np.ndim(gain) == 0
        else tuple(sampled_force_gain(k, period, delay) for k in gain)  # type: ignore[union-attr]
    )
    motion = (
        None
        if outer_loop.self_motion_poles is None
        else _scaled(outer_loop.self_motion_poles, period, delay, "self_motion_poles")
    )
    return dataclasses.replace(
        outer_loop,
        force_gain=force,
        self_motion_poles=motion,
        position_poles=_scaled(outer_loop.position_poles, period, delay, "position_poles"),
    )
