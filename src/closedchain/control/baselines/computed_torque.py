"""Computed torque with two ways of resolving the redundancy (baselines 2 and 3).

Both command the acceleration of the PD law of :mod:`._common`,

    a_cmd = theta_d'' + Kd (theta_d' - theta') + Kp (theta_d - theta),

(default ``Kp = 866.7 1/s^2``, ``Kd = 96.67 1/s``: error poles -10, -86.67), and
turn it into the four torques through eq. (4), ``theta_L'' = A tau + B``,
which has two equations for four unknowns (Yun & Kumar 1991, Section II).
The torques replace the torque state at once (no torque integrators) and are
held over the control period; the plant clips them at its limit.

* :class:`MinimumNormController`: ``tau = W^-1 A^T (A W^-1 A^T)^-1 (a_cmd - B)``
  with ``W = diag(torque_weights)`` (default I): of all torques giving
  ``a_cmd``, the one of least weighted norm ``tau^T W tau``. No force control:
  the interaction force is whatever ``F_I = D tau`` results.
* :class:`AlgebraicForceController`: ``Phi tau = [a_cmd - B; F_I,d]`` with
  ``Phi = [A; D]`` solved at each sample: the interaction force is set
  algebraically (``F_I = F_I,d`` at the sample, exactly, for the nominal
  model), without the paper's first-order force loop and torque integrators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ..controller import ControlOutput
from ._common import ComputedTorqueBase, condition_number, raise_singular

__all__ = ["AlgebraicForceController", "MinimumNormController", "least_norm_torques"]


def least_norm_torques(a_matrix, rhs, weights=None) -> np.ndarray:
    """tau (4,) minimising tau^T W tau subject to a_matrix tau = rhs, W = diag(weights).

    a_matrix (2, 4) of full row rank, rhs (2,), weights (4,) positive (default ones).
    Closed form ``W^-1 A^T (A W^-1 A^T)^-1 rhs``, evaluated as a least-squares
    solve of the scaled system (numerically equivalent to the pseudo-inverse).
    """
    a_matrix = np.asarray(a_matrix, float)
    scale = np.ones(a_matrix.shape[1]) if weights is None else 1.0 / np.sqrt(np.asarray(weights))
    scaled = a_matrix * scale                            # A W^-1/2
    y = np.linalg.lstsq(scaled, np.asarray(rhs, float), rcond=None)[0]   # min-norm in W^1/2 tau
    return scale * y


def _weights(value, name="torque_weights") -> tuple[float, ...]:
    weights = np.asarray(value, dtype=float)
    if weights.shape != (4,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise ParameterError(f"{name} = {value!r}: expected four positive weights (1/(N m)^2)")
    return tuple(weights.tolist())


@dataclass(frozen=True, kw_only=True)
class MinimumNormController(ComputedTorqueBase):
    """Computed torque, minimum-norm torque distribution (pseudo-inverse of A), no force control.

    ``tau = W^-1 A^T (A W^-1 A^T)^-1 (a_cmd - B)``, ``W = diag(torque_weights)``
    (default (1, 1, 1, 1): the plain sum of squared torques, sensible since
    all four actuators share one limit). The law inverts ``A W^-1 A^T``;
    ``condition_number`` is cond(A W^-1/2) and the law raises
    :class:`~closedchain.errors.SingularConfigurationError` above ``cond_limit``.
    Options as in :class:`~._common.ComputedTorqueBase`.
    """

    torque_weights: tuple = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "torque_weights", _weights(self.torque_weights))

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (4,) N m at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m)."""
        x = self._state(x)
        theta, theta_dot = x[0:2], x[2:4]
        with np.errstate(all="ignore"):
            a_matrix = self.model.A(theta)
        weights = np.asarray(self.torque_weights)
        cond = condition_number(a_matrix / np.sqrt(weights))
        if not cond < self.cond_limit:
            raise_singular(t, "A", cond, self.cond_limit, self.model, theta)
        theta_d, sample = self.joint_reference(t)
        rhs = self.acceleration_command(theta_d, x) - self.model.B(theta, theta_dot)
        tau = least_norm_torques(a_matrix, rhs, weights)
        force_d, _ = self.force_desired(t)
        return ControlOutput(sample, force_d, torque=tau, condition_number=cond,
                             theta_desired=theta_d)


@dataclass(frozen=True, kw_only=True)
class AlgebraicForceController(ComputedTorqueBase):
    """Computed torque with algebraic force distribution: ``[A; D] tau = [a_cmd - B; F_I,d]``.

    Solved afresh at each sample, no torque integrators and no force loop: the
    interaction force is not fed back, it is imposed through the model. The
    law inverts ``Phi = [A; D]`` (the paper's decoupling matrix);
    ``condition_number`` is cond(Phi). Options as in
    :class:`~._common.ComputedTorqueBase`.
    """

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (4,) N m at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m)."""
        x = self._state(x)
        theta, theta_dot = x[0:2], x[2:4]
        with np.errstate(all="ignore"):
            phi = np.vstack([self.model.A(theta), self.model.D(theta)])
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            raise_singular(t, "Phi", cond, self.cond_limit, self.model, theta)
        theta_d, sample = self.joint_reference(t)
        force_d, _ = self.force_desired(t)
        rhs = np.concatenate([self.acceleration_command(theta_d, x)
                              - self.model.B(theta, theta_dot), force_d])
        tau = np.linalg.solve(phi, rhs)
        return ControlOutput(sample, force_d, torque=tau, condition_number=cond,
                             theta_desired=theta_d)
