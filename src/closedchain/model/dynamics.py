"""Constrained dynamics of a planar closed chain, for any back-end (numpy, CasADi, sympy).

The object's Newton-Euler equation plus each arm's Lagrange equation, with the grasp
constraints eliminated arm by arm (the paper's Section II derivation, for any arms).
Per arm i, with ``w_i`` the wrench it exerts on the object at its grasp (world frame:
force, and moment for a rigid grasp), J_i its tip Jacobian (c_i x n_i) and
``a_i = G_i^T x_o'' + d_i`` the grasp target's acceleration (:func:`.planar.grasp_point_terms`):

    M_i q_i'' + h_i = tau_i - J_i^T w_i              (arm, Lagrange)
    J_i q_i'' + J_i' q_i' = a_i                       (grasp, at acceleration level)
    M_o x_o'' + h_o = sum_i G_i w_i                   (object, Newton-Euler)

Each arm's pair is solved for ``w_i = w0_i - Lambda_i a_i`` (affine in a_i):

* a non-redundant arm (n_i = c_i, J_i square): ``q_i'' = J_i^-1 (a_i - J_i' q_i')``,
  ``Lambda_i = J_i^-T M_i J_i^-1``, ``w0_i = J_i^-T (tau_i - h_i + M_i J_i^-1 J_i' q_i')``
  (massless links, as in the paper: ``w_i = J_i^-T tau_i``, eqs. (2)-(3));
* a redundant arm (n_i > c_i; its links need mass): ``Lambda_i = (J_i M_i^-1 J_i^T)^-1``,
  ``w0_i = Lambda_i (J_i M_i^-1 (tau_i - h_i) + J_i' q_i')``,
  ``q_i'' = M_i^-1 (tau_i - h_i - J_i^T w_i)``.

Substituting into the object's equation leaves one pose-size system,

    (M_o + sum_i G_i Lambda_i G_i^T) x_o'' = sum_i G_i (w0_i - Lambda_i d_i) - h_o,

whose solution gives a_i, w_i and q_i''. Every quantity is affine in the torques, so
``q'' = A(q) tau + B(q, q')`` in the paper's form; with massless links and a point object
the wrenches are ``D(q) tau`` (eq. (6)). Solves of size <= 3 use the adjugate
(:func:`._linalg.inverse_small`), larger ones the back-end's solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from ._linalg import inverse_small, solve_small
from ._ops import ops_for
from .closure import pose_from_joints, pose_rates_from_joints
from .mechanism import Mechanism
from .planar import ArmState, grasp_point_terms, object_terms

__all__ = ["ChainMotion", "chain_dynamics", "constrained_dynamics", "is_massless", "object_residual"]


@dataclass(frozen=True)
class ChainMotion:
    """Accelerations and grasp wrenches at one state (back-end vectors).

    Attributes
    ----------
    q_ddot : ndarray, shape (n_q,)
        Joint accelerations, rad/s^2, all joints in :attr:`Mechanism.joint_names` order.
    pose_ddot : ndarray, shape (pose_size,)
        Object pose acceleration, m/s^2 (and rad/s^2 for a rigid object's angle).
    wrenches : tuple of ndarray
        Per grasp, in grasp order, the wrench the arm exerts on the object at the grasp
        point (world frame): force (N) and, for a rigid grasp, moment (N m); shape (2,)
        for a pin, (3,) for a rigid grasp.
    """

    q_ddot: Vector
    pose_ddot: Vector
    wrenches: tuple


def is_massless(arm) -> bool:
    """Whether every link of ``arm`` has (numerically) zero mass and inertia.

    Parameters
    ----------
    arm : Arm
        One arm of a :class:`~.mechanism.Mechanism`.

    Returns
    -------
    bool
        True for the paper's massless links (symbolic masses count as massive).
    """
    return all(
        isinstance(link.mass, (int, float)) and link.mass == 0.0 and link.inertia == 0.0 for link in arm.links
    )


def _column(vector: Vector):
    """A vector as an (n, 1) matrix (numpy's 1-D arrays need the reshape; SX columns do not)."""
    return vector.reshape(-1, 1) if isinstance(vector, np.ndarray) and vector.ndim == 1 else vector


def _arm_terms(
    mechanism: Mechanism, q: Vector, q_dot: Vector, pose: Vector, pose_dot: Vector, tau: Vector, ops
) -> list:
    """Per arm (slice, J^-1 or None, J' q', G^T, d, Lambda or None, w0, redundant parts):
    the terms of ``w_i = w0_i - Lambda_i a_i`` (module docstring); they hold no object
    parameter."""
    gravity = mechanism.gravity
    arms: list[tuple] = []
    for arm in mechanism.arms:
        sl = mechanism.joint_slice(arm.name)
        grasp = mechanism.grasp_of(arm.name)
        st = ArmState(arm, q[sl], q_dot[sl])
        jac = ops.matrix(st.tip_jacobian(grasp.kind))
        jdq = ops.vector(st.tip_velocity_product(grasp.kind))
        _, g_t, d = grasp_point_terms(mechanism.object, grasp, pose, pose_dot, ops)
        g_t, d = ops.matrix(g_t), ops.vector(d)
        tau_i = tau[sl]
        if arm.joint_count == grasp.kind.constraints:
            jinv = inverse_small(jac)
            if is_massless(arm):
                lam, w0 = None, jinv.T @ tau_i
            else:
                m_i, h_i = (
                    ops.matrix(x) if k == 0 else ops.vector(x)
                    for k, x in enumerate(st.dynamics_terms(gravity))
                )
                lam = jinv.T @ m_i @ jinv
                w0 = jinv.T @ (tau_i - h_i + m_i @ (jinv @ jdq))
            arms.append((sl, jinv, jdq, g_t, d, lam, w0, None))
        else:
            m_i, h_i = st.dynamics_terms(gravity)
            m_i, h_i = ops.matrix(m_i), ops.vector(h_i)
            solved = solve_small(m_i, ops.hstack([jac.T, _column(tau_i - h_i)]))
            x_j, x_tau = solved[:, 0 : jac.shape[0]], solved[:, jac.shape[0]]
            lam = inverse_small(jac @ x_j)
            w0 = lam @ (jac @ x_tau + jdq)
            arms.append((sl, None, jdq, g_t, d, lam, w0, (x_j, x_tau)))
    return arms


def _object_system(mechanism: Mechanism, arms, pose: Vector, pose_dot: Vector, ops):
    """(lhs, rhs) of ``lhs x_o'' = rhs``: the object's Newton-Euler equation with the
    grasp wrenches substituted (module docstring); M_o and h_o from
    :func:`.planar.object_terms`, so lhs and rhs are affine in the object's mass and
    inertia (Featherstone 2008, Sec. 2.13: the equations of motion are linear in the
    inertial parameters)."""
    m_o, h_o = object_terms(mechanism.object, pose, pose_dot, mechanism.gravity, ops)
    lhs, rhs = ops.matrix(m_o), -ops.vector(h_o)
    for _, _, _, g_t, d, lam, w0, _ in arms:
        if lam is None:
            rhs = rhs + g_t.T @ w0
        else:
            lhs = lhs + g_t.T @ lam @ g_t
            rhs = rhs + g_t.T @ (w0 - lam @ d)
    return lhs, rhs


def chain_dynamics(
    mechanism: Mechanism, q: Vector, q_dot: Vector, pose: Vector, pose_dot: Vector, tau: Vector
) -> ChainMotion:
    """Constrained accelerations and grasp wrenches (see the module docstring).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    q, q_dot, tau : array_like, shape (n_q,)
        Joint angles (rad), rates (rad/s) and torques (N m); numpy, CasADi or sympy.
    pose, pose_dot : array_like, shape (pose_size,)
        The object's pose (m [, rad]) and its rate (m/s [, rad/s]), consistent with q
        and q_dot (the closure).

    Returns
    -------
    ChainMotion
        q'' (n_q,), x_o'' (pose_size,) and the grasp wrenches, in the arguments' back-end.
    """
    ops = ops_for(q, q_dot, tau, pose)
    arms = _arm_terms(mechanism, q, q_dot, pose, pose_dot, tau, ops)
    lhs, rhs = _object_system(mechanism, arms, pose, pose_dot, ops)
    pose_ddot = inverse_small(lhs) @ rhs if mechanism.object.pose_size <= 3 else solve_small(lhs, rhs)
    q_ddot = [None] * len(arms)
    wrenches = []
    for i, (_, jinv, jdq, g_t, d, lam, w0, redundant) in enumerate(arms):
        a_i = g_t @ pose_ddot + d
        w_i = w0 if lam is None else w0 - lam @ a_i
        if redundant is None:
            q_ddot[i] = jinv @ (a_i - jdq)
        else:
            x_j, x_tau = redundant
            q_ddot[i] = x_tau - x_j @ w_i
        wrenches.append(w_i)
    return ChainMotion(ops.concat(q_ddot), pose_ddot, tuple(wrenches))


def object_residual(mechanism: Mechanism, q: Vector, q_dot: Vector, tau: Vector, pose_ddot: Vector):
    """The object's reduced Newton-Euler residual at a given pose acceleration.

    ``lhs x_o'' - rhs`` of the object's equation with the grasp wrenches substituted (the
    module docstring): zero at the acceleration :func:`chain_dynamics` gives, and affine
    in the object's mass and inertia (M_o and h_o of :func:`.planar.object_terms`; the
    arms' terms hold neither). With those as symbols its Jacobian in them is the
    regressor of :mod:`closedchain.control.inertial`.

    Parameters
    ----------
    mechanism : Mechanism
        The chain (object mass and inertia may be CasADi symbols).
    q, q_dot, tau : array_like, shape (n_q,)
        Joint angles (rad), rates (rad/s) and torques (N m), consistent (the closure);
        numpy, CasADi or sympy.
    pose_ddot : array_like, shape (pose_size,)
        The object's pose acceleration, m/s^2 (and rad/s^2).

    Returns
    -------
    ndarray, shape (pose_size,)
        The residual: force (N) and, for a rigid object, moment about its frame origin
        (N m), in the arguments' back-end.
    """
    ops = ops_for(q, q_dot, tau)
    pose = ops.vector(pose_from_joints(mechanism, q))
    pose_dot = ops.vector(pose_rates_from_joints(mechanism, q, q_dot, pose))
    arms = _arm_terms(mechanism, q, q_dot, pose, pose_dot, tau, ops)
    lhs, rhs = _object_system(mechanism, arms, pose, pose_dot, ops)
    return lhs @ pose_ddot - rhs


def constrained_dynamics(mechanism: Mechanism, q: Vector, q_dot: Vector, tau: Vector):
    """Joint accelerations and grasp wrenches at a consistent state (the closure holds).

    The object's pose and rate follow from q and q_dot (:func:`.closure.pose_from_joints`).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    q, q_dot, tau : array_like, shape (n_q,)
        Joint angles (rad), rates (rad/s) and torques (N m) in
        :attr:`Mechanism.joint_names` order; numpy, CasADi or sympy.

    Returns
    -------
    q_ddot : ndarray, shape (n_q,)
        Joint accelerations, rad/s^2.
    wrenches : tuple of ndarray
        Per grasp in order, the wrench the arm exerts on the object at the grasp point,
        world frame: force (N) [and moment (N m)]; shape (2,) for a pin, (3,) for a rigid
        grasp.
    """
    ops = ops_for(q, q_dot, tau)
    pose = pose_from_joints(mechanism, q)
    pose_dot = pose_rates_from_joints(mechanism, q, q_dot, pose)
    motion = chain_dynamics(mechanism, q, q_dot, ops.vector(pose), ops.vector(pose_dot), tau)
    return motion.q_ddot, motion.wrenches
