/* Throughput of the operations the generated code is made of, on this CPU (ns per op).
 *
 * Built and run by bench_compiled.py with the compiler and flags of the generated code,
 * plus -fno-tree-vectorize -fno-tree-slp-vectorize -ffp-contract=off (scalar, no FMA:
 * one op per op). Prints "name ns" lines:
 *   arith   scalar add/mul throughput (8 independent chains of each, kept in registers)
 *   loop    the loop of the other lines alone (subtracted by the caller)
 *   div sqrt sin cos sincos atan2 acos fmod   4 independent evaluations per iteration
 *   sincos_inline   cc_sin + cc_cos of one argument, the generated code's inline sin/cos
 *                   (CC_TRIG_HEADER: that C, cut from a library's generated source)
 */
#include <math.h>
#include <stdio.h>
#include <time.h>
#ifdef CC_TRIG_HEADER
#include CC_TRIG_HEADER
#endif

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define N 20000000
volatile double sink;
static double xs[1024], ys[1024];

int main(void) {
  double t, acc, c[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  int i;
  for (i = 0; i < 1024; i++) {
    xs[i] = -3.0 + 6.0 * i / 1024;
    ys[i] = -0.99 + 1.98 * i / 1024;
  }
  {
    double m0 = 1, m1 = 2, m2 = 3, m3 = 4, m4 = 5, m5 = 6, m6 = 7, m7 = 8;
    double s0 = 0, s1 = 1, s2 = 2, s3 = 3, s4 = 4, s5 = 5, s6 = 6, s7 = 7;
    const double f = 0.99999999, e = 1e-9;
    t = now();
    for (i = 0; i < N; i++) {
      m0 *= f; m1 *= f; m2 *= f; m3 *= f; m4 *= f; m5 *= f; m6 *= f; m7 *= f;
      s0 += e; s1 += e; s2 += e; s3 += e; s4 += e; s5 += e; s6 += e; s7 += e;
      __asm__ volatile("" : "+x"(m0), "+x"(m1), "+x"(m2), "+x"(m3), "+x"(s0), "+x"(s1),
                       "+x"(s2), "+x"(s3));
    }
    t = now() - t;
    sink = m0 + m1 + m2 + m3 + m4 + m5 + m6 + m7 + s0 + s1 + s2 + s3 + s4 + s5 + s6 + s7 + c[0];
    printf("arith %.6f\n", t / (16.0 * N) * 1e9);
  }
#define TP(label, expr)                                                                  \
  acc = 0;                                                                               \
  t = now();                                                                             \
  for (i = 0; i < N / 4; i += 4) {                                                       \
    double a, b, r0, r1, r2, r3;                                                         \
    a = xs[i & 1023]; b = ys[i & 1023]; r0 = expr;                                       \
    a = xs[(i + 1) & 1023]; b = ys[(i + 1) & 1023]; r1 = expr;                           \
    a = xs[(i + 2) & 1023]; b = ys[(i + 2) & 1023]; r2 = expr;                           \
    a = xs[(i + 3) & 1023]; b = ys[(i + 3) & 1023]; r3 = expr;                           \
    acc += (r0 + r1) + (r2 + r3);                                                        \
  }                                                                                      \
  t = now() - t;                                                                         \
  sink = acc;                                                                            \
  printf("%s %.6f\n", label, t / (N / 4) * 1e9);
  TP("loop", a)
  TP("div", 1.0 / a)
  TP("sqrt", sqrt(a * a))
  TP("sin", sin(a))
  TP("cos", cos(a))
  TP("sincos", sin(a) + cos(a))
#ifdef CC_TRIG_HEADER
  TP("sincos_inline", cc_sin(a) + cc_cos(a))
#endif
  TP("atan2", atan2(b, a))
  TP("acos", acos(b))
  TP("fmod", fmod(a, 6.283185307179586))
  return 0;
}
