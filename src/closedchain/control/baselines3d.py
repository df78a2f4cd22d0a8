"""Baselines for a 3-D chain: computed torque with minimum-norm or algebraic force
distribution and a QP load distribution (issue 10), on the channels of
:class:`~.outputs3d.ExtendedSystem3D`.

All three command the acceleration of a second-order error law on every third-order channel
(centre of mass, Gibbs chart of the rotation, self-motion joints),

    a_cmd = y_d'' + Kd (y_d' - y') + Kp (y_d - y)

(default ``Kp = 866.7 1/s^2``, ``Kd = 96.67 1/s``: error poles -10 and -86.67 1/s, the
planar baselines' match of the paper's loop, :mod:`.baselines._common`), through the
channel map ``y'' = A tau + B``, ``t = D tau + d0`` derived from the model's dynamics
(:mod:`._channels3d`). They command torques (held over the control period; see
:meth:`~._baseline3d.Baseline3D.command` for how the 3-D loop carries them):

* :class:`MinimumNormController3D` (``minimum_norm``): ``tau = A^+ (a_cmd - B)``, the
  least-norm torques giving a_cmd (:func:`~.baselines.least_norm_torques`; with
  ``torque_weights`` W, of least ``tau^T W tau``). No force control: the internal wrench
  is whatever ``t = D tau + d0`` results.
* :class:`AlgebraicForceController3D` (``algebraic_force``): ``[A; D] tau = [a_cmd - B;
  t_d - d0]`` solved at each sample (the planar :func:`~.baselines.algebraic_torques`):
  the internal wrench is imposed through the model, ``t = t_d`` at the commanded torque,
  without the paper's force loop and torque integrators. A's rows include the self-motion
  channels, so ``[A; D]`` is square (6 + n_self + n_int = n), the paper's decoupling matrix
  Phi; ``condition_number`` is cond(Phi).
* :class:`OptimalLoadController3D` (``optimal_load``): the QP load distribution of
  task-space inverse dynamics (TSID, Del Prete et al. 2016) and of LASA's dual-arm
  controllers (Salehian, Figueroa & Billard 2018): at each sample

      min_tau  1/2 w_t |D tau + d0 - t_d|^2 + 1/2 tau^T W tau
      s.t.     A tau = a_cmd - B                  (the motion task, an equality)
               -limit <= tau <= limit             (the actuators' limits, bounds)

  the planar :func:`~.baselines.load_distribution_qp` (no band) with the internal-wrench
  tracking term added. The optimum's residual obeys ``w_t |e|^2 + |tau|^2 <= |tau_a|^2``
  for any feasible tau_a (the algebraic distribution ``[A; D] tau_a = [a_cmd - B; t_d -
  d0]`` where it is within the limits), so ``|e| <= |tau_a| / sqrt(w_t)``: with the default
  ``w_t = 1e4 (N m / N)^2``, one hundredth of a newton per N m of torque. Where no torques
  within the limits give a_cmd, the sample is re-solved with the motion equation as a
  heavy penalty (the planar rule, counted in ``stats.relaxed``). Solver: qpsolvers with
  quadprog (Goldfarb-Idnani dual active set, dense); ``stats`` holds the solver's own time
  and the whole call's per sample (:class:`~.baselines.SolverStats`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MissingDependencyError
from ._baseline3d import Baseline3D
from ._channels3d import ChannelValues3D
from ._load_qp3d import _LoadQP3D
from .baselines.computed_torque import algebraic_torques, least_norm_torques, torque_weights
from .baselines.optimal import SolverStats, _qpsolvers
from .baselines._common import positive_option, raise_singular, torque_limits
from .controller import ControlOutput, condition_number
from .reference import ChannelReference

__all__ = [
    "AlgebraicForceController3D",
    "BASELINES_3D",
    "DEFAULT_WRENCH_WEIGHT",
    "MinimumNormController3D",
    "OptimalLoadController3D",
    "make_controller_3d",
]

#: w_t of the QP's internal-wrench term, (N m / N)^2 (module docstring).
DEFAULT_WRENCH_WEIGHT = 1e4


@dataclass(frozen=True, kw_only=True)
class MinimumNormController3D(Baseline3D):
    """Computed torque, minimum-norm distribution: ``tau = W^-1 A^T (A W^-1 A^T)^-1 (a_cmd -
    B)`` (n_q,) N m, W = diag(torque_weights) (default all ones). ``condition_number`` is
    cond(A). Options as in :class:`~._baseline3d.Baseline3D`.

    Attributes
    ----------
    torque_weights : tuple of float
        W's diagonal, one per joint (dimensionless; default all ones).

    Other attributes as in :class:`~._baseline3d.Baseline3D`.
    """

    torque_weights: tuple | None = None

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(
            self, "torque_weights", torque_weights(self.torque_weights, self.system.mechanism.joint_count)
        )

    def torques(self, t: float, x) -> tuple[np.ndarray, ChannelReference, ChannelValues3D, float]:
        """(torques, reference, channel values, cond(A)) at time t and state x.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        torques : ndarray, shape (n_q,)
            N m.
        reference : ChannelReference
            The desired outputs at t.
        values : ChannelValues3D
            The channel map at x.
        cond : float
            cond(A).

        Raises
        ------
        SingularConfigurationError
            cond(A) not below ``cond_limit`` (:meth:`~._baseline3d.Baseline3D.channels`).
        """
        values, cond = self.channels(t, x)
        reference = self.reference(t)
        rhs = self.acceleration_command(reference, values) - values.B
        return least_norm_torques(values.A, rhs, self.torque_weights), reference, values, cond

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at time t and state x.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            Its ``u`` (n_q,) N m/s is the rate that reaches the torque command in one
            control period (:meth:`~._baseline3d.Baseline3D.command`).

        Raises
        ------
        SingularConfigurationError
            cond(A) not below ``cond_limit``.
        """
        x = np.asarray(x, float)
        tau, reference, values, cond = self.torques(t, x)
        return self.command(tau, x, reference, values, cond)


@dataclass(frozen=True, kw_only=True)
class AlgebraicForceController3D(Baseline3D):
    """Computed torque, algebraic force distribution: ``[A; D] tau = [a_cmd - B; t_d - d0]``
    (n_q,) N m (module docstring). ``condition_number`` is cond(Phi), Phi = [A; D] (n_q,
    n_q), checked against ``cond_limit`` (a one-line SingularConfigurationError above it).

    Attributes
    ----------
    See :class:`~._baseline3d.Baseline3D` (this class adds none).
    """

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at time t and state x.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            Its ``u`` (n_q,) N m/s is the rate that reaches the torque command in one
            control period (:meth:`~._baseline3d.Baseline3D.command`).

        Raises
        ------
        SingularConfigurationError
            cond(Phi) not below ``cond_limit``.
        """
        x = np.asarray(x, float)
        values, _ = self.channels(t, x)  # cond(A) <= cond(Phi): A's rows are Phi's
        phi = np.vstack([values.A, values.D])
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            raise_singular(t, "Phi", cond, self.cond_limit, x[self.system.layout.q])
        reference = self.reference(t)
        tau = algebraic_torques(
            phi,
            self.acceleration_command(reference, values) - values.B,
            reference.internal[0] - values.offset,
        )
        return self.command(tau, x, reference, values, cond)


@dataclass(frozen=True, kw_only=True)
class OptimalLoadController3D(_LoadQP3D, Baseline3D):
    """The QP load distribution of the module docstring. ``condition_number`` is cond(A).

    Attributes
    ----------
    torque_limit : float or tuple of float
        N m, one or one per joint (default None: the model's URDF effort limits).
    wrench_weight : float
        w_t, (N m / N)^2.
    torque_weights : tuple of float
        W's diagonal (dimensionless; default all ones).
    solver : str
        A qpsolvers back-end (default "quadprog").
    stats : SolverStats
        Per-sample solver times (s) and the count of relaxed samples.

    Other attributes as in :class:`~._baseline3d.Baseline3D`.

    Raises
    ------
    ParameterError
        A bad torque limit, weight, or option of :class:`~._baseline3d.Baseline3D`.
    MissingDependencyError
        qpsolvers, or the named solver, is not installed.
    """

    torque_limit: float | tuple | None = None
    wrench_weight: float = DEFAULT_WRENCH_WEIGHT
    torque_weights: tuple | None = None
    solver: str = "quadprog"
    stats: SolverStats = field(default_factory=SolverStats, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        mech = self.system.mechanism
        limit = (
            np.concatenate([arm.limits.effort for arm in mech.arms]).tolist()
            if self.torque_limit is None
            else self.torque_limit
        )
        object.__setattr__(self, "torque_limit", torque_limits(limit, mech.joint_count))
        object.__setattr__(
            self, "wrench_weight", positive_option(self.wrench_weight, "wrench_weight", "(N m / N)^2")
        )
        object.__setattr__(self, "torque_weights", torque_weights(self.torque_weights, mech.joint_count))
        qpsolvers = _qpsolvers()
        if self.solver not in qpsolvers.available_solvers:
            raise MissingDependencyError(
                f"solver = {self.solver!r} is not installed for qpsolvers (available: "
                f"{', '.join(qpsolvers.available_solvers) or 'none'}); "
                f"pip install 'qpsolvers[{self.solver}]'"
            )

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at time t and state x.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            Its ``u`` (n_q,) N m/s is the rate that reaches the torque command in one
            control period (:meth:`~._baseline3d.Baseline3D.command`).

        Raises
        ------
        SingularConfigurationError
            cond(A) not below ``cond_limit``.
        """
        x = np.asarray(x, float)
        values, cond = self.channels(t, x)
        reference = self.reference(t)
        rhs = self.acceleration_command(reference, values) - values.B
        tau = self.solve(t, values.A, rhs, values.D, values.offset, reference.internal[0])
        return self.command(tau, x, reference, values, cond)


#: 3-D controller factories by name, each called as ``factory(model, trajectory, **options)``
#: ("paper": :class:`~.controller3d.TrajectoryForceController3D`, built by the scenario).
BASELINES_3D = {
    "minimum_norm": MinimumNormController3D,
    "algebraic_force": AlgebraicForceController3D,
    "optimal_load": OptimalLoadController3D,
}


def make_controller_3d(name: str, model, trajectory, **options):
    """The 3-D baseline ``name`` (a key of :data:`BASELINES_3D`) for ``model`` and
    ``trajectory`` with its keyword ``options``.

    Parameters
    ----------
    name : str
        "minimum_norm", "algebraic_force" or "optimal_load".
    model : Mechanism3D
        The controller's nominal model.
    trajectory : Hold3D or LineTurn3D or Circle3D
        ``sample(t) -> PoseSample3D`` (t in s).
    **options
        The baseline's keyword options (:class:`~._baseline3d.Baseline3D` and its own).

    Returns
    -------
    Baseline3D
        The controller.

    Raises
    ------
    ParameterError
        Another name (or a bad option).
    """
    from ..errors import ParameterError

    if name not in BASELINES_3D:
        raise ParameterError(f"controller = {name!r}: expected one of {', '.join(BASELINES_3D)}")
    return BASELINES_3D[name](model, trajectory, **options)
