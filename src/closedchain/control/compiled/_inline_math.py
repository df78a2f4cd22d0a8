"""Rewrites of CasADi's generated C source that inline its libm calls.

Two pure functions of the generated source, applied to every library that
:func:`._codegen.build_library` compiles (law, step, 3-D arms):

- :func:`inline_min_max`: CasADi's fmax/fmin helpers written as comparisons.
- :func:`inline_trigonometry`: the calls ``sin(x)`` and ``cos(x)`` of CasADi's functions
  replaced by ``cc_sin(x)``/``cc_cos(x)``, ``static inline`` functions defined once in the
  source (:data:`TRIG_SOURCE`). Both share one range reduction, which GCC merges when one
  argument's sine and cosine are both used (they were one ``sincos`` call through the PLT,
  ~26 % of a sweep's summary fold).

The inline sin/cos (FreeBSD msun's algorithm, fdlibm's kernels):

1. Cody-Waite reduction by pi/2: ``n = rint(x 2/pi)``, ``x - n pi/2 = hi + lo`` (a head
   and tail) with pi/2 = P1 + P2 + P3 (53 + 33 + 53 bits, error 2^-141.8). ``r1 = x - n P1``
   is exact in one fma (both are multiples of 2^-52, or of ulp(x) < 1, and the difference
   is below pi/4 + 2^-30); ``n P2`` is exact for ``|n| < 2^20`` (33 + 20 bits); ``hi`` is
   ``r1 - n P2`` rounded and Fast2Sum gives its exact error (r1 is a multiple of
   ulp(n P2), Boldo-Graillat-Muller 2017), to which ``- n P3`` is added. The tail's error
   is below ``|n| 2^-141.8 + 2^-53 |lo|``; the double nearest a multiple of pi/2 in
   ``|x| <= 2^20`` is ``x = 45.553...`` (29 pi/2) with ``|x - n pi/2| = 2^-60.5`` (found
   by enumerating every multiple), so hi + lo keeps a relative error below 2^-70
   everywhere (hi + lo is not renormalised: ``|lo| <= ulp(hi)/2 + |n P3|``, and the
   kernels use the tail to first order). Every product in it is exact or an explicit fma,
   so GCC's contraction (``-ffp-contract``) leaves it alone.
2. Kernels on [-pi/4, pi/4]: ``__kernel_sin(hi, lo, 1)`` and ``__kernel_cos(hi, lo)`` of
   FreeBSD ``lib/msun/src/k_sin.c`` and ``k_cos.c`` (Sun fdlibm 1993): minimax polynomials
   of degree 13 and 14 with their coefficients, the tail's first-order term, and k_cos's
   ``w + (((1 - w) - hz) + (z r - x y))`` correction of ``1 - z/2``.
3. Quadrant ``n mod 4`` picks +-sin or +-cos of ``hi + lo`` (a table of 0/+-1 and an
   fma, exact and branch free); ``sin(x) = x`` for ``|x| < 2^-26``
   (so +-0 and subnormals keep their value and sign, as FreeBSD's s_sin.c).

Beyond ``|x| <= 2^20`` (:data:`TRIG_BOUND`), and for inf and NaN, libm's sin/cos are called
(out of line, in cold helpers), so sin(inf) = NaN as before. Measured against mpmath, the
largest error is 0.80 ulp (so at most 1 ulp from the correctly rounded value; glibc's
is ~0.5), tests/test_compiled_trig.py.
Without FMA hardware (a build without ``-march=native`` or ``-mfma``), ``fma`` is libm's
(exact, slower).
"""

from __future__ import annotations

import re

__all__ = ["TRIG_BOUND", "TRIG_SOURCE", "inline_min_max", "inline_trigonometry"]

#: CasADi's C99 helpers ``casadi_fmax``/``casadi_fmin`` call libm's fmax/fmin, which GCC
#: keeps as calls without -ffinite-math-only (x86's maxsd/minsd do not give C99's answer
#: when an operand is NaN): ~80 calls per step of a compiled loop (the torque clip, the
#: summary fold's worst values). :func:`inline_min_max` writes their C99 semantics out
#: (a NaN operand yields the other one), which compiles to a few inlined instructions.
_MIN_MAX_CALLS = {
    "  return fmax(x, y);": "  return (x > y || y != y) ? x : y;  /* C99 fmax, inlined */",
    "  return fmin(x, y);": "  return (x < y || y != y) ? x : y;  /* C99 fmin, inlined */",
}


def inline_min_max(generated: str) -> str:
    """``generated`` (CasADi's C source) with the bodies of its fmax/fmin helpers written
    as comparisons (see :data:`_MIN_MAX_CALLS`; C99 7.12.12: a NaN operand is treated as
    missing data, the other operand is returned; which zero fmax(+0, -0) returns is
    unspecified there and may differ from libm's). A source without them is returned as
    it is."""
    for call, inline in _MIN_MAX_CALLS.items():
        generated = generated.replace(call, inline)
    return generated


#: |x| (rad) up to which cc_sin/cc_cos use the inline reduction (|n| < 2^20 keeps n P2
#: exact); beyond it, and for inf/NaN, libm's sin/cos.
TRIG_BOUND = 2.0**20

#: The C definitions of cc_sin and cc_cos (see the module docstring), inserted once after
#: ``#include <math.h>``.
TRIG_SOURCE = r"""
/* ---- inline sin/cos (closedchain.control.compiled._inline_math) ----
   Cody-Waite reduction by pi/2 (three-part constant, fma) and the kernels of FreeBSD msun
   k_sin.c / k_cos.c (Sun fdlibm 1993); libm for |x| > 2^20 and for inf/NaN. */
#define CC_TRIG_BOUND 0x1p20
#define CC_INLINE __attribute__((always_inline)) /* GCC would call cc_sincos otherwise */
static __attribute__((noinline, cold)) double cc_sin_libm(double x) { return sin(x); }
static __attribute__((noinline, cold)) double cc_cos_libm(double x) { return cos(x); }

/* __kernel_sin(x, y, 1) of FreeBSD k_sin.c: sin(x + y), |x| <= ~pi/4, y the tail of x. */
static inline CC_INLINE double cc_kernel_sin(double x, double y) {
  const double S1 = -0x1.5555555555549p-3,  /* -1.66666666666666324348e-01 */
               S2 = 0x1.111111110f8a6p-7,   /*  8.33333333332248946124e-03 */
               S3 = -0x1.a01a019c161d5p-13, /* -1.98412698298579493134e-04 */
               S4 = 0x1.71de357b1fe7dp-19,  /*  2.75573137070700676789e-06 */
               S5 = -0x1.ae5e68a2b9cebp-26, /* -2.50507602534068634195e-08 */
               S6 = 0x1.5d93a5acfd57cp-33;  /*  1.58969099521155010221e-10 */
  double z = x * x, w = z * z, v = z * x;
  double r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
  return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

/* __kernel_cos(x, y) of FreeBSD k_cos.c: cos(x + y), |x| <= ~pi/4, y the tail of x. */
static inline CC_INLINE double cc_kernel_cos(double x, double y) {
  const double C1 = 0x1.555555555554cp-5,   /*  4.16666666666666019037e-02 */
               C2 = -0x1.6c16c16c15177p-10, /* -1.38888888888741095749e-03 */
               C3 = 0x1.a01a019cb159p-16,   /*  2.48015872894767294178e-05 */
               C4 = -0x1.27e4f809c52adp-22, /* -2.75573143513906633035e-07 */
               C5 = 0x1.1ee9ebdb4b1c4p-29,  /*  2.08757232129817482790e-09 */
               C6 = -0x1.8fae9be8838d4p-37; /* -1.13596475577881948265e-11 */
  double z = x * x, w = z * z;
  double r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
  double hz = 0.5 * z;
  w = 1.0 - hz;
  return w + (((1.0 - w) - hz) + (z * r - x * y));
}

typedef struct { double sin, cos; } cc_sincos_t;
static const double cc_quadrant[4][2] = {{1.0, 0.0}, {0.0, 1.0}, {-1.0, 0.0}, {0.0, -1.0}};

/* sin and cos of x for |x| <= CC_TRIG_BOUND (branch free; the callers test the bound). */
static inline CC_INLINE cc_sincos_t cc_sincos(double x) {
  const double TWO_OVER_PI = 0x1.45f306dc9c883p-1, SHIFT = 0x1.8p52,
               P1 = 0x1.921fb54442d18p+0,  /* pi/2 to 53 bits */
               P2 = 0x1.1a62633100000p-54, /* the next 33 bits: n * P2 exact for |n| < 2^20 */
               P3 = 0x1.1701b839a2520p-88; /* the next 53 bits */
  union { double d; unsigned long long u; } t;
  double n, r1, hi, lo, s, c;
  unsigned q;
  cc_sincos_t out;
  t.d = fma(x, TWO_OVER_PI, SHIFT);        /* rint(x 2/pi) in the low bits */
  n = t.d - SHIFT;
  q = (unsigned)(t.u & 3u);
  r1 = fma(-n, P1, x);                     /* exact */
  hi = fma(-n, P2, r1);                    /* r1 - n P2 rounded (n P2 is exact) */
  lo = fma(-n, P3, fma(-n, P2, r1 - hi));  /* Fast2Sum's exact error, then - n P3 */
  s = cc_kernel_sin(hi, lo);               /* x - n pi/2 = hi + lo */
  c = cc_kernel_cos(hi, lo);
  /* (sin x, cos x) = (A s + B c, A c - B s) with (A, B) = (1, 0), (0, 1), (-1, 0), (0, -1)
     for q = 0..3: table and fma, exact (one product is +-0), no branch to mispredict */
  out.sin = fma(s, cc_quadrant[q][0], c * cc_quadrant[q][1]);
  out.cos = fma(c, cc_quadrant[q][0], -(s * cc_quadrant[q][1]));
  return out;
}

static inline CC_INLINE double cc_sin(double x) {
  double s = cc_sincos(x).sin, a = fabs(x);
  if (__builtin_expect(!(a <= CC_TRIG_BOUND), 0)) return cc_sin_libm(x);
  return a < 0x1p-26 ? x : s;              /* sin x = x there; keeps -0 */
}

static inline CC_INLINE double cc_cos(double x) {
  double c = cc_sincos(x).cos;
  if (__builtin_expect(!(fabs(x) <= CC_TRIG_BOUND), 0)) return cc_cos_libm(x);
  return c;
}
/* ---- end of inline sin/cos ---- */
"""

#: A call of libm's sin or cos: the name not preceded by an identifier character (so
#: ``asin(``, ``casadi_sin(``, ``sinh(``, ``acos(``, ``cosh(`` stay).
_TRIG_CALL = re.compile(r"(?<![A-Za-z0-9_])(sin|cos)\(")
_MATH_INCLUDE = "#include <math.h>\n"


def inline_trigonometry(generated: str) -> str:
    """``generated`` (CasADi's C source) with its calls ``sin(x)``/``cos(x)`` replaced by
    ``cc_sin(x)``/``cc_cos(x)`` and their definitions (:data:`TRIG_SOURCE`) inserted after
    its ``#include <math.h>``; a source without such calls (or without that include) is
    returned as it is. See the module docstring for the algorithm and its accuracy.

    Parameters
    ----------
    generated : str
        C source from ``casadi.CodeGenerator.dump()``.

    Returns
    -------
    str
    """
    if _MATH_INCLUDE not in generated or not _TRIG_CALL.search(generated):
        return generated
    rewritten = _TRIG_CALL.sub(r"cc_\1(", generated)
    return rewritten.replace(_MATH_INCLUDE, _MATH_INCLUDE + TRIG_SOURCE, 1)
