"""One timed QP solve for the load-distribution controllers (private: used by
:mod:`.optimal` and :mod:`closedchain.control._load_qp3d`).

qpsolvers is imported lazily (an optional extra). The times go to a
:class:`~.optimal.SolverStats`: the whole call's (problem set-up included) and the
solver's own, qpsolvers' ``Solution.solve_time`` where the back-end reports it, else the
wall time of ``solve_problem`` itself (:func:`time.perf_counter`): never NaN. Units: s.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ...errors import MissingDependencyError

__all__: list[str] = []


def _qpsolvers():
    try:
        import qpsolvers
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise MissingDependencyError(
            "the optimal load distribution needs qpsolvers and a QP solver: pip install 'qpsolvers[quadprog]'"
        ) from error
    return qpsolvers


def solve_timed(build, solver: str, stats):
    """x (v,) of the QP ``build()`` returns (qpsolvers' P, q, G, h, A_eq, b_eq, lb, ub), or
    None where the solver finds no finite solution; appends the call's and the solver's
    time (s) to ``stats`` (:class:`~.optimal.SolverStats`)."""
    qpsolvers = _qpsolvers()
    start = time.perf_counter()
    problem = qpsolvers.Problem(*build())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = time.perf_counter()
        solution = qpsolvers.solve_problem(problem, solver=solver)
        around = time.perf_counter() - before
    stats.call_time.append(time.perf_counter() - start)
    reported = getattr(solution, "solve_time", None)  # None where the back-end gives none
    finite = isinstance(reported, (int, float)) and math.isfinite(reported)
    stats.solve_time.append(float(reported) if finite else around)  # type: ignore[arg-type]
    if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
        return None
    return np.asarray(solution.x, float)
