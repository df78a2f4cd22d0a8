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

from ..errors import ParameterError

__all__ = ["OuterLoop", "PAPER_POSITION_POLES", "triple_integrator_gains"]

#: Paper Section IV.B: -10 and -86.67 +/- 50j (the scanned text drops the minus sign).
PAPER_POSITION_POLES = (-10.0 + 0j, -86.67 + 50j, -86.67 - 50j)
#: Paper Section IV.B: proportional gain 300 (1/s) in each force loop.
PAPER_FORCE_GAIN = 300.0

TRIPLE_INTEGRATOR_A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
TRIPLE_INTEGRATOR_B = np.array([[0.0], [0.0], [1.0]])


def triple_integrator_gains(poles) -> np.ndarray:
    """Gains (k0, k1, k2) placing the closed-loop poles of a triple integrator.

    ``poles``: three complex numbers (1/s) in the open left half-plane, complex
    ones in conjugate pairs, repeated ones allowed. Uses ``control.place`` on (A, B) of
    eq. (19), and ``control.acker`` (Ackermann's formula: the unique gain of a
    single-input system) where place's robust method refuses repeated poles or
    returns a gain whose closed loop misses the poles (it does for poles 1e-6 apart).
    The gain is checked: s^3 + k2 s^2 + k1 s + k0 must be prod (s - p_i) to 1e-9.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (3,):
        raise ParameterError(f"position_poles: expected 3 poles, got {poles.shape[0] if poles.ndim else 0}")
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise ParameterError(
            f"position_poles = {[complex(p) for p in poles]}: expected poles with negative real part")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise ParameterError(
            f"position_poles = {[complex(p) for p in poles]}: complex poles must come in conjugate pairs")
    import control  # imported here: python-control takes ~1 s to import (it loads
    #                 matplotlib.pyplot and scipy.signal), and a built OuterLoop, e.g. one
    #                 unpickled on a sweep worker, never needs it again
    wanted = np.real(np.poly(poles))[:0:-1]            # (k0, k1, k2) of prod (s - p_i)

    def placed(method):
        try:
            gain = np.asarray(method(TRIPLE_INTEGRATOR_A, TRIPLE_INTEGRATOR_B, poles),
                              dtype=float).ravel()
        except ValueError:                              # place: repeated poles
            return None
        return gain if np.allclose(gain, wanted, rtol=1e-9, atol=0.0) else None

    gain = placed(control.place)
    gain = placed(control.acker) if gain is None else gain
    if gain is None:
        raise ParameterError(f"position_poles = {[complex(p) for p in poles]}: pole placement "
                             "failed to reach these poles to 1e-9 (badly scaled?)")
    return gain


@dataclass(frozen=True)
class OuterLoop:
    """Pole-placement gains of the outer loop (frozen).

    position_poles: three poles (1/s) of each joint's error dynamics.
    force_gain: k_F (1/s) of each force channel; the force error decays as exp(-k_F t).
    """

    position_poles: tuple[complex, ...] = PAPER_POSITION_POLES
    force_gain: float = PAPER_FORCE_GAIN
    position_gains: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "position_poles", tuple(complex(p) for p in self.position_poles))
        gains = triple_integrator_gains(self.position_poles)
        if isinstance(self.force_gain, bool) or not np.isfinite(self.force_gain) or self.force_gain <= 0:
            raise ParameterError(f"force_gain = {self.force_gain!r}: expected a positive number (1/s)")
        object.__setattr__(self, "force_gain", float(self.force_gain))
        object.__setattr__(self, "position_gains", gains)

    def position_input(self, error, error_dot, error_ddot, reference_dddot) -> np.ndarray:
        """v_pos (2,) rad/s^3 from the joint errors e, e', e'' and theta_d''' (each (2,))."""
        k0, k1, k2 = self.position_gains
        return reference_dddot + k2 * error_ddot + k1 * error_dot + k0 * error

    def force_input(self, force, force_desired, force_desired_dot) -> np.ndarray:
        """v_F (2,) N/s = F_d' + k_F (F_d - F_I)."""
        return force_desired_dot + self.force_gain * (force_desired - force)
