"""Private helpers of :mod:`closedchain.control.sampled`: the design rule's
one-dimensional search and the companion matrix of a polynomial."""

from __future__ import annotations

import math

import numpy as np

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
