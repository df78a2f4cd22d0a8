"""The VM fallback of :mod:`._codegen` (moved here unchanged to keep that module under 400
lines): CasADi functions called from numpy without a compiled library, and the
:class:`~._wrapper.Scan` loops as CasADi's ``mapaccum``/``fold``."""

from __future__ import annotations

from typing import Callable, Sequence

import casadi as ca
import numpy as np

from ...errors import ShapeError
from ._wrapper import Scan


def _vm_fast(function: ca.Function) -> Callable:
    outputs = [function.size_out(i) for i in range(function.n_out())]

    def call(*args):
        values = function(
            *[
                np.asarray(a, dtype=float).reshape(-1, order="C")
                if function.size_in(i)[1] == 1
                else np.asarray(a, dtype=float).reshape(function.size_in(i)[::-1]).T
                for i, a in enumerate(args)
            ]
        )
        values = values if isinstance(values, (list, tuple)) else [values]
        converted = []
        for (rows, cols), value in zip(outputs, values):
            array = np.asarray(value, dtype=float)
            converted.append(
                float(array.reshape(()))
                if rows == cols == 1
                else array.ravel()
                if cols == 1
                else np.ascontiguousarray(array.T)
            )
        return converted[0] if len(converted) == 1 else tuple(converted)

    return call


def _vm_scan(function: ca.Function, keep: bool) -> Callable:
    """A :class:`Scan` without the C wrapper: CasADi's ``mapaccum`` / ``fold`` of
    ``function``, built once per run length (no compilation: it loops over ``function``,
    compiled or not, in CasADi's virtual machine)."""
    built: dict[int, Callable] = {}
    sizes = [function.numel_in(i) for i in range(function.n_in())]

    def call(acc0, *given):
        sequences = [np.asarray(s, dtype=float).reshape(-1, size) for s, size in zip(given, sizes[1:])]
        n = sequences[0].shape[0] if sequences else 0
        if any(s.shape[0] != n for s in sequences):
            raise ShapeError(f"{function.name()} scan: inputs of different sample counts")
        if n == 0:
            acc0 = np.asarray(acc0, dtype=float).ravel().copy()
            if not keep:
                return acc0
            return tuple(np.zeros((0, function.numel_out(i))) for i in range(function.n_out()))
        if n not in built:
            if len(built) > 16:
                built.clear()
            looped = function.mapaccum(f"{function.name()}_scan", n) if keep else function.fold(n)
            built[n] = looped
        values = built[n](np.asarray(acc0, dtype=float).ravel(), *[s.T for s in sequences])
        values = values if isinstance(values, (list, tuple)) else [values]
        if not keep:
            return np.asarray(values[0], dtype=float).ravel()
        return tuple(np.ascontiguousarray(np.asarray(v, dtype=float).T) for v in values)

    return call


def _scans(functions: dict, scans: Sequence[Scan]) -> dict:
    return {scan.name: _vm_scan(functions[scan.function], scan.keep) for scan in scans}
