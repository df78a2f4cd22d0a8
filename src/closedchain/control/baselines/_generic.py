"""The few array operations the torque-commanding baselines' laws are written with, for
numpy and CasADi SX alike, so that one law gives the numbers of ``evaluate`` and the graph
of the compiled closed loop (:mod:`closedchain.simulation.compiled_torque`).

On numpy each is the operation the laws always used (``@``, ``np.linalg.solve``,
``lstsq``, ``np.clip``, numpy's ``%`` wrap); on CasADi its graph counterpart (constant
arrays become ``DM``; solves by Householder QR: :mod:`closedchain.model._linalg`).
"""

from __future__ import annotations

import numpy as np

from ...model._ops import is_symbolic, wrap_angle

__all__ = [
    "clip",
    "concat",
    "const",
    "least_norm",
    "matvec",
    "scale_columns",
    "solve",
    "split",
    "vec",
    "vstack",
    "wrap",
    "wrap_channels",
]


def const(value, like):
    """``value`` (a number or numpy array) as an operand next to ``like``: a ``DM`` where
    ``like`` is symbolic (numpy arrays do not mix with SX), else itself."""
    if is_symbolic(like) and not is_symbolic(value):
        import casadi as ca

        return ca.DM(np.asarray(value, float))
    return value


def vec(value):
    """A vector as the back-end holds one: numpy 1-D (raveled), CasADi a column."""
    return value if is_symbolic(value) else np.ravel(value)


def matvec(matrix, vector):
    """``matrix @ vector``: a numpy matrix (constant) or a symbolic one."""
    if is_symbolic(vector) or is_symbolic(matrix):
        import casadi as ca

        return ca.mtimes(const(matrix, vector) if not is_symbolic(matrix) else matrix, vector)
    return matrix @ vector


def concat(vectors):
    """One vector of several (1-D numpy arrays, or SX columns)."""
    if any(is_symbolic(v) for v in vectors):
        import casadi as ca

        return ca.vertcat(*[v if is_symbolic(v) else ca.DM(np.ravel(v)) for v in vectors])
    return np.concatenate([np.ravel(v) for v in vectors])


def vstack(blocks):
    """Matrices stacked by rows (numpy or SX)."""
    if any(is_symbolic(b) for b in blocks):
        import casadi as ca

        return ca.vertcat(*blocks)
    return np.vstack(blocks)


def scale_columns(matrix, scale):
    """``matrix`` with column j times ``scale[j]`` (numpy broadcasting; a diagonal product
    on CasADi)."""
    if is_symbolic(matrix):
        import casadi as ca

        return ca.mtimes(matrix, ca.diag(ca.DM(np.asarray(scale, float))))
    return matrix * scale


def least_norm(matrix, rhs):
    """The least-norm solution of ``matrix x = rhs`` (full row rank): numpy's ``lstsq``
    (SVD), Householder QR of ``matrix^T`` on CasADi."""
    if is_symbolic(matrix) or is_symbolic(rhs):
        from ...model._linalg import householder_least_norm

        return householder_least_norm(matrix, rhs)
    return np.linalg.lstsq(matrix, np.asarray(rhs, float), rcond=None)[0]


def solve(matrix, rhs):
    """``matrix^-1 rhs`` (square): LAPACK on numpy, Householder QR on CasADi."""
    if is_symbolic(matrix) or is_symbolic(rhs):
        import casadi as ca
        from ...model._linalg import householder_solve

        symbolic = matrix if is_symbolic(matrix) else ca.SX(const(matrix, rhs))
        return householder_solve(symbolic, rhs)[0]
    return np.linalg.solve(matrix, rhs)


def clip(value, lower, upper):
    """``np.clip``; ``fmin(fmax(value, lower), upper)`` on CasADi (the same numbers)."""
    if is_symbolic(value):
        import casadi as ca

        return ca.fmin(ca.fmax(value, const(lower, value)), const(upper, value))
    return np.clip(value, lower, upper)


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi) rad: ``(angle + pi) % (2 pi) - pi`` (numpy's floating
    ``%``; on CasADi :func:`closedchain.control.compiled.wrap_angle`, the same arithmetic)."""
    return wrap_angle(angle)


def wrap_channels(error, angular):
    """``error`` (n,) with the entries where ``angular`` (n,) bool is set wrapped."""
    if is_symbolic(error):
        import casadi as ca

        return ca.vertcat(*[wrap(error[k]) if angular[k] else error[k] for k in range(error.shape[0])])
    return np.where(angular, wrap(error), error)


def split(flat, shapes) -> list:
    """The parts of a flat column-major vector (numpy or SX), each (rows, cols) in turn."""
    out, start = [], 0
    for rows, cols in shapes:
        block = flat[start : start + rows * cols]
        if is_symbolic(flat):
            import casadi as ca

            out.append(ca.reshape(block, rows, cols))
        else:
            out.append(block.reshape(cols, rows).T)
        start += rows * cols
    return out
