"""Numeric evaluation of CasADi functions at low call overhead.

The reference paths (the controller's linearization, the reduced plant's RK4 period and
outputs, the reference's inverse kinematics) evaluate CasADi functions built from the
model once per sample. A plain ``function(numpy, ...)`` call converts every argument to a
CasADi DM and every result back, which costs several times the evaluation itself;
:class:`FastFunction` binds numpy buffers once through CasADi's ``Function.buffer`` API and
only copies values in and out (same numbers: it is the same function, evaluated by
CasADi's virtual machine).
"""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np

__all__ = ["FastFunction"]


class FastFunction:
    """``FastFunction(function)(*arrays) -> tuple of numpy arrays`` (one per output).

    Inputs are flattened column-major (CasADi's order; vectors as they are); outputs come
    back dense with their CasADi shapes, vectors as (n,) and scalars as floats. One set of
    buffers per instance, so a call holds the instance's lock from copying the inputs in to
    copying the outputs out: threads that share it (the threaded sweep's, through the
    reference generator, the controller and the plant) take turns, where unguarded one
    thread's inputs overwrote another's between the copy and the evaluation (wrong rows,
    then cached). Pickles as its CasADi function.
    """

    def __init__(self, function: ca.Function):
        self.function = function
        dense = all(function.sparsity_out(i).is_dense() for i in range(function.n_out()))
        if not dense:
            symbols = [
                ca.MX.sym(function.name_in(i), function.sparsity_in(i)) for i in range(function.n_in())
            ]
            result = function(*symbols)
            outputs = result if isinstance(result, (list, tuple)) else [result]
            function = ca.Function(f"{function.name()}_dense", symbols, [ca.densify(o) for o in outputs])
        self._inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._shapes = [function.size_out(i) for i in range(function.n_out())]
        self._buffer, self._trigger = function.buffer()
        self._lock = threading.Lock()
        for i, array in enumerate(self._inputs):
            # the stub wants a size (the binding takes the view's) and numpy's Buffer (3.12+)
            self._buffer.set_arg(i, memoryview(array))  # type: ignore[call-arg, arg-type]
        for i, array in enumerate(self._outputs):
            self._buffer.set_res(i, memoryview(array))  # type: ignore[call-arg, arg-type]

    def __reduce__(self):
        return (FastFunction, (self.function,))

    def __call__(self, *args) -> tuple:
        values = [np.ravel(np.asarray(value, dtype=float), order="F") for value in args]
        results: list[float | np.ndarray] = []
        with self._lock:
            for target, value in zip(self._inputs, values):
                target[:] = value
            self._trigger()
            for (rows, cols), array in zip(self._shapes, self._outputs):
                if rows * cols == 1:
                    results.append(float(array[0]))
                elif cols == 1:
                    results.append(array.copy())
                else:
                    results.append(array.reshape((rows, cols), order="F").copy())
        return tuple(results)
