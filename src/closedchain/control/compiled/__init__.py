"""Compiled control law: CasADi-generated C from the same model definitions.

The numpy path (:class:`~closedchain.control.TrajectoryForceController`) stays
the readable source of truth. This package turns the *same* model functions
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
the compiler version and (for -march=native) the CPU. On the 2-core test
machine a law compiles in ~0.25 s and a 1000-step closed loop in ~0.8 s (-O1
halves the latter but runs ~20 % slower; -O3 gains nothing). Without a C
compiler the same functions run on CasADi's virtual machine (same numbers to
~1e-13; ~8x slower for a rollout, ~100x per call from Python) after a
:class:`CompilationWarning`; without Python or numpy headers the library is
loaded with ``casadi.external`` only (same numbers, ~35 us per call from Python).
Delete the cache folder to reclaim its space (~1 MB per compiled loop).

Layout (private modules, each re-exported here): ``_symbolic`` (the law's
SX graph: linearization, desired joint motion, Householder solve,
conditioning), ``_trig`` (:func:`simplify_trigonometry`), ``_opcount``
(:func:`operation_count`), ``_wrapper`` (the generated CPython wrapper's C
sources), ``_codegen`` (compiler, flags, cache, :class:`Library`, VM fallback,
:func:`build_library`) and ``_law`` (:class:`CompiledLaw`,
:class:`CompiledController`).
"""

from ._codegen import (BACKENDS, DEFAULT_FLAGS, CompilationWarning, Library, build_library,
                       cache_dir)
from ._codegen import (_LOADED, _compiler, _compiler_identity,  # noqa: F401 - tests, benchmark
                       _cpu_identity, _flags)
from ._law import CompiledController, CompiledLaw
from ._opcount import operation_count
from ._symbolic import (FORCE_SIZE, REFERENCE_SIZE, desired_joint_motion, forward_linearization,
                        frobenius_condition, householder_solve, law_expressions, law_function)
from ._trig import simplify_trigonometry

__all__ = [
    "BACKENDS", "CompilationWarning", "CompiledController", "CompiledLaw", "DEFAULT_FLAGS",
    "FORCE_SIZE", "Library", "REFERENCE_SIZE", "build_library", "cache_dir",
    "desired_joint_motion", "forward_linearization", "frobenius_condition", "householder_solve",
    "law_expressions", "law_function", "operation_count", "simplify_trigonometry",
]
