"""Compiled control law: CasADi-generated C from the same model definitions.

The numpy path (:class:`~closedchain.control.TrajectoryForceController`) stays the
readable source of truth. This package turns the *same* symbolic graphs - the model's
constrained dynamics called with CasADi symbols, the controller's derived linearization
(:class:`~closedchain.control.LinearizingFeedback`) and the outer-loop formula - into one
CasADi SX function, for any mechanism,

    law(x (3 n_q), reference) -> (u (n_q), cond_phi)

with ``x = [q, q_dot, tau]`` and ``reference`` the desired third-order outputs with their
first three derivatives, then the internal-force set-point and its rate
(:meth:`~closedchain.control.ChannelReference.vector`, sampled in Python), generates C
from it, compiles it once with the system C compiler into a shared library cached on
disk, and calls it from Python through a small generated CPython extension (about 1 us
per call) or from CasADi graphs via ``casadi.external``. Nothing is typed in twice: if
the model changes, the generated code changes.

What the graph contains (Yun & Kumar 1991, Sections III-IV.B):

1. ``Phi``, the drift ``b`` and the normal coordinates ``z`` of the input-output
   linearization, derived by :func:`~closedchain.control.lie.io_linearize` (forward-mode
   Lie derivatives) from the controller's model;
2. the outer loop ``v`` of every channel, angle errors wrapped (``fmod`` arithmetic, the
   same as numpy's ``%``);
3. ``u = Phi^-1 (v - b)`` by Householder QR (backward stable, like LAPACK's LU:
   agreement ~ cond(Phi) * 1e-16; CasADi's own ``solve`` uses Gram-Schmidt and loses
   ~ cond^2 * 1e-16).

Conditioning output, so callers can detect singularity without an SVD:
``cond_phi = ||Phi||_F ||Phi^-1||_F`` (from the QR factor R), which bounds the 2-norm
condition number used by the reference: ``cond_2 <= cond_phi <= n cond_2``.
:class:`CompiledLaw` raises :class:`~closedchain.errors.SingularConfigurationError`
exactly when the reference would: when ``cond_phi`` exceeds the limit, it decides with
the reference's SVD (rare, slow path). The reference's own singular checks (an arm's
desired pose) happen where the reference is sampled, in Python.

Before code generation the graph is rewritten (:func:`optimize`, one walk over its
instructions; every rule a generic identity of real arithmetic, no model equation
restated): ``sin``/``cos`` of ``acos``/``atan2`` results (and of their sums and
differences) become algebraic (``cos(acos c) = c``, ``sin(acos c) = sqrt((1-c)(1+c))``,
``(sin, cos)(atan2(y, x)) = (y, x) / hypot(x, y)``, the angle-sum formulas:
:func:`simplify_trigonometry` alone; in the plant's step it removes the closure's
inverse-kinematics angles entirely), divisions that share a denominator become one
reciprocal and products, the operands of + and * are put in a canonical order, and
common subexpressions are merged (CasADi ``cse``).

Compilation (:func:`build_library`): ``cc -O2 -march=native`` (override with
``$CLOSEDCHAIN_CFLAGS``; the compiler is ``$CC`` or the first of cc, gcc,
clang), into ``$CLOSEDCHAIN_CACHE_DIR`` or ``$XDG_CACHE_HOME/closedchain`` or
``~/.cache/closedchain``, keyed by a hash of the generated source, the flags,
the compiler version and (for -march=native) the CPU. Without a C compiler the same
functions run on CasADi's virtual machine (same numbers to ~1e-13; ~8x slower for a
rollout, ~100x per call from Python) after a :class:`CompilationWarning`; without
Python or numpy headers the library is loaded with ``casadi.external`` only (same
numbers, ~35 us per call from Python). Delete the cache folder to reclaim its space.

Loops: a :class:`Scan` is a runtime-length loop in C over one library function ``f(acc,
in...) -> (acc_next, out...)`` (every step's outputs, like ``mapaccum``, or the final
accumulator, like ``fold``, but with the length read from the inputs at run time), so
one compilation serves every run length; without the C wrapper it falls back to CasADi's
``mapaccum``/``fold`` built per length.

Layout (private modules, each re-exported here): ``_symbolic`` (the law's SX graph),
``_rewrite`` (:func:`optimize`) and ``_trig`` (its trig rules, :func:`simplify_trigonometry`),
``_opcount`` (:func:`operation_count`), ``_wrapper`` (the generated CPython wrapper's C
sources, :class:`Scan`), ``_codegen`` (compiler, flags, cache, :class:`Library`, VM
fallback, :func:`build_library`, :func:`load_library`, :func:`compiler_info`), ``_law``
(:class:`CompiledLaw`, :class:`CompiledController`) and ``_model_cache`` (:func:`model_key`,
:func:`model_library`: a cache in front of the derivation, keyed by the model's
description, so a second process loads a compiled library without building its graph).
"""

from ._codegen import (
    BACKENDS,
    DEFAULT_FLAGS,
    CompilationWarning,
    Library,
    build_library,
    cache_dir,
    compiler_info,
    load_library,
)
from ._law import CompiledController, CompiledLaw
from ._model_cache import model_key, model_library, source_digest
from ._opcount import operation_count
from ._rewrite import RULES, optimize
from ._failover_law import failover_key, failover_law_function
from ._memory_law import inertial_size, integral_gain_size, memory_law_function, memory_size
from ._symbolic import (
    gain_size,
    law_expressions,
    law_function,
    law_key,
    reference_size,
    symbolic_gains,
    wrap_angle,
)
from ._trig import simplify_trigonometry
from ._wrapper import Scan

__all__ = [
    "BACKENDS",
    "CompilationWarning",
    "CompiledController",
    "CompiledLaw",
    "DEFAULT_FLAGS",
    "Library",
    "RULES",
    "Scan",
    "build_library",
    "cache_dir",
    "compiler_info",
    "failover_key",
    "failover_law_function",
    "gain_size",
    "integral_gain_size",
    "law_expressions",
    "law_function",
    "law_key",
    "load_library",
    "inertial_size",
    "memory_law_function",
    "memory_size",
    "model_key",
    "model_library",
    "operation_count",
    "optimize",
    "reference_size",
    "simplify_trigonometry",
    "source_digest",
    "symbolic_gains",
    "wrap_angle",
]
