"""Optimal load distribution by a quadratic program at each sample (baseline 5).

At each control sample, with ``r = a_cmd - B`` (the PD acceleration command of
:mod:`._common` less the drift of ``y'' = A tau + B``; the paper's eq. (4) for its
five-bar), the torques solve

    objective "sum_squares":  min_tau  1/2 tau^T W tau,      W = diag(torque_weights)
    objective "max_abs":      min_(tau, s)  s   (as  1/2 s^2 + 1/2 eps tau^T W tau)
    subject to   A tau = r                              (motion equation)
                 -limit_i <= tau_i <= limit_i           (actuator limits)
                 t_d - dt <= D tau + d0 <= t_d + dt     (internal-force band; eq. (6))
                 -s <= tau_i <= s                       ("max_abs" only)

for any chain: n_q torques, one equation per third-order channel (motion and
self-motion), one band per internal coordinate (the paper's F_I = F1 - F2; N, or N m for
internal moments). The band ``t_d(t) +/- force_tolerance`` stands for "no crushing, no
slipping": squeeze no harder than t_d + dt and no softer than t_d - dt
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
set, dense: exact to rounding on problems of a few variables, a small wheel
with numpy as its only dependency); ``solver`` picks any qpsolvers back-end.
The solver's own time and the whole call's time per sample are recorded in
:attr:`OptimalLoadController.stats`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import ClosedChainError, MissingDependencyError, ParameterError, SingularConfigurationError
from ..controller import ControlOutput
from ._common import PAPER_TORQUE_LIMIT, ComputedTorqueBase, condition_number, raise_singular, torque_limits
from ._qp_solve import _qpsolvers, solve_timed
from .computed_torque import torque_weights

__all__ = [
    "InfeasibleLoadDistributionError",
    "OBJECTIVES",
    "OptimalLoadController",
    "SolverStats",
    "load_distribution_qp",
]

OBJECTIVES = ("sum_squares", "max_abs")
#: Regularisation of the min-max objective (see module doc).
MINIMAX_EPSILON = 1e-8
#: Penalty on the motion equation when it cannot be met, relative to max(W) / |A|^2.
SOFT_MOTION_PENALTY = 1e6


class InfeasibleLoadDistributionError(ClosedChainError, RuntimeError):
    """No torques within the limits keep the interaction force in its band."""


@dataclass
class SolverStats:
    """Per-sample QP timings (mutable; the controller itself is frozen).

    Attributes
    ----------
    solve_time : list of float
        s, the solver's own time per solve: qpsolvers' ``Solution.solve_time``, or where
        the back-end reports none (or NaN) the wall time of its ``solve_problem`` call.
    call_time : list of float
        s, the whole call (problem set-up and qpsolvers' checks included).
    relaxed : int
        Number of samples whose motion equation had to be softened.
    """

    solve_time: list = field(default_factory=list)
    call_time: list = field(default_factory=list)
    relaxed: int = 0

    def reset(self) -> None:
        self.solve_time.clear()
        self.call_time.clear()
        self.relaxed = 0

    def summary(self) -> dict:
        """Number of solves, median / mean / max solver and call time (s), relaxed count.

        Returns
        -------
        dict
            ``solves``, ``relaxed`` and (after a solve) ``solve_median_s``, ``solve_mean_s``,
            ``solve_max_s``, ``call_median_s``, ``call_mean_s``, ``call_max_s`` (s).
        """
        solve, call = np.asarray(self.solve_time), np.asarray(self.call_time)
        if solve.size == 0:
            return {"solves": 0, "relaxed": self.relaxed}
        return {
            "solves": int(solve.size),
            "relaxed": self.relaxed,
            "solve_median_s": float(np.median(solve)),
            "solve_mean_s": float(solve.mean()),
            "solve_max_s": float(solve.max()),
            "call_median_s": float(np.median(call)),
            "call_mean_s": float(call.mean()),
            "call_max_s": float(call.max()),
        }


def load_distribution_qp(
    a_matrix,
    rhs,
    d_matrix,
    force_low,
    force_high,
    torque_limit,
    *,
    weights=None,
    objective="sum_squares",
    soft_motion=False,
):
    """The QP of the module doc as qpsolvers arrays: (P, q, G, h, A_eq, b_eq, lb, ub).

    Variables: tau (n,) and, for "max_abs", s (the last one): v of them, v = n or n + 1.

    Parameters
    ----------
    a_matrix, rhs, d_matrix : array_like, shape (m, n), (m,) and (k, n)
        A (per N m), r = a_cmd - B (m/s^2, rad/s^2) and D (N per N m).
    force_low, force_high : array_like, shape (k,), or None
        Bounds on ``d_matrix tau`` (the band less d0), N [N m]; None: no band.
    torque_limit : float or array_like, shape (n,), or None
        N m (one, or one per joint); None: no bounds.
    weights : array_like, shape (n,), optional
        W's diagonal, 1/(N m)^2 (default ones).
    objective : str
        "sum_squares" or "max_abs".
    soft_motion : bool
        The motion equation goes into the cost with weight rho, not as an equality.

    Returns
    -------
    P, q, G, h, A_eq, b_eq, lb, ub : ndarray or None
        P (v, v), q (v,); G (rows, v), h (rows,): the inequality rows (band, then
        "max_abs"), None without any; A_eq ``[A, 0]`` (m, v), b_eq rhs (m,): None with
        soft_motion; lb, ub (v,) N m (s: 0 to max(limit)): None without torque_limit.
    """
    a_matrix, rhs, d_matrix = (np.asarray(v, float) for v in (a_matrix, rhs, d_matrix))
    joints = a_matrix.shape[1]
    w = np.ones(joints) if weights is None else np.asarray(weights, float)
    minimax = objective == "max_abs"
    n = joints + 1 if minimax else joints
    pad = np.zeros((a_matrix.shape[0], n - joints))
    if minimax:
        p_matrix = np.diag(np.concatenate([MINIMAX_EPSILON * w, [1.0]]))
    else:
        p_matrix = np.diag(w)
    q = np.zeros(n)
    inequality_rows, inequality_rhs = [], []
    if force_low is not None:
        d_full = np.hstack([d_matrix, np.zeros((d_matrix.shape[0], n - joints))])
        inequality_rows += [d_full, -d_full]
        inequality_rhs += [np.asarray(force_high, float), -np.asarray(force_low, float)]
    if minimax:
        eye = np.eye(joints)
        column = -np.ones((joints, 1))
        inequality_rows += [np.hstack([eye, column]), np.hstack([-eye, column])]
        inequality_rhs += [np.zeros(joints), np.zeros(joints)]
    g_matrix = np.vstack(inequality_rows) if inequality_rows else None
    h = np.concatenate(inequality_rhs) if inequality_rows else None
    equality = np.hstack([a_matrix, pad])
    if soft_motion:
        rho = SOFT_MOTION_PENALTY * w.max() / np.linalg.norm(a_matrix, 2) ** 2
        p_matrix = p_matrix + rho * equality.T @ equality
        q = q - rho * equality.T @ rhs
        a_eq, b_eq = None, None
    else:
        a_eq, b_eq = equality, rhs
    if torque_limit is None:  # for "max_abs", -s <= tau_i <= s already gives s >= 0
        lb = ub = None
    else:
        limit = np.broadcast_to(np.asarray(torque_limit, float), (joints,))
        lb = np.concatenate([-limit, [0.0] * (n - joints)])
        ub = np.concatenate([limit, [float(limit.max())] * (n - joints)])
    return p_matrix, q, g_matrix, h, a_eq, b_eq, lb, ub


@dataclass(frozen=True, kw_only=True)
class OptimalLoadController(ComputedTorqueBase):
    """Computed torque whose torques solve a QP at each sample (see the module doc).

    ``condition_number`` is cond(A W^-1/2) (A must have full row rank for the
    equality to be solvable). Other options as in :class:`~._common.ComputedTorqueBase`.

    Parameters
    ----------
    objective : str
        "sum_squares" (default) or "max_abs" (the largest abs(tau_i)).
    torque_limit : float or tuple of float, optional
        N m, one or one per joint, the actuator limit in the constraints (set it to the
        plant's); None: no limit.
    force_tolerance : float or tuple of float, optional
        Half-width(s) of the band about t_d(t): one number for every internal coordinate
        or one per coordinate (N, N m for moments); None: no band. Default 5 N.
    torque_weights : tuple of float, optional
        (n_q,) positive, W = diag(torque_weights) (default all ones).
    solver : str
        A qpsolvers back-end name (default "quadprog").
    stats : SolverStats
        The per-sample solver times.

    Raises
    ------
    ParameterError
        An unknown objective, a bad limit, tolerance or weights, or a bad base option.
    MissingDependencyError
        qpsolvers, or the solver, not installed.
    """

    objective: str = "sum_squares"
    torque_limit: float | tuple | None = PAPER_TORQUE_LIMIT
    force_tolerance: float | tuple | None = 5.0
    torque_weights: tuple | None = None
    solver: str = "quadprog"
    stats: SolverStats = field(default_factory=SolverStats, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        if self.objective not in OBJECTIVES:
            raise ParameterError(f"objective = {self.objective!r}: expected one of {', '.join(OBJECTIVES)}")
        joints = self.system.mechanism.joint_count
        object.__setattr__(self, "torque_limit", torque_limits(self.torque_limit, joints))
        if self.force_tolerance is not None:
            count = self.system.mechanism.internal_count
            tolerance = (
                np.atleast_1d(np.asarray(self.force_tolerance, dtype=float))
                if not isinstance(self.force_tolerance, (str, bytes, bool))
                else np.array([np.nan])
            )
            if tolerance.shape == (1,):
                tolerance = np.full(count, tolerance[0])
            if tolerance.shape != (count,) or not np.all(np.isfinite(tolerance)) or np.any(tolerance < 0):
                raise ParameterError(
                    f"force_tolerance = {self.force_tolerance!r}: expected one "
                    f"non-negative half-width or {count} (N, N m), or None"
                )
            object.__setattr__(self, "force_tolerance", tuple(tolerance.tolist()))
        object.__setattr__(self, "torque_weights", torque_weights(self.torque_weights, joints))
        qpsolvers = _qpsolvers()
        if self.solver not in qpsolvers.available_solvers:
            raise MissingDependencyError(
                f"solver = {self.solver!r} is not installed for qpsolvers (available: "
                f"{', '.join(qpsolvers.available_solvers) or 'none'}); "
                f"pip install 'qpsolvers[{self.solver}]'"
            )

    def band(self, t: float):
        """(t_low, t_high) (n_int,) of the internal-force band at t, or (None, None).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        low, high : ndarray, shape (n_int,), or None
            N [N m]; None without a band.
        """
        if self.force_tolerance is None:
            return None, None
        force_d, _ = self.force_desired(t)
        tolerance = np.asarray(self.force_tolerance)
        return force_d - tolerance, force_d + tolerance

    def solve(self, t: float, a_matrix, rhs, d_matrix, offset=None) -> np.ndarray:
        """Torques (n_q,) N m of the QP for A = a_matrix, r = rhs, D = d_matrix and d0 =
        offset (default zero) at time t.

        Parameters
        ----------
        t : float
            s.
        a_matrix, rhs : ndarray, shape (n_third, n_q) and (n_third,)
            A (per N m) and r (m/s^2 or rad/s^2).
        d_matrix, offset : ndarray, shape (n_int, n_q) and (n_int,)
            D (N per N m) and d0 (N [N m]; optional).

        Returns
        -------
        ndarray, shape (n_q,)
            N m.

        Raises
        ------
        InfeasibleLoadDistributionError
            No torques within the limits keep the internal force in its band (even softened);
            without a band (``force_tolerance=None``), the solver found no solution.
        """
        low, high = self.band(t)
        if low is not None and offset is not None:
            low, high = low - offset, high - offset
        tau = self._solve_once(a_matrix, rhs, d_matrix, low, high, soft=False)
        if tau is None:
            self.stats.relaxed += 1
            tau = self._solve_once(a_matrix, rhs, d_matrix, low, high, soft=True)
            if tau is None:
                low, high = self.band(t)  # limits alone always hold: without a band, the solver failed
                raise InfeasibleLoadDistributionError(
                    f"t = {t:.6g} s: no torques within +/-{self.torque_limit} N m "
                    + (
                        f"keep the internal force in [{low}, {high}]"
                        if low is not None
                        else f"found by {self.solver} (no internal-force band; the motion softened)"
                    )
                )
        return tau[: a_matrix.shape[1]]

    def _solve_once(self, a_matrix, rhs, d_matrix, low, high, *, soft):
        return solve_timed(
            lambda: load_distribution_qp(
                a_matrix,
                rhs,
                d_matrix,
                low,
                high,
                self.torque_limit,
                weights=self.torque_weights,
                objective=self.objective,
                soft_motion=soft,
            ),
            self.solver,
            self.stats,
        )

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (n_q,) N m at time ``t`` (s) and state ``x`` (3 n_q,) (rad, rad/s, N m).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            ``torque`` (n_q,) N m; ``condition_number`` cond(A W^-1/2).

        Raises
        ------
        SingularConfigurationError, InfeasibleLoadDistributionError
            cond(A W^-1/2) not below ``cond_limit`` or D, d0 not finite; :meth:`solve`'s.
        """
        x = self._state(x)
        values = self.channel_map.values(x)
        cond = condition_number(values.A / np.sqrt(np.asarray(self.torque_weights)))
        if not cond < self.cond_limit:
            raise_singular(t, "A", cond, self.cond_limit, self._joints(x))
        for what, part in (("D", values.D), ("d0", values.offset)):
            if not np.all(np.isfinite(part)):
                raise SingularConfigurationError(
                    f"t = {t:.6g} s: {what} is not finite at theta = "
                    f"({', '.join(f'{a:.6g}' for a in self._joints(x))}) rad (the internal-force map "
                    "fails there)"
                )
        reference = self.reference.sample(t)
        rhs = self.acceleration_command(reference, values) - values.B
        tau = self.solve(t, values.A, rhs, values.D, values.offset)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            torque=tau,
            condition_number=cond,
            outputs_desired=reference.third,
        )
