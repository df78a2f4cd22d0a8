"""The dynamically extended chain and its outputs, for any planar mechanism.

Yun & Kumar (1991), Section III, generalized. The torques become states and their rates
the inputs (dynamic extension, eqs. (8)-(9)). Every joint is measured, so the state is

    x = [q (n_q), q_dot (n_q), tau (n_q)]                        (3 n_q,)
    x_dot = f(x) + g u,  f = [q_dot; q_ddot(q, q_dot, tau); 0],  g = [0; 0; I],  u = tau_dot

with q_ddot the constrained accelerations of :func:`closedchain.model.dynamics.chain_dynamics`
(the object's pose and rate follow from q and q_dot). The state is redundant (the
closure ties q together), but the closure manifold is invariant under f, so the Lie
derivatives, the decoupling matrix and the drift evaluated at consistent states are
those of the chain itself. The outputs, eq. (10) generalized, in this order:

* motion (third order): the object's pose (``motion = "object"``: x, y, and the angle of
  a rigid object), or the joints of one arm whose grasp fixes the pose (``motion = arm
  name``; the paper's theta1, theta2 of the left arm);
* internal wrench coordinates (first order): ``t = E(x_o) w`` with the grasp wrenches w
  and E of :func:`closedchain.model.internal.internal_matrix` (the paper's F_I = F1 - F2);
* self-motion joints (third order): the mechanism's ``self_motion`` joint angles.

The counts always add up to n_q (the actuators): pose size + (n_c - pose size) +
(n_q - n_c). Relative degrees are derived, never assumed (:mod:`.lie`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import casadi as ca

from ..errors import ParameterError
from ..model.closure import pose_from_joints, pose_rates_from_joints
from ..model.dynamics import chain_dynamics
from ..model.internal import InternalForces, check_internal_definition, internal_matrix, internal_names
from ..model.mechanism import Mechanism, PointObject, as_mechanism

__all__ = ["ChannelKind", "Channel", "ExtendedSystem", "StateLayout", "as_mechanism"]


class ChannelKind(str, Enum):
    """What an output channel controls: MOTION and SELF_MOTION are third order (poles),
    INTERNAL first order (a force gain)."""

    MOTION = "motion"
    INTERNAL = "internal"
    SELF_MOTION = "self_motion"


@dataclass(frozen=True)
class Channel:
    """One output: ``name``, ``kind``, ``unit`` and whether it is an angle (its error is
    wrapped to (-pi, pi]).

    Attributes
    ----------
    name : str
        The output's name (``"x"``, a joint name, an internal coordinate's name).
    kind : ChannelKind
        Motion, internal or self-motion.
    unit : str
        Its SI unit: ``"m"``, ``"rad"``, ``"N"`` or ``"N m"``.
    angular : bool
        True for an angle.
    """

    name: str
    kind: ChannelKind
    unit: str
    angular: bool


@dataclass(frozen=True)
class StateLayout:
    """Named slices of the extended state x = [q, q_dot, tau] (each n_q).

    Attributes
    ----------
    joints : int
        n_q; the state has 3 n_q entries (rad, rad/s, N m).
    """

    joints: int

    @property
    def q(self) -> slice:
        return slice(0, self.joints)

    @property
    def q_dot(self) -> slice:
        return slice(self.joints, 2 * self.joints)

    @property
    def tau(self) -> slice:
        return slice(2 * self.joints, 3 * self.joints)

    @property
    def size(self) -> int:
        return 3 * self.joints


def _default_internal(mechanism: Mechanism) -> InternalForces:
    try:
        return check_internal_definition(mechanism, InternalForces.PAPER)
    except ParameterError:
        return InternalForces.VIRTUAL_LINKAGE


class ChannelCounts:
    """The channel bookkeeping an extended system shares (planar and 3-D): a ``channels``
    tuple of :class:`Channel` in output order, which the subclass sets."""

    channels: tuple[Channel, ...]

    def count(self, kind: ChannelKind) -> int:
        return sum(c.kind is kind for c in self.channels)

    @property
    def third_order(self) -> list[int]:
        """Indices of the third-order channels (motion, then self-motion), in output order."""
        return [i for i, c in enumerate(self.channels) if c.kind is not ChannelKind.INTERNAL]

    @property
    def internal(self) -> list[int]:
        """Indices of the first-order (internal-force) channels, in output order."""
        return [i for i, c in enumerate(self.channels) if c.kind is ChannelKind.INTERNAL]


@dataclass(frozen=True)
class ExtendedSystem(ChannelCounts):
    """f, g, h of the dynamically extended chain (see the module docstring).

    Attributes
    ----------
    mechanism : Mechanism
        The controller's model (a :class:`FiveBar` is turned into its preset).
    motion : str
        "object" or an arm name (default: the mechanism's chart arm if it names one, as
        the paper's preset does, else "object").
    internal_forces : InternalForces
        "paper" or "virtual_linkage" (default: "paper" where it applies).
    layout : StateLayout
        The slices of x (3 n_q,).
    channels : tuple of Channel
        The n_q outputs in order (motion, internal, self-motion).

    Raises
    ------
    ParameterError
        ``motion`` neither "object" nor an arm whose grasp alone fixes the pose, or an
        internal definition that does not apply to the mechanism.
    """

    mechanism: Mechanism
    motion: str = None  # type: ignore[assignment]  # None: the default, set at init
    internal_forces: InternalForces | str | None = None
    layout: StateLayout = field(init=False, repr=False, compare=False)
    channels: tuple[Channel, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        mechanism = as_mechanism(self.mechanism)
        object.__setattr__(self, "mechanism", mechanism)
        definition = (
            _default_internal(mechanism)
            if self.internal_forces is None
            else check_internal_definition(mechanism, self.internal_forces)
        )
        object.__setattr__(self, "internal_forces", definition)
        if self.motion is None:
            object.__setattr__(self, "motion", mechanism.coordinates or "object")
        if self.motion != "object":
            arm = mechanism.arm(self.motion) if isinstance(self.motion, str) else None
            if (
                arm is None
                or mechanism.grasp_of(arm.name).kind.constraints != mechanism.object.pose_size
                or any(j.split(".")[0] == arm.name for j in mechanism.self_motion)
            ):
                raise ParameterError(
                    f"motion = {self.motion!r}: expected 'object' or an arm whose grasp alone "
                    "fixes the object pose (its joints then stand for the pose, as the paper's)"
                )
        object.__setattr__(self, "layout", StateLayout(mechanism.joint_count))
        object.__setattr__(self, "channels", self._channels())

    def _channels(self) -> tuple[Channel, ...]:
        mech = self.mechanism
        if self.motion == "object":
            names = ("x", "y", "angle")[: mech.object.pose_size]
            motion = [
                Channel(n, ChannelKind.MOTION, "rad" if n == "angle" else "m", n == "angle") for n in names
            ]
        else:
            sl = mech.joint_slice(self.motion)
            motion = [
                Channel(mech.joint_names[k], ChannelKind.MOTION, "rad", True)
                for k in range(sl.start, sl.stop)
            ]
        internal = []
        for name in internal_names(mech, self.internal_forces):
            moment = name.startswith("MI") or name.startswith("moment.")
            internal.append(Channel(name, ChannelKind.INTERNAL, "N m" if moment else "N", False))
        motion_joints = [Channel(j, ChannelKind.SELF_MOTION, "rad", True) for j in mech.self_motion]
        return tuple(motion + internal + motion_joints)

    # ---------------------------------------------------------- symbolic
    def motion_terms(self, x):
        """(q, q_dot, tau, pose, pose_dot, ChainMotion) at the symbolic state x.

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        q, q_dot, tau : casadi.SX, shape (n_q, 1)
            rad, rad/s, N m.
        pose, pose_dot : casadi.SX, shape (pose_size, 1)
            m [, rad] and m/s [, rad/s].
        motion : ChainMotion
            The constrained accelerations and grasp wrenches (symbolic).
        """
        layout, mech = self.layout, self.mechanism
        q, q_dot, tau = x[layout.q], x[layout.q_dot], x[layout.tau]
        pose = pose_from_joints(mech, q)
        pose_dot = pose_rates_from_joints(mech, q, q_dot, pose)
        motion = chain_dynamics(mech, q, q_dot, ca.vertcat(*pose), ca.vertcat(*pose_dot), tau)
        return q, q_dot, tau, ca.vertcat(*pose), ca.vertcat(*pose_dot), motion

    def outputs(self, q, pose, wrenches):
        """h: the output vector from joint angles, pose and grasp wrenches.

        Parameters
        ----------
        q : casadi.SX, shape (n_q, 1)
            rad.
        pose : casadi.SX, shape (pose_size, 1)
            m [, rad].
        wrenches : sequence of casadi.SX
            One per grasp (c entries each: N [, N m]), n_c in all.

        Returns
        -------
        casadi.SX, shape (n_q, 1)
            The channels' values in order (m or rad, N or N m, rad).
        """
        mech = self.mechanism
        if self.motion == "object":
            motion = pose
        else:
            motion = q[mech.joint_slice(self.motion)]
        internal = internal_matrix(mech, self.internal_forces, pose) @ ca.vertcat(*wrenches)
        joints = [q[mech.joint_index(j)] for j in mech.self_motion]
        return ca.vertcat(motion, internal, *joints)

    def dynamics(self, x) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbolic f, g and h at the state symbol x.

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        f : casadi.SX, shape (3 n_q, 1)
            The drift [q_dot; q_ddot; 0] (rad/s, rad/s^2, N m/s).
        g : casadi.SX, shape (3 n_q, n_q)
            The input map [0; 0; I] (u = tau_dot, N m/s).
        h : casadi.SX, shape (n_q, 1)
            The outputs (:meth:`outputs`).
        """
        q, q_dot, tau, pose, _, motion = self.motion_terms(x)
        n = self.layout.joints
        f = ca.vertcat(q_dot, motion.q_ddot, ca.SX(n, 1))
        g = ca.vertcat(ca.SX(2 * n, n), ca.SX.eye(n))
        return f, g, self.outputs(q, pose, motion.wrenches)

    @property
    def point_object(self) -> bool:
        return isinstance(self.mechanism.object, PointObject)
