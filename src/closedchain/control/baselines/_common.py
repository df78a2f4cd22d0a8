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
from typing import Any, Callable, NamedTuple

import casadi as ca
import numpy as np

from ..._checks import as_vector
from ...errors import ParameterError, SingularConfigurationError
from ...model._numeric import FastFunction
from ...model.internal import internal_matrix
from ...model.mechanism import Mechanism
from ...trajectories import Trajectory
from ..controller import DEFAULT_COND_LIMIT, ConstantForce, condition_number
from ..outputs import ChannelKind, ExtendedSystem, as_mechanism
from ..reference import ChannelReference, ReferenceGenerator, checked_setpoints
from ._generic import split, vec, wrap, wrap_channels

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


def third_order(system: ExtendedSystem, q, pose):
    """The third-order outputs (motion, then self-motion) as a selection of a joint vector
    and a pose vector: applied to positions, rates or accelerations alike."""
    mech = system.mechanism
    head = pose if system.motion == "object" else q[mech.joint_slice(system.motion)]
    return ca.vertcat(head, *[q[mech.joint_index(j)] for j in mech.self_motion])


class TorqueGraph(NamedTuple):
    """A torque-commanding law on CasADi symbols (:meth:`ComputedTorqueBase.torque_graph`):
    ``tau`` (n_q, 1) N m, the command before the actuators' clip; ``blocks``: the matrices
    whose 2-norm conditioning the law checks, in its order (its ``condition_number`` is the
    largest); ``condition``: the law's condition number where it is a constant (LQR's
    cond(Phi0)), else None."""

    tau: object
    blocks: tuple
    condition: float | None = None


class ChannelValues(NamedTuple):
    """The channel map at one state: y, y' (n_third,), A (n_third, n_q), B (n_third,),
    D (n_int, n_q), d0 (n_int,) (see the module docstring)."""

    y: np.ndarray
    y_dot: np.ndarray
    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    offset: np.ndarray


class ChannelMap:
    """``values(x) -> ChannelValues`` of an :class:`ExtendedSystem`: one CasADi function
    (one flat output: a call costs a single conversion to numpy)."""

    def __init__(self, system: ExtendedSystem):
        self.system = system
        x = ca.SX.sym("x", system.layout.size)
        q, q_dot, tau, pose, pose_dot, motion = system.motion_terms(x)
        accel = third_order(system, motion.q_ddot, motion.pose_ddot)
        internal = internal_matrix(system.mechanism, system.internal_forces, pose) @ ca.vertcat(
            *motion.wrenches
        )
        zero = ca.SX.zeros(tau.shape[0])
        parts = [
            third_order(system, q, pose),
            third_order(system, q_dot, pose_dot),
            ca.jacobian(accel, tau),
            ca.substitute(accel, tau, zero),
            ca.jacobian(internal, tau),
            ca.substitute(internal, tau, zero),
        ]
        self.shapes = [p.shape for p in parts]
        self.function = ca.Function(
            "channel_map", [x], [ca.vertcat(*[ca.vec(p) for p in parts])], {"cse": True}
        )
        self._fast = FastFunction(self.function)  # numpy buffers: no DM conversions per call

    def values(self, x) -> ChannelValues:
        """The map at a numeric state x (3 n_q,)."""
        return self._unpack(self._fast(x)[0])

    def symbolic(self, x) -> ChannelValues:
        """The map at a CasADi state x (3 n_q, 1): its parts as SX (vectors as columns)."""
        return self._unpack(self.function(x))

    def _unpack(self, flat) -> ChannelValues:
        parts = split(flat, self.shapes)
        return ChannelValues(
            *[part if cols > 1 else vec(part) for part, (_, cols) in zip(parts, self.shapes)]
        )


@dataclass(frozen=True)
class ComputedTorqueBase:
    """Fields and helpers shared by the torque-commanding baselines (frozen).

    model: the controller's nominal Mechanism (or the paper's FiveBar preset).
    trajectory: desired object motion. force_setpoint: callable t -> (t_d, t_d'), one
    value per internal coordinate (default the paper's (1.0, 1.5) N).
    self_motion_setpoint: angles (rad) or a callable t -> (4, n_self) for the self-motion
    joints (required where the chain has them). motion, internal_forces: the channels,
    as for :class:`~closedchain.control.outputs.ExtendedSystem`.
    position_poles: the two poles (1/s) of each channel's error, see the module doc.
    cond_limit: the largest condition number accepted of the matrix a law
        inverts (and of the motion arm's desired tip Jacobian), default 1e6.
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
        four SX columns with ``values`` from :meth:`ChannelMap.symbolic`)."""
        third: Any = getattr(reference, "third", reference)  # (4, n_third) rows either way
        error = wrap_channels(third[0] - values.y, self.angular)
        return third[2] + self.kd * (third[1] - values.y_dot) + self.kp * error

    def torque_reference_size(self) -> int:
        """Entries of :meth:`torque_graph`'s reference input: ``[y_d .. y_d''' (4 n_third),
        t_d, t_d' (2 n_int), the desired pose, rate and acceleration (3 pose size)]``
        (:meth:`torque_reference`)."""
        system = self.system
        return 4 * len(system.third_order) + 2 * len(system.internal) + 3 * system.mechanism.object.pose_size

    def torque_reference(self, reference: ChannelReference) -> np.ndarray:
        """A sample of the reference generator as :meth:`torque_graph`'s reference input
        (:meth:`torque_reference_size`,)."""
        size = self.system.mechanism.object.pose_size
        return np.concatenate([reference.vector(), np.ravel(reference.sample.pose_jet(size)[0:3])])

    def reference_parts(self, reference) -> tuple[list, object, list]:
        """(the four rows y_d .. y_d''' (n_third each), t_d (n_int), the desired pose jet's
        three rows (pose size each)) of a :meth:`torque_reference` vector (numpy or SX)."""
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
        QP have none: NotImplementedError."""
        raise NotImplementedError(f"{type(self).__name__}: no CasADi graph of its law")

    def force_desired(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(t_d, t_d') (n_int,) at t."""
        n = self.system.count(ChannelKind.INTERNAL)
        force, rate = self.force_setpoint(t)
        return as_vector(force, n, "force set-point"), as_vector(rate, n, "force set-point rate")

    def _state(self, x) -> np.ndarray:
        return as_vector(x, self.state_size, "x")

    def _joints(self, x) -> np.ndarray:
        return x[self.system.layout.q]

    def __call__(self, t: float, x) -> np.ndarray:
        """Torques (n_q,) N m at time t (s) and state x (3 n_q,)."""
        return self.evaluate(t, x).torque  # type: ignore[attr-defined]  # the subclasses'
