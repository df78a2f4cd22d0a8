"""The online squeeze's QP internals (private: :mod:`closedchain.control.friction` is the
API).

The qpsolvers import, the set-point's rate from the differentiated KKT system of the
active constraints (:func:`kkt_rate`) and the least-violation re-solve of an infeasible
sample (a slack per inequality row, weighted by :data:`SLACK_WEIGHT`); the QP itself is
built by :func:`~closedchain.control.friction.squeeze_data_function`. Units: N, N m, s.
"""

from __future__ import annotations

import numpy as np

from ..errors import MissingDependencyError, ParameterError

#: Weight of the squared slacks (per N^2) relative to the largest entry of P in the
#: least-violation re-solve of an infeasible sample.
SLACK_WEIGHT = 1e4
#: Dual values below this (relative) count as inactive constraints.
ACTIVE_TOLERANCE = 1e-9
#: Rows within this (relative) of their bound touch it.
PRIMAL_TOLERANCE = 1e-9


def _qpsolvers():
    try:
        import qpsolvers
    except ImportError as error:  # pragma: no cover - depends on the installation
        raise MissingDependencyError(
            "the online squeeze needs qpsolvers and a QP solver: pip install 'qpsolvers[quadprog]'"
        ) from error
    return qpsolvers


def kkt_rate(data: dict, x: np.ndarray, z: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """x' of the QP solution x (duals z of G x <= h, y of A x = b) from the data's time
    derivatives (keys P, q, G, h, [A, b] and d-prefixed): the differentiated KKT system of
    the active constraints (:mod:`.friction`'s docstring); None where the active set is degenerate
    (a row on its bound with a zero multiplier, more active rows than unknowns, or
    dependent ones: the rate is one-sided and the multipliers may not be unique)."""
    n = len(x)
    g, h = data["G"], data["h"]
    scale = float(np.abs(z).max()) if len(z) else 0.0
    active = z > ACTIVE_TOLERANCE * max(1.0, scale)
    touching = np.abs(g @ x - h) <= PRIMAL_TOLERANCE * (1.0 + np.abs(h))
    if np.any(touching & ~active):
        return None  # weakly active rows: the rate is one-sided
    if "A" in data:
        a_matrix = np.vstack([g[active], data["A"]])
        da_matrix = np.vstack([data["dG"][active], data["dA"]])
        db = np.concatenate([data["dh"][active], data["db"]])
        duals = np.concatenate([z[active], y])
    else:
        a_matrix, da_matrix, db, duals = g[active], data["dG"][active], data["dh"][active], z[active]
    m = len(a_matrix)
    if m > n:
        return None  # more active rows than unknowns
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = data["P"], a_matrix.T, a_matrix
    rhs = np.concatenate([-data["dq"] - data["dP"] @ x - da_matrix.T @ duals, db - da_matrix @ x])
    try:
        return np.linalg.solve(kkt, rhs)[:n]
    except np.linalg.LinAlgError:  # dependent active rows
        return None


def _least_violation(data: dict, qpsolvers, solver: str):
    """(t, t', slacks (rows,)) of the QP with a slack per inequality row
    (:mod:`.friction`'s docstring), solved by qpsolvers' ``solver``."""
    n, rows = data["P"].shape[0], len(data["h"])
    weight = SLACK_WEIGHT * max(1.0, float(np.max(np.abs(data["P"]))))
    eye = np.eye(rows)
    relaxed = {
        "P": np.block([[data["P"], np.zeros((n, rows))], [np.zeros((rows, n)), weight * eye]]),
        "q": np.concatenate([data["q"], np.zeros(rows)]),
        "G": np.block([[data["G"], -eye], [np.zeros((rows, n)), -eye]]),
        "h": np.concatenate([data["h"], np.zeros(rows)]),
        "dP": np.zeros((n + rows, n + rows)),
        "dq": np.concatenate([data["dq"], np.zeros(rows)]),
        "dG": np.block([[data["dG"], np.zeros((rows, rows))], [np.zeros((rows, n + rows))]]),
        "dh": np.concatenate([data["dh"], np.zeros(rows)]),
    }
    relaxed["dP"][:n, :n] = data["dP"]
    if "A" in data:
        pad = np.zeros((len(data["A"]), rows))
        relaxed.update(
            A=np.hstack([data["A"], pad]), b=data["b"], dA=np.hstack([data["dA"], pad]), db=data["db"]
        )
    solution = qpsolvers.solve_problem(
        qpsolvers.Problem(
            relaxed["P"], relaxed["q"], relaxed["G"], relaxed["h"], relaxed.get("A"), relaxed.get("b")
        ),
        solver=solver,
    )
    if not solution.found:  # only the moment equalities can be inconsistent
        raise ParameterError(
            "friction: the grasp moments cannot all be zero for this chain (point contacts on rigid grasps)"
        )
    x = solution.x
    rate = kkt_rate(relaxed, x, solution.z, solution.y if "A" in data else np.zeros(0))
    return x[:n], None if rate is None else rate[:n], np.maximum(x[n:], 0.0)
