"""Shared pieces of the baseline controllers: PD gains, the channel map, singularity checks.

Every baseline works on the channels of :class:`~closedchain.control.outputs.ExtendedSystem`,
the same as the paper's controller: the *motion* outputs (the object pose, or the joints
of an arm whose grasp fixes it: the paper's theta1, theta2), the *self-motion* joints of
redundant chains, and the *internal* wrench coordinates t (the paper's F_I = F1 - F2).
The desired outputs come from the same :class:`~closedchain.control.reference.ReferenceGenerator`
(Yun & Kumar 1991, Fig. 3: for the paper's five-bar the left arm's inverse kinematics of
the object path). The state is the paper's controller's, ``x = [q, q_dot, tau]`` (all
joints measured; the torque state is not used by the torque-commanding laws).

The channel map (:class:`ChannelMap`): one CasADi function per controller, built from
:func:`closedchain.model.dynamics.chain_dynamics` (never re-derived by hand). At a
state it gives the third-order outputs y (motion, then self-motion) and their rates y',
and, since the accelerations and the grasp wrenches are affine in the torques,

    y'' = A tau + B,          t = E(x_o) w = D tau + d0,

with A = dy''/dtau, B = y''(tau = 0), D = dt/dtau and d0 = t(tau = 0) (CasADi's exact
derivatives of the affine map). For the paper's five-bar these are its eq. (4)
``theta_L'' = A tau + B`` and eq. (6) ``F_I = D tau`` (d0 = 0: massless links).

Fair tuning (the same convergence where it is meaningful). The paper's
position loop is a triple integrator with error poles ``-10`` and
``-86.67 +/- 50j`` (:data:`~closedchain.control.outer_loop.PAPER_POSITION_POLES`).
A computed-torque law commands the acceleration, so each channel's error obeys a
second-order equation ``e'' + Kd e' + Kp e = 0``. The default places its two
poles at ``-10`` and ``-86.67`` (:data:`DEFAULT_PD_POLES`): ``Kp = 866.7 1/s^2``,
``Kd = 96.67 1/s``. It keeps the paper's dominant pole, which sets how fast an
initial error dies (2 % of an initial position error remains after 0.403 s,
against 0.409 s for the paper's loop), and keeps the decay rate of the paper's
fast pair (its real part, -86.67 1/s) as the fast pole. Two other candidates
were rejected: a double pole at -10 (``Kp = 100, Kd = 20``) settles in
0.58 s, slower than the paper; matching the fast pair itself
(``Kp = 10012, Kd = 173.3``) settles in 0.043 s, ten times faster than the
paper, with more torque. The price of matching settling time is
a lower feedback bandwidth: the -3 dB bandwidth of ``(Kd s + Kp) / (s^2 + Kd s
+ Kp)`` is 106 rad/s, against 242 rad/s for the paper's
``(k2 s^2 + k1 s + k0) / (s^3 + k2 s^2 + k1 s + k0)``. So where robustness to
model error is compared, also run ``position_poles=(-86.67+50j, -86.67-50j)``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Callable

import numpy as np

from ..._checks import as_vector
from ...errors import ParameterError, SingularConfigurationError
from ...model.mechanism import Mechanism
from ...trajectories import Trajectory
from ..controller import DEFAULT_COND_LIMIT, ConstantForce, condition_number
from ..outputs import ChannelKind, ExtendedSystem, as_mechanism
from ..reference import ChannelReference, ReferenceGenerator, checked_setpoints
from ._channel_map import ChannelMap, ChannelValues, TorqueGraph, third_order
from ._generic import wrap, wrap_channels

__all__ = [
    "ChannelMap",
    "ChannelValues",
    "DEFAULT_PD_POLES",
    "PAPER_TORQUE_LIMIT",
    "ComputedTorqueBase",
    "TorqueGraph",
    "condition_number",
    "pd_gains",
    "raise_singular",
    "third_order",
    "torque_limits",
    "wrap",
]

#: Poles (1/s) of each channel's error under the computed-torque baselines (see module doc).
DEFAULT_PD_POLES = (-10.0, -86.67)
#: The paper's actuator limit, N m, on every joint (Section IV).
PAPER_TORQUE_LIMIT = 150.0


def pd_gains(poles) -> tuple[float, float]:
    """(Kp 1/s^2, Kd 1/s) so that ``s^2 + Kd s + Kp`` has roots ``poles`` (two, 1/s).

    The poles must have negative real parts and be real or a conjugate pair.

    Parameters
    ----------
    poles : array_like, shape (2,)
        1/s, real or complex.

    Returns
    -------
    kp, kd : float
        1/s^2, the product of the poles, and 1/s, minus their sum.

    Raises
    ------
    ParameterError
        Not two poles, a pole not finite or of real part >= 0, or not a conjugate pair.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (2,):
        raise ParameterError(f"position_poles = {poles.tolist()}: expected two poles (1/s)")
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise ParameterError(
            f"position_poles = {poles.tolist()}: expected two poles with negative real part (1/s)"
        )
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise ParameterError(
            f"position_poles = {poles.tolist()}: expected two real poles or a conjugate pair"
        )
    return float((poles[0] * poles[1]).real), float(-(poles[0] + poles[1]).real)


def raise_singular(t: float, what: str, cond: float, limit: float, q):
    """Raise :class:`SingularConfigurationError` naming t, the joints and cond(what)."""
    raise SingularConfigurationError(
        f"t = {t:.6g} s: {what} is singular at theta = "
        f"({', '.join(f'{a:.6g}' for a in np.asarray(q))}) rad: cond({what}) = {cond:.3g} > "
        f"limit {limit:.3g} (an arm is stretched or folded)"
    )


def positive_option(value, name: str, unit: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise ParameterError(f"{name} = {value!r}: expected a positive number ({unit})")
    return float(value)


def torque_limits(value, joints: int):
    """A torque limit (N m): None, one positive number, or one per joint (a tuple)."""
    if value is None:
        return None
    if np.ndim(value) == 0:
        return positive_option(value, "torque_limit", "N m")
    values = tuple(positive_option(v, "torque_limit", "N m") for v in value)
    if len(values) != joints:
        raise ParameterError(
            f"torque_limit = {list(values)}: expected one number or one per joint ({joints})"
        )
    return values


@dataclass(frozen=True)
class ComputedTorqueBase:
    """Fields and helpers shared by the torque-commanding baselines (frozen).

    Parameters
    ----------
    model : Mechanism or FiveBar
        The controller's nominal model (the paper's FiveBar preset too: a Mechanism after
        init).
    trajectory : Trajectory
        The object's desired motion (``sample(t)``).
    force_setpoint : callable
        t -> (t_d, t_d'), one value per internal coordinate, N [N m] (default the paper's
        (1.0, 1.5) N).
    self_motion_setpoint : callable or sequence of float, optional
        Angles (rad) or a callable t -> (4, n_self) for the self-motion joints (required
        where the chain has them; after init the callable).
    motion, internal_forces : str, optional
        The channels, as for :class:`~closedchain.control.outputs.ExtendedSystem` (after
        init the names it chose).
    position_poles : tuple of float or complex
        The two poles (1/s) of each channel's error, see the module doc (default
        :data:`DEFAULT_PD_POLES`).
    cond_limit : float
        The largest condition number accepted of the matrix a law inverts (and of the
        motion arm's desired tip Jacobian), default 1e6.

    Attributes
    ----------
    system : ExtendedSystem
        The channels of the nominal model (set at init).
    reference : ReferenceGenerator
        The desired outputs, the paper's controller's (set at init).
    channel_map : ChannelMap
        ``y'' = A tau + B``, ``t = D tau + d0`` (set at init).
    kp, kd : float
        The PD gains, 1/s^2 and 1/s (:func:`pd_gains` of ``position_poles``).

    Raises
    ------
    ParameterError
        A trajectory without ``sample``, a force set-point that is not callable, bad
        poles, a cond_limit that is not positive, set-points that do not match the
        channels.
    """

    model: Mechanism  # (a FiveBar too: made a Mechanism at init)
    trajectory: Trajectory
    _: KW_ONLY
    force_setpoint: Callable[[float], tuple] = field(default_factory=ConstantForce)
    self_motion_setpoint: object = None
    motion: str | None = None
    internal_forces: str | None = None
    position_poles: tuple = DEFAULT_PD_POLES
    cond_limit: float = DEFAULT_COND_LIMIT
    system: ExtendedSystem = field(init=False, repr=False, compare=False)
    reference: ReferenceGenerator = field(init=False, repr=False, compare=False)
    channel_map: ChannelMap = field(init=False, repr=False, compare=False)
    kp: float = field(init=False, repr=False, compare=False)
    kd: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        model = as_mechanism(self.model)
        if not callable(getattr(self.trajectory, "sample", None)):
            raise ParameterError(f"trajectory = {self.trajectory!r}: expected an object with sample(t)")
        if not callable(self.force_setpoint):
            raise ParameterError(
                f"force_setpoint = {self.force_setpoint!r}: expected a "
                "ConstantForce or a callable t -> (t_d, t_d')"
            )
        kp, kd = pd_gains(self.position_poles)
        object.__setattr__(
            self,
            "position_poles",
            tuple(complex(p) if complex(p).imag else float(complex(p).real) for p in self.position_poles),
        )
        object.__setattr__(self, "cond_limit", positive_option(self.cond_limit, "cond_limit", "-"))
        # (motion None: ExtendedSystem's default; its field is typed as the value set at init)
        system = ExtendedSystem(model, self.motion, self.internal_forces)  # type: ignore[arg-type]
        setpoint = checked_setpoints(system, self.force_setpoint, self.self_motion_setpoint)
        for name, value in (
            ("model", system.mechanism),
            ("self_motion_setpoint", setpoint),
            ("motion", system.motion),
            ("internal_forces", system.internal_forces),
            ("system", system),
            ("kp", kp),
            ("kd", kd),
            (
                "reference",
                ReferenceGenerator(system, self.trajectory, self.force_setpoint, setpoint, self.cond_limit),
            ),
            ("channel_map", ChannelMap(system)),
        ):
            object.__setattr__(self, name, value)

    @property
    def state_size(self) -> int:
        return self.system.layout.size

    @property
    def angular(self) -> np.ndarray:
        """Which third-order channels are angles (their errors are wrapped)."""
        return np.array([self.system.channels[i].angular for i in self.system.third_order])

    def acceleration_command(self, reference: ChannelReference, values: ChannelValues) -> np.ndarray:
        """a_cmd = y_d'' + Kd (y_d' - y') + Kp e, e = y_d - y (angles wrapped), (n_third,).
        ``reference``: a ChannelReference, or its rows ``third`` (4, n_third) (numpy, or
        four SX columns with ``values`` from :meth:`ChannelMap.symbolic`).

        Parameters
        ----------
        reference : ChannelReference or ndarray, shape (4, n_third)
            The desired outputs (``self.reference.sample(t)``), or their rows y_d .. y_d'''
            (m or rad, per s, s^2, s^3).
        values : ChannelValues
            The channel map at the state.

        Returns
        -------
        ndarray, shape (n_third,)
            m/s^2 or rad/s^2 (SX (n_third, 1) on symbols).
        """
        third: Any = getattr(reference, "third", reference)  # (4, n_third) rows either way
        error = wrap_channels(third[0] - values.y, self.angular)
        return third[2] + self.kd * (third[1] - values.y_dot) + self.kp * error

    def torque_reference_size(self) -> int:
        """Entries of :meth:`torque_graph`'s reference input: ``[y_d .. y_d''' (4 n_third),
        t_d, t_d' (2 n_int), the desired pose, rate and acceleration (3 pose size)]``
        (:meth:`torque_reference`).

        Returns
        -------
        int
            4 n_third + 2 n_int + 3 pose_size.
        """
        system = self.system
        return 4 * len(system.third_order) + 2 * len(system.internal) + 3 * system.mechanism.object.pose_size

    def torque_reference(self, reference: ChannelReference) -> np.ndarray:
        """A sample of the reference generator as :meth:`torque_graph`'s reference input
        (:meth:`torque_reference_size`,).

        Parameters
        ----------
        reference : ChannelReference
            ``self.reference.sample(t)``.

        Returns
        -------
        ndarray, shape (4 n_third + 2 n_int + 3 pose_size,)
            ``reference.vector()`` then the desired pose jet's rows (m [, rad], per s, s^2).
        """
        size = self.system.mechanism.object.pose_size
        return np.concatenate([reference.vector(), np.ravel(reference.sample.pose_jet(size)[0:3])])

    def reference_parts(self, reference) -> tuple[list, object, list]:
        """(the four rows y_d .. y_d''' (n_third each), t_d (n_int), the desired pose jet's
        three rows (pose size each)) of a :meth:`torque_reference` vector (numpy or SX).

        Parameters
        ----------
        reference : ndarray or casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size,)
            A :meth:`torque_reference` vector (SX: a column).

        Returns
        -------
        rows : list of ndarray
            y_d, y_d', y_d'', y_d''', each (n_third,) (m or rad, per s, s^2, s^3).
        force : ndarray, shape (n_int,)
            t_d, N [N m].
        jet : list of ndarray
            The desired pose, rate and acceleration, each (pose_size,).
        """
        system = self.system
        n3, ni = len(system.third_order), len(system.internal)
        size = system.mechanism.object.pose_size
        rows = [reference[k * n3 : (k + 1) * n3] for k in range(4)]
        start = 4 * n3 + 2 * ni
        jet = [reference[start + k * size : start + (k + 1) * size] for k in range(3)]
        return rows, reference[4 * n3 : 4 * n3 + ni], jet

    def torque_graph(self, x, reference) -> TorqueGraph:
        """The law at a CasADi state x (3 n_q, 1) and reference (:meth:`torque_reference_size`,
        1), from the same code as ``evaluate`` (:mod:`._generic`): the graph the compiled
        closed loop runs (:mod:`closedchain.simulation.compiled_torque`). Laws that solve a
        QP have none: NotImplementedError.

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
            [q (rad), q_dot (rad/s), tau (N m)].
        reference : casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size, 1)
            The reference input (:meth:`torque_reference`).

        Returns
        -------
        TorqueGraph
            ``tau`` (n_q, 1) N m, and the blocks whose conditioning the law checks.

        Raises
        ------
        NotImplementedError
            Here, and in the laws without a graph (the QP's).
        """
        raise NotImplementedError(f"{type(self).__name__}: no CasADi graph of its law")

    def force_desired(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(t_d, t_d') (n_int,) at t.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        force : ndarray, shape (n_int,)
            t_d, N [N m].
        rate : ndarray, shape (n_int,)
            t_d', per s.
        """
        n = self.system.count(ChannelKind.INTERNAL)
        force, rate = self.force_setpoint(t)
        return as_vector(force, n, "force set-point"), as_vector(rate, n, "force set-point rate")

    def _state(self, x) -> np.ndarray:
        return as_vector(x, self.state_size, "x")

    def _joints(self, x) -> np.ndarray:
        return x[self.system.layout.q]

    def __call__(self, t: float, x) -> np.ndarray:
        """Torques (n_q,) N m at time t (s) and state x (3 n_q,).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ndarray, shape (n_q,)
            N m (``evaluate(t, x).torque``).
        """
        return self.evaluate(t, x).torque  # type: ignore[attr-defined]  # the subclasses'
