"""The channel map of the baselines (private: :mod:`._common` re-exports it).

:class:`ChannelMap`: one CasADi function per controller, built from
:func:`closedchain.model.dynamics.chain_dynamics` (never re-derived by hand), giving at a
state the third-order outputs y and y' and the affine maps ``y'' = A tau + B`` and ``t = D
tau + d0`` of the channels (:mod:`._common`'s docstring); :class:`TorqueGraph`, a
torque-commanding law on CasADi symbols.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from ...model._numeric import FastFunction
from ...model.internal import internal_matrix
from ..outputs import ExtendedSystem
from ._generic import split, vec

__all__ = ["ChannelMap", "ChannelValues", "TorqueGraph", "third_order"]


def third_order(system: ExtendedSystem, q, pose):
    """The third-order outputs (motion, then self-motion) as a selection of a joint vector
    and a pose vector: applied to positions, rates or accelerations alike."""
    mech = system.mechanism
    head = pose if system.motion == "object" else q[mech.joint_slice(system.motion)]
    return ca.vertcat(head, *[q[mech.joint_index(j)] for j in mech.self_motion])


class TorqueGraph(NamedTuple):
    """A torque-commanding law on CasADi symbols (:meth:`ComputedTorqueBase.torque_graph`):
    ``tau`` (n_q, 1) N m, the command before the actuators' clip; ``blocks``: the matrices
    whose 2-norm conditioning the law checks, in its order (its ``condition_number`` is the
    largest); ``condition``: the law's condition number where it is a constant (LQR's
    cond(Phi0)), else None."""

    tau: object
    blocks: tuple
    condition: float | None = None


class ChannelValues(NamedTuple):
    """The channel map at one state: y, y' (n_third,), A (n_third, n_q), B (n_third,),
    D (n_int, n_q), d0 (n_int,) (see :mod:`._common`'s docstring).

    Units: the third-order channels' own (m for positions, rad for angles and joints;
    for the paper's five-bar its theta1, theta2 in rad); the internal coordinates' N (N m
    for moments). The shapes are those of :meth:`ChannelMap.values`; from
    :meth:`ChannelMap.symbolic` the parts are SX, the vectors as columns (k, 1).

    Attributes
    ----------
    y : ndarray, shape (n_third,)
        The third-order outputs (motion, then self-motion): m or rad.
    y_dot : ndarray, shape (n_third,)
        Their rates: m/s or rad/s.
    A : ndarray, shape (n_third, n_q)
        dy''/dtau: (m/s^2 or rad/s^2) per N m.
    B : ndarray, shape (n_third,)
        y'' at tau = 0: m/s^2 or rad/s^2.
    D : ndarray, shape (n_int, n_q)
        dt/dtau: N (N m) per N m.
    offset : ndarray, shape (n_int,)
        d0 = t at tau = 0: N (N m).
    """

    y: np.ndarray
    y_dot: np.ndarray
    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    offset: np.ndarray


class ChannelMap:
    """``values(x) -> ChannelValues`` of an :class:`ExtendedSystem`: one CasADi function
    (one flat output: a call costs a single conversion to numpy).

    Parameters
    ----------
    system : ExtendedSystem
        The channels (motion, self-motion, internal) of the controller's nominal model.

    Attributes
    ----------
    system : ExtendedSystem
    shapes : list of tuple of int
        (rows, cols) of the six parts of :class:`ChannelValues`, in order.
    function : casadi.Function
        x (3 n_q, 1) -> the six parts flattened column-major, one column.
    """

    def __init__(self, system: ExtendedSystem):
        self.system = system
        x = ca.SX.sym("x", system.layout.size)
        q, q_dot, tau, pose, pose_dot, motion = system.motion_terms(x)
        accel = third_order(system, motion.q_ddot, motion.pose_ddot)
        internal = internal_matrix(system.mechanism, system.internal_forces, pose) @ ca.vertcat(
            *motion.wrenches
        )
        zero = ca.SX.zeros(tau.shape[0])
        parts = [
            third_order(system, q, pose),
            third_order(system, q_dot, pose_dot),
            ca.jacobian(accel, tau),
            ca.substitute(accel, tau, zero),
            ca.jacobian(internal, tau),
            ca.substitute(internal, tau, zero),
        ]
        self.shapes = [p.shape for p in parts]
        self.function = ca.Function(
            "channel_map", [x], [ca.vertcat(*[ca.vec(p) for p in parts])], {"cse": True}
        )
        self._fast = FastFunction(self.function)  # numpy buffers: no DM conversions per call

    def values(self, x) -> ChannelValues:
        """The map at a numeric state x (3 n_q,).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ChannelValues
            numpy arrays (shapes and units there).
        """
        return self._unpack(self._fast(x)[0])

    def symbolic(self, x) -> ChannelValues:
        """The map at a CasADi state x (3 n_q, 1): its parts as SX (vectors as columns).

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ChannelValues
            SX parts, y (n_third, 1) ... A (n_third, n_q) ... d0 (n_int, 1).
        """
        return self._unpack(self.function(x))

    def _unpack(self, flat) -> ChannelValues:
        parts = split(flat, self.shapes)
        return ChannelValues(
            *[part if cols > 1 else vec(part) for part, (_, cols) in zip(parts, self.shapes)]
        )
