"""Linear outer loop closing the linearized system (paper Section IV.B).

After the linearizing feedback the position outputs are triple integrators
(eq. (19)) and the force outputs single integrators (eq. (24), (26)). With
``e = theta_d - theta`` the position channels use

    v_pos = theta_d''' + k2 e'' + k1 e' + k0 e,

so ``e''' + k2 e'' + k1 e' + k0 e = 0`` with poles placed by python-control,
and the force channels ``v_F = F_d' + k_F (F_d - F_I)`` give ``e_F' = -k_F e_F``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import is_real
from ..errors import ParameterError
from . import _placements

__all__ = ["ChannelGains", "OuterLoop", "outer_inputs", "PAPER_POSITION_POLES", "triple_integrator_gains"]

#: Paper Section IV.B: -10 and -86.67 +/- 50j (the scanned text drops the minus sign).
PAPER_POSITION_POLES = (-10.0 + 0j, -86.67 + 50j, -86.67 - 50j)
#: Paper Section IV.B: proportional gain 300 (1/s) in each force loop.
PAPER_FORCE_GAIN = 300.0

TRIPLE_INTEGRATOR_A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
TRIPLE_INTEGRATOR_B = np.array([[0.0], [0.0], [1.0]])


def triple_integrator_gains(poles) -> np.ndarray:
    """Gains (k0, k1, k2) placing the closed-loop poles of a triple integrator.

    Uses ``control.place`` on (A, B) of
    eq. (19), and ``control.acker`` (Ackermann's formula: the unique gain of a
    single-input system) where place's robust method refuses repeated poles or
    returns a gain whose closed loop misses the poles (it does for poles 1e-6 apart).
    The gain is checked: s^3 + k2 s^2 + k1 s + k0 must be prod (s - p_i) to 1e-9.

    Parameters
    ----------
    poles : array_like of complex, shape (3,)
        1/s, in the open left half-plane, complex ones in conjugate pairs, repeated ones
        allowed.

    Returns
    -------
    ndarray, shape (3,)
        (k0, k1, k2): 1/s^3, 1/s^2, 1/s.

    Raises
    ------
    ParameterError
        Not 3 poles, a pole not in the open left half-plane, unpaired complex poles, or a
        placement that misses the poles.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (3,):
        raise ParameterError(f"position_poles: expected 3 poles, got {poles.shape[0] if poles.ndim else 0}")
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise ParameterError(
            f"position_poles = {[complex(p) for p in poles]}: expected poles with negative real part"
        )
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise ParameterError(
            f"position_poles = {[complex(p) for p in poles]}: complex poles must come in conjugate pairs"
        )
    import control  # imported here: python-control takes ~1 s to import (it loads

    #                 matplotlib.pyplot and scipy.signal), and a built OuterLoop, e.g. one
    #                 unpickled on a sweep worker, never needs it again
    wanted = np.real(np.poly(poles))[:0:-1]  # (k0, k1, k2) of prod (s - p_i)

    def placed(method):
        try:
            gain = np.asarray(method(TRIPLE_INTEGRATOR_A, TRIPLE_INTEGRATOR_B, poles), dtype=float).ravel()
        except ValueError:  # place: repeated poles
            return None
        return gain if np.allclose(gain, wanted, rtol=1e-9, atol=0.0) else None

    gain = placed(control.place)
    gain = placed(control.acker) if gain is None else gain
    if gain is None:
        raise ParameterError(
            f"position_poles = {[complex(p) for p in poles]}: pole placement "
            "failed to reach these poles to 1e-9 (badly scaled?)"
        )
    return gain


def _remembered_gains(poles) -> np.ndarray:
    """:func:`triple_integrator_gains` of ``poles``, kept on disk by :mod:`._placements`
    (the same bits; a new process need not import python-control, ~1 s, to build a loop
    it built before). Only poles that placed (and passed the check) are kept."""
    gains = _placements.recall(poles)
    if gains is None:
        gains = triple_integrator_gains(poles)
        _placements.remember(poles, gains)
    return gains


@dataclass(frozen=True)
class ChannelGains:
    """Per-channel gains.

    Attributes
    ----------
    k0, k1, k2 : ndarray, shape (n_third,)
        Of the third-order channels (motion, then self-motion): 1/s^3, 1/s^2, 1/s.
    force : ndarray, shape (n_int,)
        k_F of the internal-force channels, 1/s.
    """

    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    force: np.ndarray


def _pole(value, name):
    if isinstance(value, (bool, str, bytes)) or not (
        is_real(value) or isinstance(value, (complex, np.complexfloating))
    ):
        raise ParameterError(f"{name} = {value!r}: expected numbers (poles, 1/s)")
    return complex(value)


def _pole_sets(poles, name: str) -> tuple[tuple[complex, ...], ...]:
    """One set of three poles, or one set per channel, as a tuple of 3-tuples."""
    if isinstance(poles, (str, bytes)) or not hasattr(poles, "__len__"):
        raise ParameterError(
            f"{name} = {poles!r}: expected three poles (1/s) or one set of three per channel"
        )
    if len(poles) and all(np.ndim(p) == 0 for p in poles):
        return (tuple(_pole(p, name) for p in poles),)
    sets = tuple(tuple(_pole(p, name) for p in entry) for entry in poles)
    if not sets:
        raise ParameterError(f"{name} = {poles!r}: expected three poles or one set per channel")
    return sets


def _positive_gain(value, name: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise ParameterError(f"{name} = {value!r}: expected a positive number (1/s)")
    return float(value)


@dataclass(frozen=True)
class OuterLoop:
    """Pole-placement gains of the outer loop (frozen), one set per output channel.

    Parameters
    ----------
    position_poles : tuple of complex, shape (3,) or (n_motion, 3)
        1/s: three poles shared by every motion channel's error dynamics, or one set of
        three per motion channel (default: the paper's).
    force_gain : float or tuple of float, shape (n_int,)
        k_F (1/s) of every internal-force channel (the error decays as exp(-k_F t)), or one
        per channel (default: the paper's 300).
    self_motion_poles : tuple of complex, optional
        As position_poles for the self-motion channels (None: the position poles).

    Raises
    ------
    ParameterError
        Poles that are not numbers or not stable pairs, a non-positive gain.
    """

    position_poles: tuple = PAPER_POSITION_POLES
    force_gain: float | tuple = PAPER_FORCE_GAIN
    self_motion_poles: tuple | None = None
    position_gains: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        sets = _pole_sets(self.position_poles, "position_poles")
        object.__setattr__(self, "position_poles", sets[0] if len(sets) == 1 else sets)
        gains = [_remembered_gains(p) for p in sets]
        if self.self_motion_poles is not None:
            motion = _pole_sets(self.self_motion_poles, "self_motion_poles")
            object.__setattr__(self, "self_motion_poles", motion[0] if len(motion) == 1 else motion)
            for poles in motion:
                _remembered_gains(poles)
        if np.ndim(self.force_gain) == 0:
            object.__setattr__(self, "force_gain", _positive_gain(self.force_gain, "force_gain"))
        else:
            assert not isinstance(self.force_gain, float)  # ndim > 0: a sequence (narrows for mypy)
            object.__setattr__(
                self, "force_gain", tuple(_positive_gain(k, "force_gain") for k in self.force_gain)
            )
        object.__setattr__(self, "position_gains", gains[0] if len(gains) == 1 else np.array(gains))

    def channel_gains(self, motion: int, internal: int, self_motion: int = 0) -> ChannelGains:
        """Gains of given numbers of motion, internal and self-motion channels.

        A shared setting applies to every channel of its kind; per-channel settings must
        match the count.

        Parameters
        ----------
        motion, internal, self_motion : int
            Channel counts (n_motion, n_int, n_self).

        Returns
        -------
        ChannelGains
            k0, k1, k2 (n_motion + n_self,) and force (n_int,).

        Raises
        ------
        ParameterError
            A per-channel setting whose count does not match.
        """

        def expand(sets, count, name):
            sets = _pole_sets(sets, name)
            if len(sets) == 1:
                sets = sets * count
            if len(sets) != count:
                raise ParameterError(f"{name}: {len(sets)} pole sets for {count} channels")
            return [_remembered_gains(p) for p in sets]

        third = expand(self.position_poles, motion, "position_poles")
        if self_motion:
            third += expand(
                self.self_motion_poles if self.self_motion_poles is not None else self.position_poles,
                self_motion,
                "self_motion_poles",
            )
        force = (
            np.full(internal, self.force_gain)
            if np.ndim(self.force_gain) == 0
            else np.asarray(self.force_gain, float)
        )
        if force.shape != (internal,):
            raise ParameterError(f"force_gain: {force.size} gains for {internal} internal channels")
        k = np.array(third).reshape(-1, 3)
        return ChannelGains(k[:, 0], k[:, 1], k[:, 2], force)

    def position_input(self, error, error_dot, error_ddot, reference_dddot) -> np.ndarray:
        """Position input of the first channel set (the paper's two joints).

        Parameters
        ----------
        error, error_dot, error_ddot : ndarray, shape (2,)
            e = theta_d - theta and its two derivatives: rad, rad/s, rad/s^2.
        reference_dddot : ndarray, shape (2,)
            theta_d''', rad/s^3.

        Returns
        -------
        ndarray, shape (2,)
            v_pos, rad/s^3.
        """
        k0, k1, k2 = np.reshape(self.position_gains, (-1, 3))[0]
        return reference_dddot + k2 * error_ddot + k1 * error_dot + k0 * error

    def force_input(self, force, force_desired, force_desired_dot) -> np.ndarray:
        """Force input v_F = F_d' + k_F (F_d - F_I).

        Parameters
        ----------
        force, force_desired : ndarray, shape (2,)
            F_I and F_d, N.
        force_desired_dot : ndarray, shape (2,)
            F_d', N/s.

        Returns
        -------
        ndarray, shape (2,)
            v_F, N/s.
        """
        return force_desired_dot + self.force_gain * (force_desired - force)


def outer_inputs(
    gains: ChannelGains,
    error,
    error_dot,
    error_ddot,
    reference_dddot,
    internal,
    internal_desired,
    internal_desired_dot,
):
    """v of every channel (numpy arrays or CasADi columns), Section IV.B per channel.

    Third-order channels: v = y_d''' + k2 e'' + k1 e' + k0 e with e = y_d - y;
    internal-force channels: v_F = t_d' + k_F (t_d - t).

    Parameters
    ----------
    gains : ChannelGains
    error, error_dot, error_ddot : ndarray, shape (n_third,)
        e and its two derivatives (m, rad; per s, s^2).
    reference_dddot : ndarray, shape (n_third,)
        y_d''' (per s^3).
    internal, internal_desired : ndarray, shape (n_int,)
        t and t_d, N [, N m].
    internal_desired_dot : ndarray, shape (n_int,)
        t_d', N/s [, N m/s].

    Returns
    -------
    v_third : ndarray, shape (n_third,)
        Per s^3.
    v_F : ndarray, shape (n_int,)
        N/s [, N m/s]; the caller places both in output order.
    """

    def times(k, value):
        if isinstance(value, np.ndarray) or not isinstance(k, np.ndarray):
            return k * value  # numbers, or CasADi gains (runtime inputs)
        import casadi as ca

        return ca.DM(k) * value

    v_third = (
        reference_dddot + times(gains.k2, error_ddot) + times(gains.k1, error_dot) + times(gains.k0, error)
    )
    v_force = internal_desired_dot + times(gains.force, internal_desired - internal)
    return v_third, v_force
