"""The channel map of a 3-D chain for the torque-commanding baselines (:mod:`.baselines3d`).

The planar :class:`~.baselines._common.ChannelMap` carried to
:class:`~.outputs3d.ExtendedSystem3D`: its outputs h and vector field f (the model's
:func:`~closedchain.model.dynamics3d.dynamics_graph`, the exact KKT solution) give, by
the Lie derivatives of :func:`.lie.lie_derivative` (Isidori; Yun & Kumar 1991, Section
III), the third-order outputs y (centre of mass, Gibbs chart, self-motion joints), their
rates ``y' = L_f h`` and accelerations ``y'' = L_f^2 h``. On the extended state x = [q,
q_dot, tau] the accelerations and the internal wrench coordinates t = E(R) w are affine
in the torque state tau (the KKT solution is linear in tau), so

    y'' = A tau + B,          t = D tau + d0,

with A = dy''/dtau, B = y''(tau = 0), D = dt/dtau, d0 = t(tau = 0) (CasADi's exact
derivatives of the affine map; nothing retyped). ``[A; D]`` is the decoupling matrix Phi
of the paper's controller: ``L_g L_f^2 h = dy''/dtau`` because g = [0; 0; I].
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca
import numpy as np

from ..model._numeric import FastFunction
from .feedback import NormalLayout
from .lie import lie_derivative
from .outputs3d import ExtendedSystem3D

__all__ = ["ChannelMap3D", "ChannelValues3D"]


class ChannelValues3D(NamedTuple):
    """The channel map at one state: y, y_dot, y_ddot (n_third,) (y'' at the state's own
    torques), A (n_third, n), B (n_third,), t (n_int,) at the state's torques, D (n_int,
    n), d0 (n_int,) (module docstring; SI units of each channel)."""

    y: np.ndarray
    y_dot: np.ndarray
    y_ddot: np.ndarray
    A: np.ndarray
    B: np.ndarray
    t: np.ndarray
    D: np.ndarray
    offset: np.ndarray

    def z(self) -> np.ndarray:
        """The normal coordinates as :attr:`ChannelMap3D.layout` orders them:
        (y_i, y_i', y_i'') for each third-order channel, then t."""
        return np.concatenate([np.column_stack([self.y, self.y_dot, self.y_ddot]).ravel(), self.t])


class ChannelMap3D:
    """``values(x) -> ChannelValues3D`` of an :class:`ExtendedSystem3D` (one compiled
    CasADi function). layout: where y, y', y'' and t sit in :meth:`ChannelValues3D.z`
    (the :class:`~.feedback.NormalLayout` that :func:`~closedchain.simulation.plant3d.
    simulate_3d` reads the chart from)."""

    def __init__(self, system: ExtendedSystem3D):
        self.system = system
        x = ca.SX.sym("x", system.layout.size)
        f, _, h = system.dynamics(x)
        tau = x[system.layout.tau]
        y = h[system.third_order]
        y_dot = lie_derivative(y, f, x)
        y_ddot = lie_derivative(y_dot, f, x)
        internal = h[system.internal]
        zero = ca.SX.zeros(tau.shape[0])
        parts = [
            y,
            y_dot,
            y_ddot,
            ca.jacobian(y_ddot, tau),
            ca.substitute(y_ddot, tau, zero),
            internal,
            ca.jacobian(internal, tau),
            ca.substitute(internal, tau, zero),
        ]
        self.shapes = [p.shape for p in parts]
        self.function = FastFunction(
            ca.Function("channel_map_3d", [x], [ca.vertcat(*[ca.vec(p) for p in parts])], {"cse": True})
        )
        third = len(system.third_order)
        self.layout = NormalLayout(
            np.arange(3 * third).reshape(third, 3), 3 * third + np.arange(len(system.internal))
        )

    def values(self, x) -> ChannelValues3D:
        flat = np.array(self.function(np.asarray(x, float))[0], dtype=float).ravel()  # a copy
        out, start = [], 0
        for rows, cols in self.shapes:
            block = flat[start : start + rows * cols]
            out.append(block.reshape(cols, rows).T if cols > 1 else block)
            start += rows * cols
        return ChannelValues3D(*out)
