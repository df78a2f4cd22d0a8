"""The QP of the 3-D optimal load distribution (private:
:class:`~closedchain.control.baselines3d.OptimalLoadController3D` is the API).

A base class of that controller, whose fields it reads (``torque_limit``,
``wrench_weight``, ``torque_weights``, ``solver``, ``stats``): the QP in qpsolvers' form
(:func:`~.baselines.load_distribution_qp` plus the internal-wrench term of
:mod:`.baselines3d`'s docstring) and its solve at one sample, re-solved with the motion
as a penalty where the equality has no solution within the limits. Units: N m, N, s.
"""

from __future__ import annotations

import numpy as np

from .baselines._qp_solve import solve_timed
from .baselines.optimal import InfeasibleLoadDistributionError, SolverStats, load_distribution_qp


class _LoadQP3D:
    """The load-distribution QP and its solve; the fields are OptimalLoadController3D's."""

    # OptimalLoadController3D's fields, declared for the type checker
    torque_limit: float | tuple | None
    wrench_weight: float
    torque_weights: tuple | None
    solver: str
    stats: SolverStats

    def problem(self, a_matrix, rhs, d_matrix, offset, force_desired, *, soft=False) -> tuple:
        """The QP (P, q, G, h, A_eq, b_eq, lb, ub) as qpsolvers arrays (module docstring):
        :func:`~.baselines.load_distribution_qp` plus ``w_t |D tau + d0 - t_d|^2 / 2``.

        Parameters
        ----------
        a_matrix : array_like, shape (n_third, n_q)
            A of ``y'' = A tau + B``, 1/(kg m) [1/(kg m^2)].
        rhs : array_like, shape (n_third,)
            a_cmd - B, m/s^2 [rad/s^2].
        d_matrix : array_like, shape (n_int, n_q)
            D of ``t = D tau + d0``, 1/m [1].
        offset : array_like, shape (n_int,)
            d0, N [N m].
        force_desired : array_like, shape (n_int,)
            t_d, N [N m].
        soft : bool
            The motion equation as a heavy penalty instead of an equality.

        Returns
        -------
        tuple of ndarray
            (P, q, G, h, A_eq, b_eq, lb, ub) as :func:`~.baselines.load_distribution_qp`
            returns them (A_eq, b_eq None where ``soft``).
        """
        p_matrix, q, g, h, a_eq, b_eq, lb, ub = load_distribution_qp(
            a_matrix,
            rhs,
            d_matrix,
            None,
            None,
            self.torque_limit,
            weights=self.torque_weights,
            soft_motion=soft,
        )
        d_matrix = np.asarray(d_matrix, float)
        p_matrix = p_matrix + self.wrench_weight * d_matrix.T @ d_matrix
        q = q + self.wrench_weight * d_matrix.T @ (np.asarray(offset) - force_desired)
        return p_matrix, q, g, h, a_eq, b_eq, lb, ub

    def solve(self, t: float, a_matrix, rhs, d_matrix, offset, force_desired) -> np.ndarray:
        """Torques of the QP at time t (re-solved with the motion as a penalty where the
        equality has no solution within the limits).

        Parameters
        ----------
        t : float
            s (for the message).
        a_matrix, rhs, d_matrix, offset, force_desired : array_like
            As for :meth:`problem`.

        Returns
        -------
        ndarray, shape (n_q,)
            N m.

        Raises
        ------
        InfeasibleLoadDistributionError
            Neither QP has a solution within the torque limits.
        """
        tau = self._solve_once(a_matrix, rhs, d_matrix, offset, force_desired, soft=False)
        if tau is None:
            self.stats.relaxed += 1
            tau = self._solve_once(a_matrix, rhs, d_matrix, offset, force_desired, soft=True)
            if tau is None:
                raise InfeasibleLoadDistributionError(
                    f"t = {t:.6g} s: the load-distribution QP has no solution within the "
                    f"torque limits {list(np.atleast_1d(self.torque_limit))} N m"  # type: ignore[arg-type]
                )
        return tau

    def _solve_once(self, a_matrix, rhs, d_matrix, offset, force_desired, *, soft):
        def build():
            return self.problem(a_matrix, rhs, d_matrix, offset, force_desired, soft=soft)

        return solve_timed(build, self.solver, self.stats)
