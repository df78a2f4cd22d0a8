"""Private helpers of :mod:`closedchain.control.sampled` (the API): the check of a period
and a delay, the triple integrator's held-input response, the worst spectral radius over
the gain margin, the design rule's one-dimensional search and the companion matrix of a
polynomial."""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import ParameterError
from .outer_loop import TRIPLE_INTEGRATOR_A, TRIPLE_INTEGRATOR_B

#: The loop-gain errors the design is robust to (factors on each channel's input gain).
GAIN_MARGIN = (0.5, 1.5)
_MARGIN_POINTS = np.linspace(GAIN_MARGIN[0], GAIN_MARGIN[1], 5)

#: Grid of the design's one-dimensional searches (then refined by golden section).
_SEARCH_POINTS = 41
_GOLDEN_STEPS = 40


def _argmin(function, upper: float) -> float:
    """argmin of ``function`` on (0, upper]: a grid, then golden section around its best
    point; ``upper`` wherever it is within 1e-12 of the minimum found (the continuous
    design is kept where it is already the best)."""
    grid = upper * np.linspace(1.0 / _SEARCH_POINTS, 1.0, _SEARCH_POINTS)
    values = [function(x) for x in grid]
    best = int(np.argmin(values))
    lo, hi = grid[max(best - 1, 0)] if best else grid[0] * 1e-3, grid[min(best + 1, len(grid) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = function(a), function(b)
    for _ in range(_GOLDEN_STEPS):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = function(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = function(b)
    x, fx = (a, fa) if fa < fb else (b, fb)
    if values[best] < fx:  # the grid's point was better: keep it
        x, fx = grid[best], values[best]
    return upper if function(upper) <= fx + 1e-12 else float(x)


def _companion(coefficients: np.ndarray) -> np.ndarray:
    """The companion matrix of a monic polynomial (its eigenvalues are the roots)."""
    n = len(coefficients) - 1
    matrix = np.zeros((n, n))
    matrix[0] = -coefficients[1:]
    matrix[1:, :-1] = np.eye(n - 1)
    return matrix


def _check(period: float, delay: float) -> None:
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise ParameterError(f"control_period = {period!r}: expected a positive number (s)")
    if not (isinstance(delay, (int, float)) and math.isfinite(delay) and delay >= 0):
        raise ParameterError(f"input_delay = {delay!r}: expected a non-negative number (s)")


@functools.lru_cache(maxsize=256)
def _held_input_response(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^(A s), integral_0^s e^(A r) dr B) of the outer loop's triple integrator (A, B of
    eq. (19): :data:`~.outer_loop.TRIPLE_INTEGRATOR_A`, ``_B``), from the exponential of
    the augmented matrix [[A, B], [0, 0]] s (Van Loan)."""
    size = TRIPLE_INTEGRATOR_A.shape[0]
    augmented = np.zeros((size + 1, size + 1))
    augmented[:size, :size] = TRIPLE_INTEGRATOR_A
    augmented[:size, size:] = TRIPLE_INTEGRATOR_B
    from scipy.linalg import expm  # here, not at import: ~0.3 s that a loop designed

    #                                    for continuous time never needs
    exponential = expm(augmented * seconds)
    exponential.setflags(write=False)  # cached: shared by every caller
    return exponential[:size, :size], exponential[:size, size]


def _worst_radius(zero_gain: np.ndarray, unit_gain: np.ndarray) -> float:
    """Largest spectral radius of ``zero_gain + g (unit_gain - zero_gain)`` over the margin's
    gains g: a loop's transition is affine in its feedback gain, so one batched eigenvalue
    call covers them."""
    stack = zero_gain + _MARGIN_POINTS[:, None, None] * (unit_gain - zero_gain)
    return float(np.max(np.abs(np.linalg.eigvals(stack))))
