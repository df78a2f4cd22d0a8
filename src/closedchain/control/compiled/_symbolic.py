"""The control law's CasADi SX graph (see :mod:`closedchain.control.compiled`)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...model import FiveBar
from ...model.fivebar import _inv2
from ..linearizing import STATE_SIZE, extended_dynamics
from ..outer_loop import OuterLoop
from ._trig import simplify_trigonometry

REFERENCE_SIZE = 8   # [p_d, v_d, a_d, j_d], each (2,)
FORCE_SIZE = 4       # [F_d, F_d_dot], each (2,)


def householder_solve(matrix: ca.SX, rhs: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Solve ``matrix @ x = rhs`` (n x n, n) by Householder QR; returns (x, R).

    Each reflector ``I - 2 v v^T / (v^T v)`` with ``v = a + sign(a_0) |a| e_0``
    zeroes a column below the diagonal; ``rhs`` is reflected along (never Q).
    """
    n = matrix.shape[0]
    rows = [[matrix[i, j] for j in range(n)] for i in range(n)]
    y = [rhs[i] for i in range(n)]
    for k in range(n - 1):
        column = [rows[i][k] for i in range(k, n)]
        norm = ca.sqrt(sum(c * c for c in column))
        v = [column[0] + ca.if_else(column[0] >= 0, norm, -norm)] + column[1:]
        scale = 2.0 / sum(c * c for c in v)
        for j in range(k, n):
            dot = sum(v[i - k] * rows[i][j] for i in range(k, n)) * scale
            for i in range(k, n):
                rows[i][j] = rows[i][j] - v[i - k] * dot
        dot = sum(v[i - k] * y[i] for i in range(k, n)) * scale
        for i in range(k, n):
            y[i] = y[i] - v[i - k] * dot
    solution = [None] * n
    for i in reversed(range(n)):
        acc = y[i]
        for j in range(i + 1, n):
            acc = acc - rows[i][j] * solution[j]
        solution[i] = acc / rows[i][i]
    r = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            r[i, j] = rows[i][j]
    return ca.vertcat(*solution), r


def frobenius_condition(r: ca.SX) -> ca.SX:
    """||R||_F ||R^-1||_F for an upper-triangular R (n x n): cond_2 <= value <= n cond_2."""
    n = r.shape[0]
    inverse = [[None] * n for _ in range(n)]
    for j in range(n):
        inverse[j][j] = 1.0 / r[j, j]
        for i in reversed(range(j)):
            acc = sum(r[i, k] * inverse[k][j] for k in range(i + 1, j + 1))
            inverse[i][j] = -acc / r[i, i]
    inv_sq = sum(inverse[i][j] * inverse[i][j] for j in range(n) for i in range(j + 1))
    return ca.sqrt(ca.sumsqr(r) * inv_sq)


def _condition_2x2(matrix: ca.SX) -> ca.SX:
    """Exact 2-norm condition number of a 2x2 matrix: (s + sqrt(s^2 - 4 d^2)) / (2 |d|)."""
    s = ca.sumsqr(matrix)
    d = ca.fabs(matrix[0, 0] * matrix[1, 1] - matrix[0, 1] * matrix[1, 0])
    return (s + ca.sqrt(ca.fmax(s * s - 4.0 * d * d, 0.0))) / (2.0 * d)


def _wrap_symbolic(angle: ca.SX) -> ca.SX:
    """``(angle + pi) % (2 pi) - pi`` with numpy's floating ``%`` (fmod, then sign fix)."""
    rest = ca.fmod(angle + np.pi, 2.0 * np.pi)
    return ca.if_else(rest < 0, rest + 2.0 * np.pi, rest) - np.pi


def forward_linearization(model: FiveBar, x: ca.SX):
    """(Phi (4, 4), drift (4, 1), z (8, 1)) of ``extended_dynamics(model, x)``.

    The algorithm of :func:`~closedchain.control.lie.io_linearize` (structural
    relative degrees, ``Phi`` rows ``L_g L_f^(rho-1) h_i``, drift ``L_f^rho h_i``,
    normal coordinates) with ``L_f s = jtimes(s, x, f)``, a forward-mode
    directional derivative, in place of ``jacobian(s, x) @ f``.
    """
    f, g, h = extended_dynamics(model, x)
    n = x.shape[0]
    phi_rows, drift_rows, coordinates = [], [], []
    for i in range(h.shape[0]):
        current = h[i]
        for _ in range(n):
            coordinates.append(current)
            decoupling_row = ca.jacobian(current, x) @ g
            next_derivative = ca.jtimes(current, x, f)
            if ca.sparsify(decoupling_row).nnz() > 0:
                phi_rows.append(decoupling_row)
                drift_rows.append(next_derivative)
                break
            current = next_derivative
        else:  # pragma: no cover - io_linearize raises first for such models
            raise ValueError(f"output {i} has no relative degree <= {n}")
    return ca.vertcat(*phi_rows), ca.vertcat(*drift_rows), ca.vertcat(*coordinates)


def desired_joint_motion(arm, reference: ca.SX):
    """q_d and its first three derivatives (each (2, 1)) for reference = [p, v, a, j] (8, 1).

    The same equations as :meth:`TwoLinkArm.inverse_kinematics_derivatives`, on
    symbols: ``Gamma^-1`` by the adjugate (no pivoting is needed for 2x2).
    """
    p, v, a, j = (reference[2 * k:2 * k + 2] for k in range(4))
    q = arm.inverse_kinematics(p)
    gamma = arm.jacobian(q)
    gamma_inv = _inv2(gamma)
    q_dot = gamma_inv @ v
    gamma_dot = arm.jacobian_rate(q, q_dot)
    q_ddot = gamma_inv @ (a - gamma_dot @ q_dot)
    gamma_ddot = arm.jacobian_second_rate(q, q_dot, q_ddot)
    q_dddot = gamma_inv @ (j - 2.0 * gamma_dot @ q_ddot - gamma_ddot @ q_dot)
    return q, q_dot, q_ddot, q_dddot, gamma


def law_expressions(model: FiveBar, outer_loop: OuterLoop, x: ca.SX, reference: ca.SX,
                    force: ca.SX) -> dict:
    """Symbolic controller at state ``x`` (8, 1): u (4, 1), v, z, cond_phi, cond_gamma."""
    phi, drift, z = forward_linearization(model, x)
    q, q_dot, q_ddot, q_dddot, gamma = desired_joint_motion(model.left_arm, reference)
    error = _wrap_symbolic(q - z[[0, 3]])
    error_dot = q_dot - z[[1, 4]]
    error_ddot = q_ddot - z[[2, 5]]
    v = ca.vertcat(outer_loop.position_input(error, error_dot, error_ddot, q_dddot),
                   outer_loop.force_input(z[6:8], force[0:2], force[2:4]))
    u, r = householder_solve(phi, v - drift)
    return {"u": u, "v": v, "z": z, "cond_phi": frobenius_condition(r),
            "cond_gamma": _condition_2x2(gamma)}


def law_function(model: FiveBar, outer_loop: OuterLoop | None = None, *,
                 simplify: bool = True, name: str = "law") -> ca.Function:
    """The control law as a CasADi SX function (see the package docstring).

    ``law(x (8), reference (8), force (4)) -> (u (4), cond_phi, cond_gamma)``;
    ``simplify=False`` skips :func:`simplify_trigonometry` (CSE only).
    """
    outer_loop = outer_loop if outer_loop is not None else OuterLoop()
    x = ca.SX.sym("x", STATE_SIZE)
    reference = ca.SX.sym("reference", REFERENCE_SIZE)
    force = ca.SX.sym("force", FORCE_SIZE)
    out = law_expressions(model, outer_loop, x, reference, force)
    function = ca.Function(name, [x, reference, force],
                           [out["u"], out["cond_phi"], out["cond_gamma"]],
                           ["x", "reference", "force"], ["u", "cond_phi", "cond_gamma"],
                           {"cse": True})
    return simplify_trigonometry(function) if simplify else function
