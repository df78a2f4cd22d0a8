"""Constrained dynamics of a 3-D closed chain (URDF arms holding a rigid body), as CasADi
graphs built from the arms' own functions (:mod:`.urdf`): one derivation path.

Per arm i (joints q_i (n_i,), grasp with c_i = 6 or 3 constraints), with ``w_i`` (c_i,)
the wrench the arm exerts ON THE OBJECT at the grasp point, world frame (force N, then
moment N m for a rigid grasp), J_i the first c_i rows of its world-aligned tip Jacobian
and ``J_i' q_i'`` those of its drift (:func:`.urdf.tip_drift`):

    M_i q_i'' + h_i = tau_i - J_i^T w_i                        (arm; reaction on the arm)
    J_i q_i'' + J_i' q_i' = G_i^T a_o + d_i                   (grasp, acceleration level)
    M_o a_o + h_o = sum_i G_i w_i = G w                        (object, Newton-Euler)

The object's acceleration ``a_o = (a_c, w')`` (6,) is the classical acceleration of its
centre of mass and its angular acceleration, world frame; ``M_o = diag(m I, I_w)``
(``I_w = R I R^T``), ``h_o = (-m g, w x I_w w)``; ``G_i`` (6, c_i) maps the grasp wrench to
the resultant about the centre of mass (:func:`.internal3d.grasp_blocks`), and
``d_i = (w x (w x r_i), 0)`` is the grasp point's centripetal acceleration (r_i from the
centre of mass to the grasp point, world). Each arm is eliminated as in the planar model
(:mod:`.dynamics`, redundant branch; it holds for square J too): with
``[X_J, x_tau] = M_i^-1 [J_i^T, tau_i - h_i]`` and ``Lambda_i = (J_i X_J)^-1``,

    w_i = Lambda_i (J_i x_tau + J_i' q_i' - d_i + s_i) - Lambda_i G_i^T a_o,
    q_i'' = x_tau - X_J w_i,

leaving one 6x6 system ``(M_o + sum G_i Lambda_i G_i^T) a_o = sum G_i Lambda_i (...) - h_o``.
All three systems are symmetric positive definite (M_i, J_i M_i^-1 J_i^T for a full-rank
J_i, the object's 6x6): solves of size <= 3 use the adjugate, larger ones LDL^T in the
graph (:func:`._linalg.solve_spd`; a third fewer operations than Householder QR). The
Lagrange multipliers of the KKT system are exactly these w_i (Featherstone 2008, Sec. 8.1,
eliminated by blocks).

Stabilization (optional, for plants; default none): Baumgarte's ``s_i = kd e_i' + kp e_i``
(e_i, e_i' the grasp's pose and twist mismatch, :mod:`.closure3d`) makes the grasp
errors obey ``e'' + kd e' + kp e = 0`` to first order. The reference evaluation used by
the tests has none: at closure-consistent states e = e' = 0 and it is the exact KKT.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector, non_negative
from . import urdf as _urdf
from ._linalg import solve_spd
from ._ops import is_symbolic
from .closure3d import _closure, _closure_rates, _object_state, check_symbolic, tip_terms
from .internal3d import grasp_blocks
from .mechanism3d import Mechanism3D

__all__ = ["ChainMotion3D", "constrained_dynamics_3d", "dynamics_graph"]


class ChainMotion3D(NamedTuple):
    """Accelerations and grasp wrenches at one state: numpy arrays (numeric inputs) or
    CasADi SX columns (symbolic inputs).

    Attributes
    ----------
    q_ddot : ndarray, shape (n_q,)
        Joint accelerations, rad/s^2 (m/s^2 for prismatic joints), in
        :attr:`Mechanism3D.joint_names` order.
    object_acceleration : ndarray, shape (6,)
        The centre of mass's classical acceleration (m/s^2) then the angular acceleration
        (rad/s^2), world frame.
    wrenches : tuple of ndarray
        Per grasp, in grasp (arm) order, the wrench the arm exerts ON THE OBJECT at the grasp
        point, world frame: force (3,) N then, for a rigid grasp, moment about the grasp
        point (3,) N m; shape (c,).
    """

    q_ddot: Vector
    object_acceleration: Vector
    wrenches: tuple


def _stabilization(value) -> tuple[float, float]:
    kp, kd = as_vector(value, 2, "stabilization (kp, kd)")
    return (
        non_negative(float(kp), "stabilization kp", "1/s^2"),
        non_negative(float(kd), "stabilization kd", "1/s"),
    )


def dynamics_graph(
    mechanism: Mechanism3D, q: Vector, q_dot: Vector, tau: Vector, *, stabilization=(0.0, 0.0)
) -> ChainMotion3D:
    """The module's equations on CasADi columns.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q, q_dot, tau : casadi.SX, shape (n_q, 1)
        Joints (rad or m), rates (rad/s or m/s), torques (N m or N).
    stabilization : tuple of float
        Baumgarte gains (kp 1/s^2, kd 1/s), default none.

    Returns
    -------
    ChainMotion3D
        SX columns.

    Raises
    ------
    ParameterError
        A negative stabilization gain.
    """
    kp, kd = _stabilization(stabilization)
    tips = tip_terms(mechanism, q, q_dot)
    state = _object_state(mechanism, q, q_dot, tips)
    body, rotation, omega = mechanism.object, state.rotation, state.angular_velocity
    gravity = ca.DM(mechanism.gravity)
    inertia = rotation @ ca.DM(np.array(body.inertia)) @ rotation.T
    lhs = ca.diagcat(body.mass * ca.DM.eye(3), inertia)
    rhs = ca.vertcat(body.mass * gravity, -ca.cross(omega, inertia @ omega))
    correction = None
    if kp or kd:
        correction = kp * _closure(mechanism, state, tips) + kd * _closure_rates(
            mechanism, q_dot, state, tips
        )
    blocks, offsets = grasp_blocks(mechanism, rotation), mechanism.constraint_slices()
    solved = []
    for arm, grasp, tip, (g_i, lever), rows in zip(mechanism.arms, mechanism.grasps, tips, blocks, offsets):
        c = grasp.kind.constraints
        sl = mechanism.joint_slice(arm.name)
        m_i = _urdf._mass_matrix(arm, q[sl])
        h_i = _urdf._rnea(arm, q[sl], q_dot[sl], None, gravity)
        jacobian, drift = tip.jacobian[:c, :], tip.drift[:c]
        x = solve_spd(m_i, ca.horzcat(jacobian.T, tau[sl] - h_i))
        x_j, x_tau = x[:, :c], x[:, c]
        centripetal = ca.cross(omega, ca.cross(omega, lever))
        d_i = centripetal if c == 3 else ca.vertcat(centripetal, ca.DM.zeros(3))
        b_i = jacobian @ x_tau + drift - d_i
        if correction is not None:
            b_i = b_i + correction[rows.start : rows.stop]
        y = solve_spd(jacobian @ x_j, ca.horzcat(g_i.T, b_i))
        lhs = lhs + g_i @ y[:, :6]
        rhs = rhs + g_i @ y[:, 6]
        solved.append((x_j, x_tau, y))
    acceleration = solve_spd(lhs, rhs)
    q_ddot, wrenches = [], []
    for x_j, x_tau, y in solved:
        w_i = y[:, 6] - y[:, :6] @ acceleration
        q_ddot.append(x_tau - x_j @ w_i)
        wrenches.append(w_i)
    return ChainMotion3D(ca.vertcat(*q_ddot), acceleration, tuple(wrenches))


@functools.lru_cache(maxsize=32)
def dynamics_function(mechanism: Mechanism3D, stabilization=(0.0, 0.0)) -> ca.Function:
    """The compiled equations, SX, built once per mechanism and stabilization.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    stabilization : tuple of float
        Baumgarte gains (kp 1/s^2, kd 1/s).

    Returns
    -------
    casadi.Function
        ``f(q, q_dot, tau) -> (q_ddot, object_acceleration, w_1, ..., w_k)``.
    """
    n = mechanism.joint_count
    q, q_dot, tau = (ca.SX.sym(name, n) for name in ("q", "q_dot", "tau"))
    motion = dynamics_graph(mechanism, q, q_dot, tau, stabilization=stabilization)
    return ca.Function(
        "constrained_dynamics_3d",
        [q, q_dot, tau],
        [motion.q_ddot, motion.object_acceleration, *motion.wrenches],
        ["q", "q_dot", "tau"],
        ["q_ddot", "object_acceleration", *(f"wrench_{g.arm}" for g in mechanism.grasps)],
    )


def constrained_dynamics_3d(
    mechanism: Mechanism3D, q: Vector, q_dot: Vector, tau: Vector, *, stabilization=(0.0, 0.0)
) -> ChainMotion3D:
    """Joint accelerations, the object's acceleration and the grasp wrenches at a
    closure-consistent state (see the module docstring and :class:`ChainMotion3D`).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q, q_dot, tau : array_like, shape (n_q,)
        In :attr:`Mechanism3D.joint_names` order: rad, rad/s, N m (m, m/s, N for prismatic
        joints); numpy (checked) or CasADi SX (a graph back).
    stabilization : tuple of float
        Baumgarte gains (kp 1/s^2, kd 1/s), default none.

    Returns
    -------
    ChainMotion3D
        numpy arrays for numeric inputs, SX columns for symbolic ones.

    Raises
    ------
    ParameterError
        Not a Mechanism3D, or a negative stabilization gain.
    ShapeError
        An argument of the wrong size (names it).
    """
    if not isinstance(mechanism, Mechanism3D):
        from ..errors import ParameterError

        raise ParameterError(f"mechanism = {type(mechanism).__name__}: expected a Mechanism3D")
    gains = _stabilization(stabilization)
    args = {"q": q, "q_dot": q_dot, "tau": tau}
    if any(is_symbolic(v) for v in args.values()):
        check_symbolic(mechanism, args)
        columns = [
            ca.vec(v) if is_symbolic(v) else ca.DM(as_vector(v, mechanism.joint_count, k))
            for k, v in args.items()
        ]
        return dynamics_graph(mechanism, *columns, stabilization=gains)
    values = [as_vector(v, mechanism.joint_count, k) for k, v in args.items()]
    out = [np.array(v.full())[:, 0] for v in dynamics_function(mechanism, gains)(*values)]
    return ChainMotion3D(out[0], out[1], tuple(out[2:]))
