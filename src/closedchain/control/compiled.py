"""Compiled control law: CasADi-generated C from the same model definitions.

The numpy path (:class:`~closedchain.control.TrajectoryForceController`) stays
the readable source of truth. This module turns the *same* model functions
(:class:`~closedchain.model.FiveBar` / :class:`~closedchain.model.TwoLinkArm`
evaluated on CasADi symbols, :func:`~closedchain.control.linearizing.extended_dynamics`,
the :class:`~closedchain.control.OuterLoop` formulas) into one CasADi SX function

    law(x (8), reference (8), force (4)) -> (u (4), cond_phi, cond_gamma)

with ``reference = [p_d, v_d, a_d, j_d]`` (Cartesian object motion, each (2,),
m, m/s, m/s^2, m/s^3) and ``force = [F_d, F_d_dot]`` (N, N/s), generates C
from it, compiles it once with the system C compiler into a shared library
cached on disk, and calls it from Python through a small generated CPython
extension (about 1 us per call) or from CasADi graphs via ``casadi.external``.
Nothing is typed in twice: if the model changes, the generated code changes.

What the graph contains, in order (Yun & Kumar 1991, Sections III-IV.B):

1. the desired joint motion: ``q_d = left_arm.inverse_kinematics(p_d)`` and the
   derivative chain ``v = Gamma q'``, ``a = Gamma q'' + Gamma' q'``,
   ``j = Gamma q''' + 2 Gamma' q'' + Gamma'' q'`` solved with the 2x2 adjugate;
2. ``Phi``, the drift ``b`` and the normal coordinates ``z`` of the input-output
   linearization, derived from ``extended_dynamics(model, x)`` exactly as
   :func:`~closedchain.control.lie.io_linearize` does, except that each
   ``L_f`` is a forward-mode directional derivative (``casadi.jtimes``) instead
   of a full Jacobian times ``f`` (same values, about half the operations);
3. the outer loop ``v`` with the wrapped position error (``fmod`` arithmetic,
   the same as numpy's ``%``);
4. ``u = Phi^-1 (v - b)`` by Householder QR (backward stable, like LAPACK's
   LU: agreement ~ cond(Phi) * 1e-16; CasADi's own ``solve`` uses
   Gram-Schmidt and loses ~ cond^2 * 1e-16).

Conditioning outputs, so callers can detect singularity without an SVD:
``cond_phi = ||Phi||_F ||Phi^-1||_F`` (from the QR factor R), which bounds the
2-norm condition number used by the reference: ``cond_2 <= cond_phi <= 4 cond_2``;
``cond_gamma``, the exact 2-norm condition number of the desired left-arm
Jacobian (2x2 closed form). :class:`CompiledLaw` raises
:class:`~closedchain.errors.SingularConfigurationError` exactly when the
reference would: when ``cond_phi`` exceeds the limit, it decides with the
reference's numpy ``cond`` (rare, slow path).

Before code generation the graph is simplified (:func:`simplify_trigonometry`):
common subexpressions are merged (CasADi ``cse``) and ``sin``/``cos`` of
``acos``/``atan2`` results (and of their sums and differences) are replaced by
the algebraic identities ``cos(acos c) = c``, ``sin(acos c) = sqrt((1-c)(1+c))``,
``(sin, cos)(atan2(y, x)) = (y, x) / hypot(x, y)`` and the angle-sum formulas.
That is a generic rewrite of whatever graph the model produces (no model
equation is restated); it removes the right arm's closure angles from the law
and the plant entirely (they only ever enter through sines and cosines).

Compilation (:func:`build_library`): ``cc -O2 -march=native`` (override with
``$CLOSEDCHAIN_CFLAGS``; the compiler is ``$CC`` or the first of cc, gcc,
clang), into ``$CLOSEDCHAIN_CACHE_DIR`` or ``$XDG_CACHE_HOME/closedchain`` or
``~/.cache/closedchain``, keyed by a hash of the generated source, the flags,
the compiler version and (for -march=native) the CPU. A law compiles in about
0.3 s, a 1000-step closed loop in about 0.5 s. Without a C compiler the same
functions run on CasADi's virtual machine (same numbers, ~10x slower) after a
:class:`CompilationWarning`; without Python headers the library is loaded with
``casadi.external`` only (same numbers, a few us more per call).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from .._checks import as_vector
from ..errors import ParameterError, ShapeError, SingularConfigurationError
from ..model import FiveBar
from ..model.fivebar import _inv2
from .controller import (DEFAULT_COND_LIMIT, ConstantForce, ControlOutput,
                         TrajectoryForceController)
from .linearizing import STATE_SIZE, LinearizingFeedback, extended_dynamics
from .outer_loop import OuterLoop

__all__ = [
    "CompilationWarning", "CompiledController", "CompiledLaw", "Library", "build_library",
    "cache_dir", "law_function", "operation_count", "simplify_trigonometry",
]

REFERENCE_SIZE = 8   # [p_d, v_d, a_d, j_d], each (2,)
FORCE_SIZE = 4       # [F_d, F_d_dot], each (2,)
DEFAULT_FLAGS = ("-O2", "-march=native")
#: Flags always added: position-independent code, only the API exported (so
#: the generated helpers inline), math that never sets errno (sqrt inlines).
_BASE_FLAGS = ("-shared", "-fPIC", "-fvisibility=hidden", "-DGCC_HASCLASSVISIBILITY",
               "-fno-math-errno")
BACKENDS = ("auto", "c", "vm")


class CompilationWarning(UserWarning):
    """The compiled path is unavailable (no C compiler or headers); a slower fallback is used."""


# ============================================================ symbolic graph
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
    """The control law as a CasADi SX function (see the module docstring).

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


# ----------------------------------------------------------- trig rewriting
_UNARY = {ca.OP_SIN, ca.OP_COS}


@dataclass
class _Node:
    """Provenance of a rewritten value: the op that made it and its argument nodes."""

    value: ca.SX
    op: int = -1
    args: tuple = ()
    constant: float | None = None


def simplify_trigonometry(function: ca.Function) -> ca.Function:
    """Rewrite an SX function with sin/cos of inverse trig results made algebraic.

    Rules (each exact in real arithmetic; ``c`` in [-1, 1] where ``acos`` is real):
    ``cos(acos c) = c``, ``sin(acos c) = sqrt((1 - c)(1 + c))``,
    ``sin(atan2(y, x)) = y / r``, ``cos(atan2(y, x)) = x / r`` with r = sqrt(x^2 + y^2),
    ``sin(-a) = -sin a``, and the angle-sum formulas for ``a +- b`` when both
    sides are themselves algebraic. Everything else is copied op by op, then
    common subexpressions are merged again. Inputs, outputs and their names
    are those of ``function``.
    """
    inputs = [ca.SX.sym(function.name_in(i), function.sparsity_in(i))
              for i in range(function.n_in())]
    outputs = [ca.SX(function.sparsity_out(i)) for i in range(function.n_out())]
    work: list[_Node | None] = [None] * function.sz_w()
    memo: dict[int, tuple] = {}

    def algebraic(node: _Node) -> bool:
        if node.op in (ca.OP_ACOS, ca.OP_ATAN2):
            return True
        if node.op == ca.OP_NEG:
            return algebraic(node.args[0])
        if node.op in (ca.OP_ADD, ca.OP_SUB):
            return algebraic(node.args[0]) and algebraic(node.args[1])
        return False

    def sincos(node: _Node) -> tuple:
        key = node.value.element_hash()     # node address: kept alive by the memo entry
        if key in memo:
            return memo[key][1]
        op, args = node.op, node.args
        if op == ca.OP_ACOS:
            c = args[0].value
            result = (ca.sqrt((1.0 - c) * (1.0 + c)), c)
        elif op == ca.OP_ATAN2:
            y, x = args[0].value, args[1].value
            inv_r = 1.0 / ca.sqrt(x * x + y * y)
            result = (y * inv_r, x * inv_r)
        elif op == ca.OP_NEG and algebraic(node):
            s, c = sincos(args[0])
            result = (-s, c)
        elif op in (ca.OP_ADD, ca.OP_SUB) and algebraic(node):
            (sa, ca_), (sb, cb) = sincos(args[0]), sincos(args[1])
            if op == ca.OP_ADD:
                result = (sa * cb + ca_ * sb, ca_ * cb - sa * sb)
            else:
                result = (sa * cb - ca_ * sb, ca_ * cb + sa * sb)
        else:
            result = (ca.sin(node.value), ca.cos(node.value))
        memo[key] = (node.value, result)
        return result

    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        i_in, i_out = function.instruction_input(k), function.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = _Node(inputs[i_in[0]].nz[i_in[1]])
        elif op == ca.OP_OUTPUT:
            outputs[i_out[0]].nz[i_out[1]] = work[i_in[0]].value
        elif op == ca.OP_CONST:
            value = function.instruction_constant(k)
            work[i_out[0]] = _Node(ca.SX(value), op, (), value)
        else:
            args = tuple(work[i] for i in i_in)
            if op in _UNARY and (algebraic(args[0]) or args[0].op in (ca.OP_ACOS, ca.OP_ATAN2)):
                s, c = sincos(args[0])
                work[i_out[0]] = _Node(s if op == ca.OP_SIN else c)
            elif len(args) == 1:
                work[i_out[0]] = _Node(ca.SX.unary(op, args[0].value), op, args)
            elif len(args) == 2:
                work[i_out[0]] = _Node(ca.SX.binary(op, args[0].value, args[1].value), op, args)
            else:  # pragma: no cover - SX functions have no other instruction kinds
                raise ValueError(f"simplify_trigonometry: unsupported instruction {op}")
            if (op == ca.OP_MUL and args[0].constant is not None
                    and abs(args[0].constant) == 1.0):   # +-1 * a, as elbow_sign * acos(.)
                inner = args[1]
                work[i_out[0]] = (_Node(work[i_out[0]].value, inner.op, inner.args)
                                  if args[0].constant == 1.0 else
                                  _Node(work[i_out[0]].value, ca.OP_NEG, (inner,)))
    names_in = [function.name_in(i) for i in range(function.n_in())]
    names_out = [function.name_out(i) for i in range(function.n_out())]
    return ca.Function(function.name(), inputs, outputs, names_in, names_out, {"cse": True})


# ---------------------------------------------------------- operation count
_ARITHMETIC = {"ADD", "SUB", "MUL", "DIV", "NEG", "SQ", "TWICE", "INV", "FABS", "FMIN", "FMAX"}
_TRANSCENDENTAL = {"SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN", "ATAN2", "SQRT", "EXP", "LOG",
                   "POW", "CONSTPOW", "FMOD", "HYPOT", "SINH", "COSH", "TANH", "ERF"}
_LOGIC = {"LT", "LE", "EQ", "NE", "NOT", "AND", "OR", "IF_ELSE_ZERO", "SIGN"}


@functools.cache
def _op_names() -> dict[int, str]:
    names: dict[int, str] = {}
    for attribute in sorted(dir(ca)):
        if attribute.startswith("OP_"):
            names.setdefault(getattr(ca, attribute), attribute[3:])
    return names


def operation_count(function: ca.Function) -> dict:
    """Operations of an SX function by kind: {'arithmetic', 'division', 'transcendental', ...}.

    ``by_op`` has every op name and count; ``arithmetic`` counts + - * / neg sq
    fabs fmin fmax (divisions also separately as ``division``); ``transcendental``
    counts sin cos atan2 acos sqrt fmod ...; ``logic`` comparisons and selects;
    inputs, outputs and constants are not operations.
    """
    names = _op_names()
    by_op: dict[str, int] = {}
    for k in range(function.n_instructions()):
        name = names.get(function.instruction_id(k), str(function.instruction_id(k)))
        by_op[name] = by_op.get(name, 0) + 1
    count = {
        "arithmetic": sum(v for k, v in by_op.items() if k in _ARITHMETIC),
        "division": by_op.get("DIV", 0) + by_op.get("INV", 0),
        "transcendental": sum(v for k, v in by_op.items() if k in _TRANSCENDENTAL),
        "logic": sum(v for k, v in by_op.items() if k in _LOGIC),
        "other": sum(v for k, v in by_op.items()
                     if k not in _ARITHMETIC | _TRANSCENDENTAL | _LOGIC
                     and k not in ("INPUT", "OUTPUT", "CONST")),
    }
    count["by_op"] = dict(sorted(by_op.items(), key=lambda item: -item[1]))
    return count


# ============================================================ compilation
def cache_dir() -> Path:
    """Folder of compiled libraries: $CLOSEDCHAIN_CACHE_DIR, $XDG_CACHE_HOME/closedchain or ~/.cache/closedchain."""
    if os.environ.get("CLOSEDCHAIN_CACHE_DIR"):
        return Path(os.environ["CLOSEDCHAIN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "closedchain"


def _compiler() -> str | None:
    for candidate in filter(None, (os.environ.get("CC"), "cc", "gcc", "clang")):
        path = shutil.which(shlex.split(candidate)[0]) if candidate.strip() else None
        if path:
            return candidate if os.environ.get("CC") == candidate else path
    return None


@functools.cache
def _compiler_identity(compiler: str) -> str:
    try:
        return subprocess.run([*shlex.split(compiler), "--version"], capture_output=True,
                              text=True, timeout=30).stdout.splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError):
        return compiler


@functools.cache
def _cpu_identity() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
        lines = [line for line in text.splitlines() if line.startswith(("model name", "flags"))]
        return "\n".join(dict.fromkeys(lines))
    except OSError:
        return platform.processor() or platform.machine()


def _flags() -> tuple[str, ...]:
    return tuple(shlex.split(os.environ["CLOSEDCHAIN_CFLAGS"])) if os.environ.get(
        "CLOSEDCHAIN_CFLAGS") else DEFAULT_FLAGS


@dataclass(frozen=True)
class _Binding:
    """How the CPython wrapper calls one generated function."""

    name: str
    inputs: tuple[tuple[int, int], ...]    # (rows, columns) per input
    outputs: tuple[tuple[int, int], ...]
    sz_arg: int
    sz_res: int
    sz_iw: int
    sz_w: int
    release_gil: bool


_WRAPPER_HEAD = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
"""

_WRAPPER_COMMON = r"""
/* ---- CPython bindings generated by closedchain.control.compiled ---- */
static PyObject* cc_shape_error = NULL;

static const double* cc_input(PyObject* obj, Py_ssize_t n, PyObject** keep,
                              const char* fname, int index) {
  PyArrayObject* a;
  *keep = NULL;
  if (PyArray_Check(obj) && PyArray_TYPE((PyArrayObject*)obj) == NPY_DOUBLE
      && PyArray_IS_C_CONTIGUOUS((PyArrayObject*)obj)) {
    a = (PyArrayObject*)obj;
  } else {
    a = (PyArrayObject*)PyArray_FROMANY(obj, NPY_DOUBLE, 0, 0, NPY_ARRAY_IN_ARRAY);
    if (!a) return NULL;
    *keep = (PyObject*)a;
  }
  if (PyArray_SIZE(a) != n) {
    PyErr_Format(cc_shape_error ? cc_shape_error : PyExc_ValueError,
                 "%s: argument %d has %zd values, expected %zd", fname, index,
                 (Py_ssize_t)PyArray_SIZE(a), n);
    Py_XDECREF(*keep);
    *keep = NULL;
    return NULL;
  }
  return (const double*)PyArray_DATA(a);
}

static PyObject* cc_configure(PyObject* self, PyObject* error) {
  Py_XDECREF(cc_shape_error);
  Py_INCREF(error);
  cc_shape_error = error;
  Py_RETURN_NONE;
}
"""

_WRAPPER_FUNCTION = r"""
static PyObject* cc_py_{name}(PyObject* self, PyObject* const* args, Py_ssize_t nargs) {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int iw_stack[{iw_stack}];
  casadi_real w_stack[{w_stack}];
  casadi_int* iw = iw_stack;
  casadi_real* w = w_stack;
  PyObject* keep[{n_in}] = {{0}};
  PyObject* out[{n_out}] = {{0}};
  PyObject* result = NULL;
  int i, status;
  static const Py_ssize_t in_size[{n_in}] = {{{in_sizes}}};
  static const npy_intp out_rows[{n_out}] = {{{out_rows}}};
  static const npy_intp out_cols[{n_out}] = {{{out_cols}}};
  if (nargs != {n_in}) {{
    PyErr_Format(PyExc_TypeError, "{name}() takes {n_in} arguments (%zd given)", nargs);
    return NULL;
  }}
  for (i = 0; i < {sz_arg}; ++i) arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) res[i] = 0;
  for (i = 0; i < {n_in}; ++i) {{
    arg[i] = cc_input(args[i], in_size[i], &keep[i], "{name}", i);
    if (!arg[i]) goto done;
  }}
  for (i = 0; i < {n_out}; ++i) {{
    npy_intp dims[2];
    if (out_cols[i] == 1) {{ dims[0] = out_rows[i]; out[i] = PyArray_SimpleNew(1, dims, NPY_DOUBLE); }}
    else {{ dims[0] = out_cols[i]; dims[1] = out_rows[i]; out[i] = PyArray_SimpleNew(2, dims, NPY_DOUBLE); }}
    if (!out[i]) goto done;
    res[i] = (casadi_real*)PyArray_DATA((PyArrayObject*)out[i]);
  }}
  if ({heap}) {{
    iw = (casadi_int*)malloc(sizeof(casadi_int) * {sz_iw_1});
    w = (casadi_real*)malloc(sizeof(casadi_real) * {sz_w_1});
    if (!iw || !w) {{ PyErr_NoMemory(); goto done; }}
  }}
  {gil_release}
  status = {name}(arg, res, iw, w, 0);
  {gil_acquire}
  if (status) {{ PyErr_Format(PyExc_RuntimeError, "{name}: generated code returned %d", status); goto done; }}
  if ({n_out} == 1) {{ result = out[0]; out[0] = NULL; }}
  else {{
    result = PyTuple_New({n_out});
    if (!result) goto done;
    for (i = 0; i < {n_out}; ++i) {{
      if (out_rows[i] == 1 && out_cols[i] == 1) {{
        PyTuple_SET_ITEM(result, i, PyFloat_FromDouble(res[i][0]));
      }} else {{ PyTuple_SET_ITEM(result, i, out[i]); out[i] = NULL; }}
    }}
  }}
done:
  if ({heap}) {{ if (iw != iw_stack) free(iw); if (w != w_stack) free(w); }}
  for (i = 0; i < {n_in}; ++i) Py_XDECREF(keep[i]);
  for (i = 0; i < {n_out}; ++i) Py_XDECREF(out[i]);
  return result;
}}
"""

_WRAPPER_MODULE = r"""
static PyMethodDef cc_methods[] = {{
  {{"_configure", (PyCFunction)cc_configure, METH_O, "set the shape error class"}},
{entries}
  {{NULL, NULL, 0, NULL}}
}};

static struct PyModuleDef cc_module = {{PyModuleDef_HEAD_INIT, "{module}", NULL, -1, cc_methods}};

PyMODINIT_FUNC PyInit_{module}(void) {{
  import_array();
  return PyModule_Create(&cc_module);
}}
"""

_STACK_LIMIT = 8192   # work entries kept on the C stack; larger work goes on the heap


def _binding(function: ca.Function) -> _Binding:
    for i in range(function.n_in()):
        if not function.sparsity_in(i).is_dense():
            raise ValueError(f"{function.name()}: input {i} is not dense")
    for i in range(function.n_out()):
        if not function.sparsity_out(i).is_dense():
            raise ValueError(f"{function.name()}: output {i} is not dense")
    return _Binding(
        name=function.name(),
        inputs=tuple(function.size_in(i) for i in range(function.n_in())),
        outputs=tuple(function.size_out(i) for i in range(function.n_out())),
        sz_arg=function.sz_arg(), sz_res=function.sz_res(), sz_iw=function.sz_iw(),
        sz_w=function.sz_w(),
        release_gil=function.n_instructions() > 5000 or function.sz_w() > _STACK_LIMIT
        or not function.is_a("SXFunction"))


def _wrapper_source(bindings: Sequence[_Binding], module: str) -> str:
    parts = [_WRAPPER_COMMON]
    for b in bindings:
        heap = int(b.sz_w > _STACK_LIMIT or b.sz_iw > _STACK_LIMIT)
        parts.append(_WRAPPER_FUNCTION.format(
            name=b.name, sz_arg=max(b.sz_arg, 1), sz_res=max(b.sz_res, 1),
            iw_stack=1 if heap else max(b.sz_iw, 1), w_stack=1 if heap else max(b.sz_w, 1),
            sz_iw_1=max(b.sz_iw, 1), sz_w_1=max(b.sz_w, 1), heap=heap,
            n_in=len(b.inputs), n_out=len(b.outputs),
            in_sizes=", ".join(str(r * c) for r, c in b.inputs),
            out_rows=", ".join(str(r) for r, _ in b.outputs),
            out_cols=", ".join(str(c) for _, c in b.outputs),
            gil_release="Py_BEGIN_ALLOW_THREADS" if b.release_gil else "",
            gil_acquire="Py_END_ALLOW_THREADS" if b.release_gil else ""))
    entries = "\n".join(
        f'  {{"{b.name}", (PyCFunction)(void(*)(void))cc_py_{b.name}, METH_FASTCALL, '
        f'"generated {b.name}"}},' for b in bindings)
    parts.append(_WRAPPER_MODULE.format(entries=entries, module=module))
    return "".join(parts)


@dataclass
class Library:
    """CasADi functions compiled into one shared library, or their VM fallback.

    kind: "c-extension" (CPython wrapper, fastest calls), "c" (library loaded
    with ``casadi.external`` only) or "vm" (CasADi's virtual machine).
    functions: name -> ca.Function (external or the original SX/MX one).
    fast: name -> callable taking numpy arrays and returning numpy arrays
    (outputs of several columns as (columns, rows) arrays, 1x1 outputs as float).
    path: the shared library (None for "vm"). compile_seconds: code
    generation plus compilation this time (0 when found in the cache).
    flags: compiler flags used. message: why a fallback was taken.
    """

    kind: str
    functions: dict
    fast: dict
    path: Path | None = None
    compile_seconds: float = 0.0
    flags: tuple[str, ...] = ()
    message: str = ""
    cached: bool = False


def _vm_fast(function: ca.Function) -> Callable:
    outputs = [function.size_out(i) for i in range(function.n_out())]

    def call(*args):
        values = function(*[np.asarray(a, dtype=float).reshape(-1, order="C")
                            if function.size_in(i)[1] == 1 else
                            np.asarray(a, dtype=float).reshape(function.size_in(i)[::-1]).T
                            for i, a in enumerate(args)])
        values = values if isinstance(values, (list, tuple)) else [values]
        converted = []
        for (rows, cols), value in zip(outputs, values):
            array = np.asarray(value, dtype=float)
            converted.append(float(array.reshape(())) if rows == cols == 1 else
                             array.ravel() if cols == 1 else np.ascontiguousarray(array.T))
        return converted[0] if len(converted) == 1 else tuple(converted)

    return call


def _vm_library(functions: Sequence[ca.Function], message: str) -> Library:
    return Library("vm", {f.name(): f for f in functions},
                   {f.name(): _vm_fast(f) for f in functions}, message=message)


def _load_extension(module: str, path: Path):
    loader = importlib.machinery.ExtensionFileLoader(module, str(path))
    spec = importlib.util.spec_from_file_location(module, str(path), loader=loader)
    extension = importlib.util.module_from_spec(spec)
    loader.exec_module(extension)
    extension._configure(ShapeError)
    return extension


def _compile(compiler: str, flags: Sequence[str], source: Path, target: Path,
             include: Sequence[str]) -> subprocess.CompletedProcess:
    command = [*shlex.split(compiler), *_BASE_FLAGS, *flags,
               *[f"-I{path}" for path in include], str(source), "-o", str(target), "-lm"]
    return subprocess.run(command, capture_output=True, text=True)


_LOADED: dict[Path, Library] = {}


def build_library(functions: Sequence[ca.Function], *, backend: str = "auto",
                  flags: Sequence[str] | None = None, directory: str | os.PathLike | None = None,
                  extension: bool = True) -> Library:
    """Generate C for ``functions``, compile it (or reuse the cache) and load it.

    backend: "auto" (C if a compiler works, else the VM with a
    :class:`CompilationWarning`), "c" (raise if compilation fails) or "vm".
    flags: optimisation flags (default ``$CLOSEDCHAIN_CFLAGS`` or :data:`DEFAULT_FLAGS`).
    directory: cache folder (default :func:`cache_dir`).
    extension: also build the CPython wrapper (needs Python and numpy headers).
    """
    if backend not in BACKENDS:
        raise ParameterError(f"backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    functions = list(functions)
    if backend == "vm":
        return _vm_library(functions, "backend='vm' requested")
    compiler = _compiler()
    if compiler is None:
        message = ("no C compiler found ($CC, cc, gcc, clang): the compiled control law and "
                   "closed loop run on CasADi's virtual machine instead (same numbers, ~10x "
                   "slower); install gcc to compile them")
        if backend == "c":
            raise RuntimeError(message)
        warnings.warn(message, CompilationWarning, stacklevel=2)
        return _vm_library(functions, message)
    flags = tuple(flags) if flags is not None else _flags()
    started = time.perf_counter()
    generator = ca.CodeGenerator("closedchain_generated", {"with_header": False})
    for function in functions:
        generator.add(function)
    generated = generator.dump()
    bindings = [_binding(function) for function in functions]
    identity = "\n".join([generated, compiler, _compiler_identity(compiler), " ".join(flags),
                          " ".join(_BASE_FLAGS), sys.version, np.__version__,
                          _cpu_identity() if any("native" in flag for flag in flags) else ""])
    digest = hashlib.sha256(identity.encode()).hexdigest()[:20]
    module = f"_closedchain_{digest}"
    folder = Path(directory) if directory is not None else cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    attempts = []
    if extension:
        include = [sysconfig.get_paths()["include"], np.get_include()]
        source = _WRAPPER_HEAD + generated + _wrapper_source(bindings, module)
        attempts.append(("c-extension", folder / f"{module}.so", source, include))
    attempts.append(("c", folder / f"{module}_plain.so", generated, []))
    errors = []
    for kind, target, source, include in attempts:
        cached = target.exists()
        if target in _LOADED:
            return _LOADED[target]
        if not cached:
            with tempfile.TemporaryDirectory(dir=folder) as scratch:
                source_path = Path(scratch) / f"{module}.c"
                source_path.write_text(source)
                partial = Path(scratch) / target.name
                process = _compile(compiler, flags, source_path, partial, include)
                if process.returncode != 0:
                    errors.append(f"{kind}: {process.stderr.strip()[-600:]}")
                    continue
                os.replace(partial, target)   # atomic: concurrent builders agree
                shutil.copyfile(source_path, target.with_suffix(".c"))
        elapsed = 0.0 if cached else time.perf_counter() - started
        external = {f.name(): ca.external(f.name(), str(target)) for f in functions}
        if kind == "c-extension":
            loaded = _load_extension(module, target)
            fast = {f.name(): getattr(loaded, f.name()) for f in functions}
        else:
            fast = {f.name(): _vm_fast(external[f.name()]) for f in functions}
        library = Library(kind, external, fast, target, elapsed, flags,
                          "; ".join(errors), cached)
        if errors and kind == "c":
            warnings.warn("the CPython wrapper did not compile (Python or numpy headers "
                          "missing?); calls go through casadi.external (slower): "
                          + errors[-1], CompilationWarning, stacklevel=2)
        _LOADED[target] = library
        return library
    message = "compilation failed: " + " | ".join(errors)
    if backend == "c":
        raise RuntimeError(message)
    warnings.warn(message + "; using CasADi's virtual machine", CompilationWarning, stacklevel=2)
    return _vm_library(functions, message)


# ============================================================ public classes
def _reference_vector(sample) -> np.ndarray:
    return np.concatenate([sample.position, sample.velocity, sample.acceleration, sample.jerk])


@dataclass(frozen=True)
class CompiledLaw:
    """The compiled control law u(x, reference, force) of the controller's nominal ``model``.

    ``law(x, reference, force)`` returns u (4,) N m/s for x (8,) (rad, rad/s,
    N m), reference (8,) = [p_d, v_d, a_d, j_d] and force (4,) = [F_d, dF_d/dt];
    it raises :class:`SingularConfigurationError` where the reference
    controller would (cond(Phi) >= ``cond_limit``, also for the desired
    left-arm Jacobian) and on a non-finite result. :meth:`evaluate` returns
    ``(u, cond_phi, cond_gamma)`` unchecked (see the module docstring).

    backend: "auto", "c" or "vm" (see :func:`build_library`); flags: compiler flags.
    """

    model: FiveBar
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    cond_limit: float = DEFAULT_COND_LIMIT
    backend: str = "auto"
    flags: tuple[str, ...] | None = None
    function: ca.Function = field(init=False, repr=False, compare=False)
    library: Library = field(init=False, repr=False, compare=False)
    _fast: Callable = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        function = law_function(self.model, self.outer_loop)
        library = build_library([function], backend=self.backend, flags=self.flags)
        object.__setattr__(self, "library", library)
        object.__setattr__(self, "function", library.functions["law"])
        object.__setattr__(self, "_fast", library.fast["law"])

    @property
    def kind(self) -> str:
        """"c-extension", "c" or "vm" (see :class:`Library`)."""
        return self.library.kind

    def evaluate(self, x, reference, force) -> tuple[np.ndarray, float, float]:
        """(u (4,), cond_phi, cond_gamma) without any check (inputs are not validated)."""
        return self._fast(x, reference, force)

    def __call__(self, x, reference, force) -> np.ndarray:
        u, cond_phi, cond_gamma = self._fast(x, reference, force)
        limit = self.cond_limit
        if cond_phi < limit and cond_gamma < limit:
            return u
        return self._slow_check(x, reference, u, cond_phi, cond_gamma)

    def _slow_check(self, x, reference, u, cond_phi, cond_gamma) -> np.ndarray:
        """The reference's decision where the cheap bounds do not settle it."""
        x = as_vector(x, STATE_SIZE, "x")
        reference = as_vector(reference, REFERENCE_SIZE, "reference")
        phi = _linearization(self.model).Phi(x)
        cond = float(np.linalg.cond(phi))
        if not cond < self.cond_limit:
            raise SingularConfigurationError(
                f"decoupling matrix Phi is singular at theta_L = ({x[0]:.6g}, {x[1]:.6g}) rad: "
                f"cond(Phi) = {cond:.3g} > limit {self.cond_limit:.3g} (an arm is stretched "
                "or folded)")
        self.model.left_arm.inverse_kinematics_derivatives(   # raises like the reference
            reference[0:2], reference[2:4], reference[4:6], reference[6:8],
            cond_limit=self.cond_limit)
        if not np.all(np.isfinite(u)):
            raise SingularConfigurationError(f"compiled control law gave u = {u.tolist()}")
        return u


@functools.lru_cache(maxsize=16)
def _linearization(model: FiveBar) -> LinearizingFeedback:
    return LinearizingFeedback(model)


@dataclass(frozen=True)
class CompiledController:
    """Drop-in compiled twin of :class:`TrajectoryForceController`: ``controller(t, x)``, ``evaluate``.

    The trajectory and force set-point are sampled in Python at ``t``; the law
    is compiled. Where the cheap conditioning bounds flag a problem the
    reference controller itself is evaluated, so errors (and their messages)
    are the reference's. Build from a controller with :meth:`from_controller`.
    """

    model: FiveBar
    trajectory: object
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: Callable = field(default_factory=ConstantForce)
    cond_limit: float = DEFAULT_COND_LIMIT
    backend: str = "auto"
    law: CompiledLaw = field(init=False, repr=False, compare=False)
    reference_controller: TrajectoryForceController = field(init=False, repr=False,
                                                            compare=False)

    def __post_init__(self):
        object.__setattr__(self, "law", CompiledLaw(self.model, self.outer_loop,
                                                    self.cond_limit, self.backend))
        object.__setattr__(self, "reference_controller", TrajectoryForceController(
            self.model, self.trajectory, self.outer_loop, self.force_setpoint,
            self.cond_limit))

    @classmethod
    def from_controller(cls, controller: TrajectoryForceController, *,
                        backend: str = "auto") -> "CompiledController":
        return cls(controller.model, controller.trajectory, controller.outer_loop,
                   controller.force_setpoint, controller.cond_limit, backend)

    def inputs(self, t: float) -> tuple[np.ndarray, np.ndarray, object, np.ndarray]:
        """(reference (8,), force (4,), the trajectory sample, F_d (2,)) at time ``t`` (s)."""
        sample = self.trajectory.sample(t)
        force_d, force_d_dot = (np.asarray(f, dtype=float) for f in self.force_setpoint(t))
        return (_reference_vector(sample), np.concatenate([force_d, force_d_dot]), sample,
                force_d)

    def _checked(self, t: float, x, reference, force) -> tuple[np.ndarray, float]:
        u, cond_phi, cond_gamma = self.law.evaluate(x, reference, force)
        if not (cond_phi < self.cond_limit and cond_gamma < self.cond_limit):
            self.reference_controller.evaluate(t, x)     # raises the reference's error
            if not np.all(np.isfinite(u)):
                raise SingularConfigurationError(
                    f"t = {t:.6g} s: compiled law gave u = {u.tolist()}")
        return u, cond_phi

    def evaluate(self, t: float, x) -> ControlOutput:
        """The :class:`~closedchain.control.Controller` protocol, for :func:`closedchain.simulate`.

        ``condition_number`` is the bound ``||Phi||_F ||Phi^-1||_F`` (between
        cond_2(Phi) and 4 cond_2(Phi)); v, z and theta_desired are not reported.
        """
        reference, force, sample, force_d = self.inputs(t)
        u, cond_phi = self._checked(t, x, reference, force)
        return ControlOutput(sample, force_d, u=u, condition_number=cond_phi)

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (4,) N m/s at time t (s) and state x (8,)."""
        reference, force, _, _ = self.inputs(t)
        return self._checked(t, x, reference, force)[0]
