"""Optimal load distribution by a quadratic program at each sample (baseline 5).

At each control sample, with ``r = a_cmd - B`` (the PD acceleration command of
:mod:`._common` less the drift of eq. (4)), the torques solve

    objective "sum_squares":  min_tau  1/2 tau^T W tau,      W = diag(torque_weights)
    objective "max_abs":      min_(tau, s)  s   (as  1/2 s^2 + 1/2 eps tau^T W tau)
    subject to   A tau = r                         (motion equation, eq. (4))
                 -limit <= tau_i <= limit          (actuator limits)
                 F_d - dF <= D tau <= F_d + dF     (interaction-force band, eq. (6))
                 -s <= tau_i <= s                  ("max_abs" only)

The band ``F_I,d(t) +/- force_tolerance`` stands for "no crushing, no
slipping": squeeze no harder than F_d + dF and no softer than F_d - dF
(componentwise). Minimising s^2 over s >= 0 is minimising s; the tiny
``eps = 1e-8`` term makes the cost strictly convex (the solver needs it) and
picks, among torques of equal largest magnitude, the least-norm ones; it can
move the optimal s by at most about eps |tau|^2 / (2 s) (1e-5 N m here; measured
against an LP: 1e-11 N m).

When no torques within the limits give ``a_cmd`` (the demand saturates), the
sample is re-solved with the motion equation as a heavy penalty,
``+ rho/2 |A tau - r|^2`` (``rho = 1e6 max(W) / |A|_2^2``), keeping limits and
band: the acceleration closest to the demand that the actuators can give.
Such samples are counted in :attr:`OptimalLoadController.stats`. If even the
limits and band are incompatible the controller raises
:class:`InfeasibleLoadDistributionError`.

Solver: qpsolvers with ``quadprog`` by default (Goldfarb-Idnani dual active
set, dense: exact to rounding on a 4- or 5-variable problem, a small wheel
with numpy as its only dependency); ``solver`` picks any qpsolvers back-end.
The solver's own time and the whole call's time per sample are recorded in
:attr:`OptimalLoadController.stats`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ...errors import ClosedChainError, MissingDependencyError, ParameterError
from ..controller import ControlOutput
from ._common import (PAPER_TORQUE_LIMIT, ComputedTorqueBase, condition_number, positive_option,
                      raise_singular)
from .computed_torque import _weights

__all__ = ["InfeasibleLoadDistributionError", "OBJECTIVES", "OptimalLoadController",
           "SolverStats", "load_distribution_qp"]

OBJECTIVES = ("sum_squares", "max_abs")
#: Regularisation of the min-max objective (see module doc).
MINIMAX_EPSILON = 1e-8
#: Penalty on the motion equation when it cannot be met, relative to max(W) / |A|^2.
SOFT_MOTION_PENALTY = 1e6


class InfeasibleLoadDistributionError(ClosedChainError, RuntimeError):
    """No torques within the limits keep the interaction force in its band."""


def _qpsolvers():
    try:
        import qpsolvers
    except ImportError as error:   # pragma: no cover - depends on the installation
        raise MissingDependencyError(
            "the optimal load distribution needs qpsolvers and a QP solver: "
            "pip install 'qpsolvers[quadprog]'") from error
    return qpsolvers


@dataclass
class SolverStats:
    """Per-sample QP timings (mutable; the controller itself is frozen).

    solve_time: s, the solver's own time per solve (qpsolvers' ``Solution.solve_time``).
    call_time: s, the whole call (problem set-up and qpsolvers' checks included).
    relaxed: number of samples whose motion equation had to be softened.
    """

    solve_time: list = field(default_factory=list)
    call_time: list = field(default_factory=list)
    relaxed: int = 0

    def reset(self) -> None:
        self.solve_time.clear()
        self.call_time.clear()
        self.relaxed = 0

    def summary(self) -> dict:
        """Number of solves, median / mean / max solver and call time (s), relaxed count."""
        solve, call = np.asarray(self.solve_time), np.asarray(self.call_time)
        if solve.size == 0:
            return {"solves": 0, "relaxed": self.relaxed}
        return {"solves": int(solve.size), "relaxed": self.relaxed,
                "solve_median_s": float(np.median(solve)), "solve_mean_s": float(solve.mean()),
                "solve_max_s": float(solve.max()), "call_median_s": float(np.median(call)),
                "call_mean_s": float(call.mean()), "call_max_s": float(call.max())}


def load_distribution_qp(a_matrix, rhs, d_matrix, force_low, force_high, torque_limit, *,
                         weights=(1.0, 1.0, 1.0, 1.0), objective="sum_squares",
                         soft_motion=False):
    """The QP of the module doc as qpsolvers arrays: (P, q, G, h, A_eq, b_eq, lb, ub).

    a_matrix (2, 4), rhs (2,), d_matrix (2, 4), force_low/force_high (2,) N or
    None (no band), torque_limit N m or None. Variables: tau (4,) and, for
    "max_abs", s (the last one). soft_motion: the motion equation goes into the
    cost with weight rho instead of being an equality.
    """
    a_matrix, rhs, d_matrix = (np.asarray(v, float) for v in (a_matrix, rhs, d_matrix))
    w = np.asarray(weights, float)
    minimax = objective == "max_abs"
    n = 5 if minimax else 4
    pad = np.zeros((a_matrix.shape[0], n - 4))
    if minimax:
        p_matrix = np.diag(np.concatenate([MINIMAX_EPSILON * w, [1.0]]))
    else:
        p_matrix = np.diag(w)
    q = np.zeros(n)
    inequality_rows, inequality_rhs = [], []
    if force_low is not None:
        d_full = np.hstack([d_matrix, pad])
        inequality_rows += [d_full, -d_full]
        inequality_rhs += [np.asarray(force_high, float), -np.asarray(force_low, float)]
    if minimax:
        eye = np.eye(4)
        column = -np.ones((4, 1))
        inequality_rows += [np.hstack([eye, column]), np.hstack([-eye, column])]
        inequality_rhs += [np.zeros(4), np.zeros(4)]
    g_matrix = np.vstack(inequality_rows) if inequality_rows else None
    h = np.concatenate(inequality_rhs) if inequality_rows else None
    a_eq = np.hstack([a_matrix, pad])
    if soft_motion:
        rho = SOFT_MOTION_PENALTY * w.max() / np.linalg.norm(a_matrix, 2) ** 2
        p_matrix = p_matrix + rho * a_eq.T @ a_eq
        q = q - rho * a_eq.T @ rhs
        a_eq, b_eq = None, None
    else:
        b_eq = rhs
    if torque_limit is None:      # for "max_abs", -s <= tau_i <= s already gives s >= 0
        lb = ub = None
    else:
        lb = np.concatenate([np.full(4, -torque_limit), [0.0] * (n - 4)])
        ub = np.full(n, float(torque_limit))
    return p_matrix, q, g_matrix, h, a_eq, b_eq, lb, ub


@dataclass(frozen=True, kw_only=True)
class OptimalLoadController(ComputedTorqueBase):
    """Computed torque whose torques solve a QP at each sample (see the module doc).

    objective: "sum_squares" (default) or "max_abs" (the largest |tau_i|).
    torque_limit: N m, the actuator limit in the constraints (set it to the plant's).
    force_tolerance: (2,) N, half-widths of the band about F_I,d(t); None: no band.
    torque_weights: (4,) positive, W = diag(torque_weights).
    solver: a qpsolvers back-end name (default "quadprog").
    ``condition_number`` is cond(A W^-1/2) (A must have full row rank for the
    equality to be solvable). ``stats`` holds the per-sample solver times.
    Other options as in :class:`~._common.ComputedTorqueBase`.
    """

    objective: str = "sum_squares"
    torque_limit: float | None = PAPER_TORQUE_LIMIT
    force_tolerance: tuple | None = (5.0, 5.0)
    torque_weights: tuple = (1.0, 1.0, 1.0, 1.0)
    solver: str = "quadprog"
    stats: SolverStats = field(default_factory=SolverStats, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        if self.objective not in OBJECTIVES:
            raise ParameterError(f"objective = {self.objective!r}: expected one of "
                                 f"{', '.join(OBJECTIVES)}")
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit",
                               positive_option(self.torque_limit, "torque_limit", "N m"))
        if self.force_tolerance is not None:
            tolerance = np.asarray(self.force_tolerance, dtype=float)
            if tolerance.shape != (2,) or not np.all(np.isfinite(tolerance)) or np.any(tolerance < 0):
                raise ParameterError(f"force_tolerance = {self.force_tolerance!r}: expected two "
                                     "non-negative half-widths (N) or None")
            object.__setattr__(self, "force_tolerance", tuple(tolerance.tolist()))
        object.__setattr__(self, "torque_weights", _weights(self.torque_weights))
        qpsolvers = _qpsolvers()
        if self.solver not in qpsolvers.available_solvers:
            raise MissingDependencyError(
                f"solver = {self.solver!r} is not installed for qpsolvers (available: "
                f"{', '.join(qpsolvers.available_solvers) or 'none'}); "
                f"pip install 'qpsolvers[{self.solver}]'")

    def band(self, t: float):
        """(F_low, F_high) (2,) N of the interaction-force band at t, or (None, None)."""
        if self.force_tolerance is None:
            return None, None
        force_d, _ = self.force_desired(t)
        tolerance = np.asarray(self.force_tolerance)
        return force_d - tolerance, force_d + tolerance

    def solve(self, t: float, a_matrix, rhs, d_matrix) -> np.ndarray:
        """Torques (4,) N m of the QP for A = a_matrix, r = rhs, D = d_matrix at time t."""
        low, high = self.band(t)
        tau = self._solve_once(a_matrix, rhs, d_matrix, low, high, soft=False)
        if tau is None:
            self.stats.relaxed += 1
            tau = self._solve_once(a_matrix, rhs, d_matrix, low, high, soft=True)
            if tau is None:
                raise InfeasibleLoadDistributionError(
                    f"t = {t:.6g} s: no torques within +/-{self.torque_limit} N m keep the "
                    f"interaction force in [{low}, {high}] N")
        return tau[:4]

    def _solve_once(self, a_matrix, rhs, d_matrix, low, high, *, soft):
        qpsolvers = _qpsolvers()
        start = time.perf_counter()
        problem = qpsolvers.Problem(*load_distribution_qp(
            a_matrix, rhs, d_matrix, low, high, self.torque_limit, weights=self.torque_weights,
            objective=self.objective, soft_motion=soft))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(problem, solver=self.solver)
        self.stats.call_time.append(time.perf_counter() - start)
        self.stats.solve_time.append(float(getattr(solution, "solve_time", np.nan)))
        if not solution.found or solution.x is None or not np.all(np.isfinite(solution.x)):
            return None
        return np.asarray(solution.x, float)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (4,) N m at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m)."""
        x = self._state(x)
        theta, theta_dot = x[0:2], x[2:4]
        with np.errstate(all="ignore"):
            a_matrix, d_matrix = self.model.A(theta), self.model.D(theta)
        cond = condition_number(a_matrix / np.sqrt(np.asarray(self.torque_weights)))
        if not cond < self.cond_limit or not np.all(np.isfinite(d_matrix)):
            raise_singular(t, "A", cond, self.cond_limit, self.model, theta)
        theta_d, sample = self.joint_reference(t)
        rhs = self.acceleration_command(theta_d, x) - self.model.B(theta, theta_dot)
        tau = self.solve(t, a_matrix, rhs, d_matrix)
        force_d, _ = self.force_desired(t)
        return ControlOutput(sample, force_d, torque=tau, condition_number=cond,
                             theta_desired=theta_d)
