"""Computed torque with two ways of resolving the redundancy (baselines 2 and 3).

Both command the acceleration of the PD law of :mod:`._common` on every third-order
channel (motion, then self-motion),

    a_cmd = y_d'' + Kd (y_d' - y') + Kp (y_d - y),

(default ``Kp = 866.7 1/s^2``, ``Kd = 96.67 1/s``: error poles -10, -86.67), and
turn it into the n_q torques through ``y'' = A tau + B`` (the channel map of
:mod:`._common`; for the paper's five-bar its eq. (4), two equations for four unknowns,
Section II). The torques replace the torque state at once (no torque integrators) and
are held over the control period; the plant clips them at its limit. Both carry over to
any chain: A has full row rank wherever the chain is not singular, and ``[A; D]`` is
square (the channel counts add up to n_q) and is the decoupling matrix of the paper's
controller.

* :class:`MinimumNormController`: ``tau = W^-1 A^T (A W^-1 A^T)^-1 (a_cmd - B)``
  with ``W = diag(torque_weights)`` (default I): of all torques giving
  ``a_cmd``, the one of least weighted norm ``tau^T W tau``. No force control:
  the internal force is whatever ``t = D tau + d0`` results.
* :class:`AlgebraicForceController`: ``[A; D] tau = [a_cmd - B; t_d - d0]`` solved at
  each sample: the internal force is set algebraically (``t = t_d`` at the sample,
  exactly, for the nominal model), without the paper's first-order force loop and
  torque integrators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ...model._ops import is_symbolic
from ..controller import ControlOutput
from ._common import ComputedTorqueBase, TorqueGraph, condition_number, raise_singular
from ._generic import concat, const, least_norm, scale_columns, solve, vstack

__all__ = ["AlgebraicForceController", "MinimumNormController", "algebraic_torques", "least_norm_torques"]


def least_norm_torques(a_matrix, rhs, weights=None) -> np.ndarray:
    """tau (n,) minimising tau^T W tau subject to a_matrix tau = rhs, W = diag(weights).

    Closed form ``W^-1 A^T (A W^-1 A^T)^-1 rhs``, evaluated as a least-squares
    solve of the scaled system (numerically equivalent to the pseudo-inverse). numpy or
    CasADi SX (a_matrix and rhs symbolic: the compiled closed loop's graph, by QR).

    Parameters
    ----------
    a_matrix : array_like, shape (m, n)
        Of full row rank (A of ``y'' = A tau + B``: per N m).
    rhs : array_like, shape (m,)
        The channels' units (``a_cmd - B``: m/s^2, rad/s^2).
    weights : array_like, shape (n,), optional
        Positive, 1/(N m)^2 (default ones).

    Returns
    -------
    ndarray, shape (n,)
        N m (SX (n, 1) on symbols).
    """
    a_matrix = a_matrix if is_symbolic(a_matrix) else np.asarray(a_matrix, float)
    scale = np.ones(a_matrix.shape[1]) if weights is None else 1.0 / np.sqrt(np.asarray(weights))
    scaled = scale_columns(a_matrix, scale)  # A W^-1/2
    y = least_norm(scaled, rhs)  # min-norm in W^1/2 tau
    return const(scale, y) * y


def algebraic_torques(phi, motion_rhs, force_rhs) -> np.ndarray:
    """tau (n,) N m solving ``Phi tau = [motion_rhs; force_rhs]``: the algebraic force
    distribution ``[A; D] tau = [a_cmd - B; t_d - d0]`` (Yun & Kumar 1991, eq. (4) with the
    internal force channel; Phi = [A; D] their decoupling matrix, square and invertible away
    from singularities). Any dimension: the planar and 3-D laws share it; numpy or CasADi
    SX (Householder QR).

    Parameters
    ----------
    phi : array_like, shape (n, n)
        ``[A; D]``, invertible.
    motion_rhs : array_like, shape (m,)
        ``a_cmd - B``, the channels' units: m/s^2, 1/s^2, rad/s^2.
    force_rhs : array_like, shape (n - m,)
        ``t_d - d0``, N (N m).

    Returns
    -------
    ndarray, shape (n,)
        N m (SX (n, 1) where phi is symbolic).
    """
    if is_symbolic(phi):
        return solve(phi, concat([motion_rhs, force_rhs]))
    rhs = np.concatenate([np.asarray(motion_rhs, float), np.asarray(force_rhs, float)])
    return np.linalg.solve(np.asarray(phi, float), rhs)


def torque_weights(value, joints: int, name="torque_weights") -> tuple[float, ...]:
    """W's diagonal: None (all ones) or one positive weight per joint."""
    if value is None:
        return (1.0,) * joints
    weights = np.asarray(value, dtype=float)
    if weights.shape != (joints,) or not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise ParameterError(
            f"{name} = {value!r}: expected {joints} positive weights (1/(N m)^2), one per joint"
        )
    return tuple(weights.tolist())


@dataclass(frozen=True, kw_only=True)
class MinimumNormController(ComputedTorqueBase):
    """Computed torque, minimum-norm torque distribution (pseudo-inverse of A), no force control.

    ``tau = W^-1 A^T (A W^-1 A^T)^-1 (a_cmd - B)``, ``W = diag(torque_weights)``
    (default None: all ones, the plain sum of squared torques, sensible where all
    actuators share one limit). The law inverts ``A W^-1 A^T``;
    ``condition_number`` is cond(A W^-1/2) and the law raises
    :class:`~closedchain.errors.SingularConfigurationError` above ``cond_limit``.
    Options as in :class:`~._common.ComputedTorqueBase`.

    Parameters
    ----------
    torque_weights : tuple of float, optional
        W's diagonal, one positive weight per joint, 1/(N m)^2 (after init the tuple).
    model : Mechanism or FiveBar
    trajectory : Trajectory
    force_setpoint, self_motion_setpoint, motion, internal_forces, position_poles, cond_limit
        As for :class:`~._common.ComputedTorqueBase`.

    Raises
    ------
    ParameterError
        Weights that are not n_q positive numbers, or a bad base option.
    """

    torque_weights: tuple | None = None

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(
            self, "torque_weights", torque_weights(self.torque_weights, self.system.mechanism.joint_count)
        )

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (n_q,) N m at time ``t`` (s) and state ``x`` (3 n_q,) (rad, rad/s, N m).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            ``torque`` (n_q,) N m; ``condition_number`` cond(A W^-1/2).

        Raises
        ------
        ShapeError
            x not 3 n_q finite numbers.
        SingularConfigurationError
            cond(A W^-1/2) not below ``cond_limit``.
        """
        x = self._state(x)
        values = self.channel_map.values(x)
        cond = condition_number(self._weighted(values.A))
        if not cond < self.cond_limit:
            raise_singular(t, "A", cond, self.cond_limit, self._joints(x))
        reference = self.reference.sample(t)
        tau = self._torques(values, reference.third)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            torque=tau,
            condition_number=cond,
            outputs_desired=reference.third,
        )

    def _weighted(self, a_matrix):
        """A W^-1/2 (numpy or SX): the matrix whose conditioning the law checks."""
        root = np.sqrt(np.asarray(self.torque_weights))
        return scale_columns(a_matrix, 1.0 / root) if is_symbolic(a_matrix) else a_matrix / root

    def _torques(self, values, third):
        rhs = self.acceleration_command(third, values) - values.B
        return least_norm_torques(values.A, rhs, np.asarray(self.torque_weights))

    def torque_graph(self, x, reference) -> TorqueGraph:
        """The law on CasADi symbols (:meth:`~._common.ComputedTorqueBase.torque_graph`).

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
        reference : casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size, 1)

        Returns
        -------
        TorqueGraph
            ``tau`` (n_q, 1) N m; its block A W^-1/2.
        """
        values = self.channel_map.symbolic(x)
        third, _, _ = self.reference_parts(reference)
        return TorqueGraph(self._torques(values, third), (self._weighted(values.A),))


@dataclass(frozen=True, kw_only=True)
class AlgebraicForceController(ComputedTorqueBase):
    """Computed torque with algebraic force distribution: ``[A; D] tau = [a_cmd - B; t_d - d0]``.

    Solved afresh at each sample, no torque integrators and no force loop: the
    internal force is not fed back, it is imposed through the model. The
    law inverts ``Phi = [A; D]`` (the paper's decoupling matrix);
    ``condition_number`` is cond(Phi). Options as in
    :class:`~._common.ComputedTorqueBase`.

    Parameters
    ----------
    model : Mechanism or FiveBar
    trajectory : Trajectory
    force_setpoint, self_motion_setpoint, motion, internal_forces, position_poles, cond_limit
        As for :class:`~._common.ComputedTorqueBase`.
    """

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (n_q,) N m at time ``t`` (s) and state ``x`` (3 n_q,) (rad, rad/s, N m).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            ``torque`` (n_q,) N m; ``condition_number`` cond(Phi).

        Raises
        ------
        ShapeError
            x not 3 n_q finite numbers.
        SingularConfigurationError
            cond(Phi) not below ``cond_limit``.
        """
        x = self._state(x)
        values = self.channel_map.values(x)
        phi = vstack([values.A, values.D])
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            raise_singular(t, "Phi", cond, self.cond_limit, self._joints(x))
        reference = self.reference.sample(t)
        force_d = reference.internal[0]
        tau = self._torques(phi, values, reference.third, force_d)
        return ControlOutput(
            reference.sample, force_d, torque=tau, condition_number=cond, outputs_desired=reference.third
        )

    def _torques(self, phi, values, third, force_d):
        return algebraic_torques(
            phi, self.acceleration_command(third, values) - values.B, force_d - values.offset
        )

    def torque_graph(self, x, reference) -> TorqueGraph:
        """The law on CasADi symbols (:meth:`~._common.ComputedTorqueBase.torque_graph`).

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
        reference : casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size, 1)

        Returns
        -------
        TorqueGraph
            ``tau`` (n_q, 1) N m; its block Phi.
        """
        values = self.channel_map.symbolic(x)
        third, force_d, _ = self.reference_parts(reference)
        phi = vstack([values.A, values.D])
        return TorqueGraph(self._torques(phi, values, third, force_d), (phi,))
