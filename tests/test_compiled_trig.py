"""The generated C's inline sin/cos (``_inline_math.inline_trigonometry``) against mpmath.

Every compiled library has CasADi's ``sin(x)``/``cos(x)`` replaced by ``cc_sin``/``cc_cos``
(a Cody-Waite reduction and FreeBSD's k_sin/k_cos kernels). The requirement is at most
1 ulp from the correctly rounded value on ``|x| <= TRIG_BOUND`` (2^20 rad) and libm's
answer beyond it and for inf/NaN. The function is compiled through the project's own path
(:func:`build_library`, a runtime-length scan over the points) at ``-O0`` and at the
production flags (FMA contraction changes the kernels' roundings, not the bound).

The reference: on every point where the compiled value differs from libm's (``math.sin``,
glibc: < 1 ulp, and in practice correctly rounded but for ~1e-6 of arguments) the exact
error against mpmath at 120 bits is measured, and on a random subset of the others. An
error < 1 ulp of the exact value means the result is the correctly rounded value or its
neighbour, the requirement; fdlibm's kernels give ~0.75 ulp, so a lost tail or a wrong
reduction constant (errors of many ulps near multiples of pi/2) fails here.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess

import casadi as ca
import mpmath
import numpy as np
import pytest

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)
from closedchain.control.compiled import DEFAULT_FLAGS, Scan, build_library
from closedchain.control.compiled._inline_math import TRIG_BOUND, TRIG_SOURCE, inline_trigonometry

mpmath.mp.prec = 120  # the exact value to far below an ulp of double (53 bits)
ULP_BOUND = 1.0  # the requirement: at most 1 ulp from the correctly rounded value
PI_2_HEAD = float.fromhex("0x1.921fb54442d18p+0")  # pi/2 to 53 bits
PI_2_NEXT = float.fromhex("0x1.1a62633100000p-54")  # the next 33 bits


@pytest.fixture(scope="module", params=[("-O0",), DEFAULT_FLAGS], ids=["O0", "production"])
def trig(request, tmp_path_factory):
    """``(sin, cos)`` of a float array, from a compiled scan over ``x -> (sin x, cos x)``."""
    acc, x = ca.SX.sym("acc"), ca.SX.sym("x")
    function = ca.Function("trig", [acc, x], [acc, ca.sin(x), ca.cos(x)])
    library = build_library(
        [function],
        backend="c",
        flags=list(request.param),
        directory=tmp_path_factory.mktemp("trig"),
        scans=[Scan("each", "trig")],
    )

    def evaluate(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, s, c = library.fast["each"](np.zeros(1), np.ascontiguousarray(points, dtype=float)[:, None])
        return s.ravel(), c.ravel()

    evaluate.library = library  # type: ignore[attr-defined]
    return evaluate


def _near_multiples(limit: float, neighbours: int) -> np.ndarray:
    """The doubles within ``neighbours`` ulps of every multiple k pi/2, 0 < |k pi/2| <= limit
    (the reduction's hard cases: x - k pi/2 down to 2^-60.5 in this range)."""
    k = np.arange(1.0, math.floor(limit / (math.pi / 2)) + 1)
    k = np.concatenate([k, -k])
    centre = k * PI_2_HEAD + k * PI_2_NEXT  # within an ulp of the nearest double
    points, up, down = [centre], centre, centre
    for _ in range(neighbours):
        up, down = np.nextafter(up, np.inf), np.nextafter(down, -np.inf)
        points += [up, down]
    return np.concatenate(points)


def _point_sets() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(20261222)
    tiny = 10.0 ** rng.uniform(-323, -6, 100_000) * rng.choice([-1.0, 1.0], 100_000)
    return {
        "uniform [-10, 10]": rng.uniform(-10, 10, 400_000),
        "uniform [-1e5, 1e5]": rng.uniform(-1e5, 1e5, 300_000),
        "uniform [-2^20, 2^20]": rng.uniform(-TRIG_BOUND, TRIG_BOUND, 100_000),
        "near k pi/2, |x| <= 1e5": _near_multiples(1e5, 1),
        "near k pi/2, |x| <= 2^20": rng.choice(_near_multiples(TRIG_BOUND, 1), 100_000),
        "29 pi/2 2^j (the closest)": np.array(
            [s * 45.553093477052 * 2.0**j for j in range(15) for s in (1, -1)]
        ),
        "tiny and subnormal": tiny,
    }


def _ulp_error(got: float, exact: mpmath.mpf) -> float:
    """|got - exact| in ulps of the correctly rounded value."""
    rounded = float(exact)
    return float(abs(mpmath.mpf(got) - exact) / np.spacing(abs(rounded))) if rounded != 0.0 else abs(got)


def test_inline_sin_cos_within_one_ulp(trig):
    rng = np.random.default_rng(1)
    worst, differ = {}, {}
    for name, points in _point_sets().items():
        s, c = trig(points)
        libm_s = np.array([math.sin(v) for v in points])
        libm_c = np.array([math.cos(v) for v in points])
        check = np.nonzero((s != libm_s) | (c != libm_c))[0]
        check = np.union1d(check, rng.choice(len(points), min(len(points), 2000), replace=False))
        errors = []
        for i in check:
            x = mpmath.mpf(float(points[i]))
            errors.append(max(_ulp_error(s[i], mpmath.sin(x)), _ulp_error(c[i], mpmath.cos(x))))
        worst[name] = max(errors)
        differ[name] = max(np.mean(s != libm_s), np.mean(c != libm_c))
    assert all(error < ULP_BOUND for error in worst.values()), worst
    # differing from glibc is rare: ~3 % of arguments, by one ulp (fdlibm's 0.75 ulp)
    assert all(fraction < 0.1 for fraction in differ.values()), differ


def test_inline_sin_cos_edge_cases(trig):
    subnormal = np.nextafter(0.0, 1.0)
    bound_up = np.nextafter(TRIG_BOUND, np.inf)
    points = np.array(
        [0.0, -0.0, subnormal, -subnormal, 2.2e-308, -1e-300, 2.0**-27, np.inf, -np.inf, np.nan]
        + [TRIG_BOUND, -TRIG_BOUND, np.nextafter(TRIG_BOUND, 0.0), bound_up, -bound_up, 1e6, 1e22, -1e300]
    )
    s, c = trig(points)
    assert s[0] == 0.0 and not np.signbit(s[0]) and np.signbit(s[1]) and s[1] == 0.0  # sin(+-0) = +-0
    assert np.array_equal(s[2:7], points[2:7]) and np.all(c[:7] == 1.0)  # sin x = x, cos x = 1
    assert np.all(np.isnan(s[7:10])) and np.all(np.isnan(c[7:10]))  # inf, NaN -> NaN (failure flags)
    for i in range(10, 13):  # the bound and inside it: the inline path
        x = mpmath.mpf(float(points[i]))
        assert _ulp_error(s[i], mpmath.sin(x)) < ULP_BOUND and _ulp_error(c[i], mpmath.cos(x)) < ULP_BOUND
    for i in range(13, len(points)):  # beyond it: libm's value exactly
        assert s[i] == math.sin(points[i]) and c[i] == math.cos(points[i]), points[i]


def test_rewrite_replaces_sin_cos_calls_only():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    outputs = [ca.sin(x) * ca.cos(x), ca.asin(y), ca.acos(y), ca.sinh(x), ca.cosh(x), ca.cos(y)]
    generator = ca.CodeGenerator("probe", {"with_header": False})
    generator.add(ca.Function("probe", [x, y], outputs))
    source = generator.dump() + "\ncasadi_real casadi_sin(casadi_real a) { return my_cos(a); }\n"
    rewritten = inline_trigonometry(source)
    assert rewritten.count(TRIG_SOURCE) == 1
    casadi_part = rewritten.replace(TRIG_SOURCE, "")
    assert not re.search(r"(?<![A-Za-z0-9_])(sin|cos)\(", casadi_part)
    assert casadi_part.count("cc_sin(") == 1 and casadi_part.count("cc_cos(") == 2
    for name in ("asin(", "acos(", "sinh(", "cosh(", "casadi_sin(", "my_cos("):
        assert casadi_part.count(name) == source.count(name), name
    trig_free = source.replace("sin(", "tan(").replace("cos(", "tan(")
    assert inline_trigonometry(trig_free) == trig_free  # nothing to inline: unchanged


@pytest.mark.skipif(shutil.which("objdump") is None, reason="needs binutils' objdump")
def test_no_libm_trig_call_on_the_hot_path(trig):
    """libm's sin/cos/sincos are called only from the cold out-of-range helpers."""
    disassembly = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", str(trig.library.path)], capture_output=True, text=True
    ).stdout
    assert "sincos@plt" not in disassembly
    callers = re.findall(r"<(\w+)>:\n(?:[^\n]+\n)*?[^\n]*(?:jmp|call)\s+\w+ <(?:sin|cos)@plt>", disassembly)
    assert set(callers) <= {"cc_sin_libm", "cc_cos_libm"}, callers
