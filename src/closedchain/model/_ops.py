"""Array back-ends so that each model equation is written once.

The model functions are written with the operations below, so the same code
gives numbers (numpy), CasADi symbolic graphs (for the controller's Lie
derivatives and for code generation) and sympy expressions (for checking the
paper's printed closed forms). :func:`ops_for` picks the back-end from the
type of the arguments. CasADi and sympy are imported only when such an
argument is actually passed.
"""

from __future__ import annotations

import functools
import sys

import numpy as np


class NumpyOps:
    """Plain floating-point evaluation; vectors are 1-D arrays of shape (n,)."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    arccos = staticmethod(np.arccos)
    arctan2 = staticmethod(np.arctan2)

    @staticmethod
    def matrix(rows):
        return np.array(rows, dtype=float)

    @staticmethod
    def vector(items):
        return np.array(items, dtype=float)

    @staticmethod
    def hstack(blocks):
        return np.hstack(blocks)

    @staticmethod
    def vstack(blocks):
        return np.vstack(blocks)

    @staticmethod
    def concat(vectors):
        """One vector from several (1-D arrays or scalars)."""
        return np.concatenate([np.atleast_1d(v) for v in vectors])

    @staticmethod
    def zeros(rows, cols=None):
        return np.zeros(rows) if cols is None else np.zeros((rows, cols))

    @staticmethod
    def solve(matrix, rhs):
        return np.linalg.solve(matrix, rhs)

    @staticmethod
    def fabs(value):
        return np.abs(value)

    @staticmethod
    def fmin(a, b):
        """The smaller of two values, NaN where either is (``np.minimum``; two floats
        without the ufunc's call)."""
        if isinstance(a, float) and isinstance(b, float):
            return a if a < b or a != a else b
        return np.minimum(a, b)


class CasadiOps:
    """CasADi SX/MX graphs; vectors are column matrices of shape (n, 1)."""

    def __init__(self):
        import casadi

        self._ca = casadi
        self.sin = casadi.sin
        self.cos = casadi.cos
        self.sqrt = casadi.sqrt
        self.arccos = casadi.acos
        self.arctan2 = casadi.atan2

    def matrix(self, rows):
        return self._ca.SX(self._ca.vertcat(*[self._ca.horzcat(*row) for row in rows]))

    def vector(self, items):
        return self._ca.SX(self._ca.vertcat(*items))

    def hstack(self, blocks):
        return self._ca.horzcat(*blocks)

    def vstack(self, blocks):
        return self._ca.vertcat(*blocks)

    def concat(self, vectors):
        return self._ca.vertcat(*vectors)

    def zeros(self, rows, cols=None):
        return self._ca.SX(rows, 1 if cols is None else cols)

    def solve(self, matrix, rhs):
        """Householder QR solve written out in the graph (see :func:`._linalg.householder_solve`)."""
        from ._linalg import householder_solve

        return householder_solve(matrix, rhs)[0]

    def fabs(self, value):
        return self._ca.fabs(value)

    def fmin(self, a, b):
        return self._ca.fmin(a, b)


class SympyOps:
    """sympy expressions; vectors are column ``Matrix`` objects of shape (n, 1)."""

    def __init__(self):
        import sympy

        self._sp = sympy
        self.sin = sympy.sin
        self.cos = sympy.cos
        self.sqrt = sympy.sqrt
        self.arccos = sympy.acos
        self.arctan2 = sympy.atan2

    def matrix(self, rows):
        return self._sp.Matrix(rows)

    def vector(self, items):
        return self._sp.Matrix(items)

    def hstack(self, blocks):
        return self._sp.Matrix.hstack(*blocks)

    def vstack(self, blocks):
        return self._sp.Matrix.vstack(*blocks)

    def concat(self, vectors):
        return self._sp.Matrix.vstack(
            *[v if isinstance(v, self._sp.MatrixBase) else self._sp.Matrix([v]) for v in vectors]
        )

    def zeros(self, rows, cols=None):
        return self._sp.zeros(rows, 1 if cols is None else cols)

    def solve(self, matrix, rhs):
        return matrix.LUsolve(rhs)

    def fabs(self, value):
        return self._sp.Abs(value)

    def fmin(self, a, b):
        return self._sp.Min(a, b)


NUMPY = NumpyOps()


@functools.cache
def _casadi_ops() -> CasadiOps:
    return CasadiOps()


@functools.cache
def _sympy_ops() -> SympyOps:
    return SympyOps()


def _is_casadi(value) -> bool:
    casadi = sys.modules.get("casadi")
    return casadi is not None and isinstance(value, (casadi.SX, casadi.MX))


def _is_sympy(value) -> bool:
    sympy = sys.modules.get("sympy")
    return sympy is not None and isinstance(value, (sympy.Basic, sympy.MatrixBase))


def is_symbolic(value) -> bool:
    """True for CasADi SX/MX and sympy objects (no shape checks apply to them)."""
    return _is_casadi(value) or _is_sympy(value)


def ops_for(*values):
    """Back-end for the given arguments: CasADi, sympy or numpy (the default)."""
    for value in values:
        items = value if isinstance(value, (tuple, list)) else (value,)
        for item in items:
            if _is_casadi(item):
                return _casadi_ops()
            if _is_sympy(item):
                return _sympy_ops()
    return NUMPY


def wrap_angle(angle):
    """Angle(s) wrapped to [-pi, pi) rad: ``(angle + pi) % (2 pi) - pi`` with numpy's
    floating ``%`` (numbers or arrays); on a CasADi SX the same arithmetic (``fmod``, then
    the sign fix numpy's ``%`` applies), so the compiled laws wrap exactly as the numpy ones.
    The one wrap of the project's angle errors (the controllers', the baselines', the
    engines' chart angles)."""
    if _is_casadi(angle):
        import casadi as ca

        rest = ca.fmod(angle + np.pi, 2.0 * np.pi)
        return ca.if_else(rest < 0, rest + 2.0 * np.pi, rest) - np.pi
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
