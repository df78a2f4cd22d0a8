"""Small dense linear algebra written once for every back-end (numpy, CasADi SX, sympy).

* :func:`inverse_small` - the adjugate inverse of a 1x1, 2x2 or 3x3 matrix: exact,
  branch-free, and cheap in a generated graph (no pivoting is needed to *write* it;
  callers check conditioning where it matters).
* :func:`householder_solve` - ``A x = b`` by Householder QR on CasADi SX, for the
  larger systems in the generated code (backward stable like LAPACK's LU; CasADi's own
  symbolic ``solve`` uses Gram-Schmidt and loses ~cond^2 * 1e-16).
* :func:`ldlt_solve`, :func:`solve_spd` - ``A x = b`` for symmetric positive-definite A
  (mass matrices, operational-space inverses) by LDL^T on CasADi SX: no square roots, no
  pivoting (stable for SPD), about a third fewer operations than Householder.
* :func:`householder_least_norm` - the least-norm solution of an under-determined
  ``A x = b`` (full row rank) on CasADi SX by Householder QR of ``A^T`` (Golub & Van Loan,
  Matrix Computations, 4th ed., Sec. 5.6.2): the generated code's counterpart of numpy's
  ``lstsq`` (backward stable; agreement ~ cond(A) * 1e-16).
* :func:`frobenius_condition` - ``||R||_F ||R^-1||_F`` of the triangular factor, a
  cheap bound on the 2-norm condition number: ``cond_2 <= value <= n cond_2``.
"""

from __future__ import annotations

import numpy as np

from ._ops import ops_for


__all__ = [
    "condition_numbers",
    "frobenius_condition",
    "householder_least_norm",
    "householder_solve",
    "inverse_small",
    "ldlt_solve",
    "solve_small",
    "solve_spd",
]


def condition_numbers(matrices) -> np.ndarray:
    """2-norm condition numbers sigma_max / sigma_min (k,) of a stack of matrices (k, n, m)
    (numpy's SVD): inf where a matrix is non-finite or singular (where the SVD would raise
    or divide by zero)."""
    matrices = np.asarray(matrices, dtype=float)
    out = np.full(len(matrices), np.inf)
    finite = np.all(np.isfinite(matrices), axis=(1, 2))
    if finite.any():
        singular = np.linalg.svd(matrices[finite], compute_uv=False)
        smallest = singular[:, -1]
        with np.errstate(divide="ignore", invalid="ignore"):
            out[finite] = np.where(smallest > 0.0, singular[:, 0] / smallest, np.inf)
    return out


def inverse_small(matrix):
    """Inverse of an n x n matrix, n <= 3, by the adjugate (numpy, CasADi or sympy)."""
    ops = ops_for(matrix)
    n = matrix.shape[0]
    m = [[matrix[i, j] for j in range(n)] for i in range(n)]
    if n == 1:
        return ops.matrix([[1.0 / m[0][0]]])
    if n == 2:
        det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
        return ops.matrix([[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]])
    if n == 3:
        cof = [
            [
                m[(i + 1) % 3][(j + 1) % 3] * m[(i + 2) % 3][(j + 2) % 3]
                - m[(i + 1) % 3][(j + 2) % 3] * m[(i + 2) % 3][(j + 1) % 3]
                for j in range(3)
            ]
            for i in range(3)
        ]
        det = m[0][0] * cof[0][0] + m[0][1] * cof[0][1] + m[0][2] * cof[0][2]
        return ops.matrix([[cof[j][i] / det for j in range(3)] for i in range(3)])
    raise ValueError(f"inverse_small: {n}x{n} matrix; use solve_small for n > 3")


def solve_small(matrix, rhs):
    """``matrix^-1 rhs``: the adjugate for n <= 3, else the back-end's solve (Householder on
    CasADi, LAPACK on numpy, LU on sympy)."""
    if matrix.shape[0] <= 3:
        return inverse_small(matrix) @ rhs
    return ops_for(matrix).solve(matrix, rhs)


def ldlt_solve(matrix, rhs):
    """Solve ``matrix @ x = rhs`` (n x n symmetric positive definite, n x k) on CasADi SX by
    ``A = L D L^T`` (Golub & Van Loan, Matrix Computations, 4th ed., Alg. 4.1.2), then
    forward, diagonal and backward substitution; reads only the lower triangle."""
    import casadi as ca

    n, columns = matrix.shape[0], rhs.shape[1] if len(rhs.shape) > 1 else 1
    # SX zeros hold the places not yet computed (never read: each entry is written first)
    lower = [[ca.SX(0)] * n for _ in range(n)]
    diagonal = [ca.SX(0)] * n
    for j in range(n):
        diagonal[j] = matrix[j, j] - sum(
            (lower[j][m] * lower[j][m] * diagonal[m] for m in range(j)), ca.SX(0)
        )
        for i in range(j + 1, n):
            lower[i][j] = (
                matrix[i, j] - sum((lower[i][m] * lower[j][m] * diagonal[m] for m in range(j)), ca.SX(0))
            ) / diagonal[j]
    solution = []
    for c in range(columns):
        y: list[ca.SX] = []
        for i in range(n):
            y.append(rhs[i, c] - sum((lower[i][m] * y[m] for m in range(i)), ca.SX(0)))
        x = [ca.SX(0)] * n  # placeholders, each written (from the last) before it is read
        for i in reversed(range(n)):
            x[i] = y[i] / diagonal[i] - sum((lower[m][i] * x[m] for m in range(i + 1, n)), ca.SX(0))
        solution.append(ca.vertcat(*x))
    return ca.horzcat(*solution)


def solve_spd(matrix, rhs):
    """``matrix^-1 rhs`` for a symmetric positive-definite matrix on CasADi SX: the adjugate
    for n <= 3, else :func:`ldlt_solve`."""
    if matrix.shape[0] <= 3:
        return inverse_small(matrix) @ rhs
    return ldlt_solve(matrix, rhs)


def _reflect(rows: list, k: int, columns: int) -> tuple:
    """The Householder reflector ``I - scale v v^T`` (``v = a + sign(a_0) |a| e_0``, scale =
    2 / v^T v) that zeroes column k of ``rows`` (a list of row lists of SX) below row k,
    applied in place to its columns k .. ``columns`` - 1; returns (v, scale)."""
    import casadi as ca

    n = len(rows)
    column = [rows[i][k] for i in range(k, n)]
    norm = ca.sqrt(sum(c * c for c in column))
    v = [column[0] + ca.if_else(column[0] >= 0, norm, -norm)] + column[1:]
    scale = 2.0 / sum(c * c for c in v)
    for j in range(k, columns):
        dot = sum(v[i - k] * rows[i][j] for i in range(k, n)) * scale
        for i in range(k, n):
            rows[i][j] = rows[i][j] - v[i - k] * dot
    return v, scale


def householder_solve(matrix, rhs):
    """Solve ``matrix @ x = rhs`` (n x n, n x k) by Householder QR on CasADi SX; returns (x, R).

    Each reflector ``I - 2 v v^T / (v^T v)`` with ``v = a + sign(a_0) |a| e_0``
    zeroes a column below the diagonal; ``rhs`` is reflected along (never Q).
    """
    import casadi as ca

    n = matrix.shape[0]
    columns = rhs.shape[1] if len(rhs.shape) > 1 else 1
    rows = [[matrix[i, j] for j in range(n)] for i in range(n)]
    y = [[rhs[i, c] for c in range(columns)] for i in range(n)]
    for k in range(n - 1):
        v, scale = _reflect(rows, k, n)
        for c in range(columns):
            dot = sum(v[i - k] * y[i][c] for i in range(k, n)) * scale
            for i in range(k, n):
                y[i][c] = y[i][c] - v[i - k] * dot
    solution = [[ca.SX(0)] * columns for _ in range(n)]  # placeholders, written from the last row
    for c in range(columns):
        for i in reversed(range(n)):
            acc = y[i][c]
            for j in range(i + 1, n):
                acc = acc - rows[i][j] * solution[j][c]
            solution[i][c] = acc / rows[i][i]
    r = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            r[i, j] = rows[i][j]
    return ca.vertcat(*[ca.horzcat(*row) for row in solution]), r


def householder_least_norm(matrix, rhs):
    """The x (n, 1) of least norm with ``matrix @ x = rhs`` on CasADi SX: matrix (m, n),
    m <= n, of full row rank; rhs (m,) or (m, 1).

    ``A^T = Q [R; 0]`` by m Householder reflectors (as :func:`householder_solve`), then
    ``x = Q [R^-T rhs; 0]`` (Golub & Van Loan, Matrix Computations, 4th ed., Sec. 5.6.2).
    """
    import casadi as ca

    m, n = matrix.shape
    t = [[matrix[k, i] for k in range(m)] for i in range(n)]  # A^T, n x m
    reflectors = []
    for k in range(m):
        v, scale = _reflect(t, k, m)
        reflectors.append((k, v, scale))
    z: list[ca.SX] = []
    for i in range(m):  # R^T w = rhs (R^T lower triangular)
        acc = rhs[i]
        for j in range(i):
            acc = acc - t[j][i] * z[j]
        z.append(acc / t[i][i])
    z += [ca.SX(0.0)] * (n - m)
    for k, v, scale in reversed(reflectors):  # x = H_0 ... H_{m-1} [w; 0]
        dot = sum(v[i - k] * z[i] for i in range(k, n)) * scale
        z = z[:k] + [z[i] - v[i - k] * dot for i in range(k, n)]
    return ca.vertcat(*z)


def frobenius_condition(r):
    """||R||_F ||R^-1||_F for an upper-triangular SX R (n x n): cond_2 <= value <= n cond_2."""
    import casadi as ca

    n = r.shape[0]
    inverse = [[ca.SX(0)] * n for _ in range(n)]  # its strict lower triangle is never read
    for j in range(n):
        inverse[j][j] = 1.0 / r[j, j]
        for i in reversed(range(j)):
            acc = sum(r[i, k] * inverse[k][j] for k in range(i + 1, j + 1))
            inverse[i][j] = -acc / r[i, i]
    inv_sq = sum(inverse[i][j] * inverse[i][j] for j in range(n) for i in range(j + 1))
    return ca.sqrt(ca.sumsqr(r) * inv_sq)
