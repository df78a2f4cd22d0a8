"""FastFunction shared by threads (the threaded sweep shares the reference generator's, the
controller's and the plant's evaluators): every call returns its own inputs' values.

Without the instance's lock one thread's inputs overwrote another's between the copy into
the shared buffers and the evaluation (a review reproduced wrong sweep rows that were then
cached); here the interpreter switches threads every microsecond to make that likely.
"""

from __future__ import annotations

import contextlib
import sys
import threading

import casadi as ca
import numpy as np
import pytest

from closedchain.model._numeric import FastFunction


def _function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("f", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[2] ** 2 + x[0]), ca.dot(x, x)])


def _hammer(fast: FastFunction, inputs: np.ndarray, expected: list, wrong: list) -> None:
    for _ in range(20):
        for x, (vector, scalar) in zip(inputs, expected):
            got_vector, got_scalar = fast(x)
            if not (np.array_equal(got_vector, vector) and got_scalar == scalar):
                wrong.append(x)


def _wrong_calls(fast: FastFunction) -> int:
    """Wrong results of two threads sharing ``fast``, each with its own 100 inputs (the
    expected values from CasADi's own evaluation of the same function: bit for bit, the
    same virtual machine)."""
    rng = np.random.default_rng(0)
    function = fast.function
    sets = [rng.normal(size=(100, 3)) + 10.0 * k for k in range(2)]
    expected = [
        [(np.asarray(function(x)[0]).ravel(), float(function(x)[1])) for x in inputs] for inputs in sets
    ]
    wrong: list = []
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=_hammer, args=(fast, s, e, wrong)) for s, e in zip(sets, expected)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)
    return len(wrong)


def test_threads_sharing_a_fast_function_get_their_own_values():
    assert _wrong_calls(FastFunction(_function())) == 0


def test_without_the_lock_the_shared_buffers_mix_the_threads_inputs():
    """The check above can fail: with the lock replaced by a no-op the threads' inputs mix
    (the race is timing-dependent, so this asserts only that it was seen in a few tries)."""
    for _ in range(5):
        unguarded = FastFunction(_function())
        unguarded._lock = contextlib.nullcontext()  # type: ignore[assignment]
        if _wrong_calls(unguarded):
            return
    pytest.fail("no mixed result in 5 tries without the lock: the race test cannot fail")
