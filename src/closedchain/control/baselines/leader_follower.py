"""Leader-follower (master/slave) control of a closed chain (baseline 4).

The law, per control sample (nominal model, SI units). One arm, the *leader*, tracks the
path by computed torque; every other arm, a *follower*, is compliant about its grasp's
DESIRED motion (the shared plan), pushing for the internal-force set-point.

Followers (each arm f != leader): with g_f, g_f' the grasp point's position (and, for a
rigid grasp, the tip angle it demands) and rate of the measured object pose, g_f,d and
g_f,d' those of the desired pose,

    w_f,cmd = K (g_f,d - g_f) + Bd (g_f,d' - g_f') + w_f,plan
    tau_f   = clip(J_f^T w_f,cmd + h_f, -limit, limit)

with J_f the follower's tip Jacobian and h_f its own links' bias (gravity and velocity
products; zero for the paper's massless links, where then ``w_f = J_f^-T tau_f =
w_f,cmd``). The planned wrenches share the object's planned load and carry the
set-point: ``[G; E] w_plan = [M_o a_d + h_o; t_d]`` at the desired pose (G the grasp
matrix, E the internal coordinates, ``t = E w``). For the paper's five-bar this is
``F2,plan = (m/2)(a_d + g e_y) - F_I,d / 2``.

Leader: computed torque on the channels (the motion outputs of the paper's controller:
for the five-bar its own joints theta1, theta2), given the followers' torques,

    A_L tau_L = a_cmd - B - A_F tau_F,    a_cmd = y_d'' + Kd (y_d' - y') + Kp (y_d - y),

(A = [A_L, A_F] of ``y'' = A tau + B``, :mod:`._common`), so ``y'' = a_cmd`` exactly for
the nominal model; for the paper's five-bar this is ``tau_L = H a_cmd + C + G - Gamma1^T
F2``: the leader compensates the follower's force, which it would measure with a wrist
sensor. The internal force follows from the object's equation: for the five-bar

    F_I = F1 - F2 = F_I,d + m (p'' - a_d) - 2 K (p_d - p) - 2 Bd (v_d - v).

So the internal force equals the set-point only on the path; tracking errors
go straight into squeezing, with gain 2K: the paper's criticism that in
master/slave schemes "the trajectory errors determine the force distribution"
(Section I.B), made concrete. In a rigid chain an impedance about the
leader's *measured* tip would be void (the tips coincide), hence the desired
motion. Without the load share (``load_share=False``: ``[G; E] w_plan = [0; t_d]``)
the internal force would also deviate by the planned load on the path.

Gains. The leader's PD gains are the baselines' common ones (error poles -10,
-86.67 1/s). The follower's impedance defaults to ``K = (m/N) Kp`` and ``Bd = (m/N) Kd``
(N arms; for the paper's m = 10 kg, N = 2: 4333 N/m and 483 N s/m): the impedance that
would give its share of the object, pushed alone, the same error poles -10 and -86.67;
a rigid grasp's angle gets ``(I/m)`` times these (N m/rad, N m s/rad).

Where it carries over. It needs an arm whose joints alone fix the object pose (a pin on
a point object, a rigid grasp on a rigid object: the leader, whose computed torque is
then a square system) and no self-motion joints (a leader's computed torque fixes only
the pose, and a follower's impedance at its tip leaves a redundant arm's self-motion
uncontrolled). So it runs on the paper's five-bar, a five-bar with heavy links, two or
more arms rigidly holding a box, a legged stance; it does not on fingers with pins on a
rigid body (no finger fixes the body's angle) or on redundant arms: construction raises
a one-line ParameterError naming the mechanism and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ...errors import ParameterError
from ...model._ops import ops_for
from ...model.closure import pose_from_joints, pose_rates_from_joints
from ...model.internal import grasp_matrix, internal_matrix
from ...model.mechanism import RigidObject
from ...model.planar import ArmState, grasp_point_terms, object_terms
from ..controller import ControlOutput
from ._common import (
    PAPER_TORQUE_LIMIT,
    ComputedTorqueBase,
    TorqueGraph,
    condition_number,
    positive_option,
    raise_singular,
    torque_limits,
)
from ._generic import clip, concat, const, matvec, solve, split, vec, wrap_channels

__all__ = ["LeaderFollowerController", "leader_arm"]


def leader_arm(mechanism, preferred: str | None = None) -> str:
    """The leader: ``preferred``, else the chain's chart arm, else the first arm whose grasp
    alone fixes the object pose.

    Parameters
    ----------
    mechanism : Mechanism
    preferred : str, optional
        An arm's name.

    Returns
    -------
    str
        The leading arm's name.

    Raises
    ------
    ParameterError
        Where leader-follower does not apply: self-motion joints, no arm whose grasp alone
        fixes the pose, or ``preferred`` not such an arm.
    """
    where = f"leader_follower: mechanism {mechanism.name!r}"
    if mechanism.self_motion:
        raise ParameterError(
            f"{where} has self-motion joints ({', '.join(mechanism.self_motion)}):"
            " a leader fixes only the pose and a follower's tip impedance leaves"
            " a redundant arm's self-motion uncontrolled"
        )
    size = mechanism.object.pose_size
    candidates = [g.arm for g in mechanism.grasps if g.kind.constraints == size]
    if preferred is not None:
        if preferred not in candidates:
            raise ParameterError(
                f"leader = {preferred!r}: expected an arm whose grasp alone fixes "
                f"the object pose ({', '.join(candidates) or 'none in ' + where})"
            )
        return preferred
    if not candidates:
        raise ParameterError(
            f"{where} has no arm whose joints alone fix the object pose (its "
            "grasps are pins on a rigid object): no arm can lead the path alone"
        )
    return mechanism.coordinates if mechanism.coordinates in candidates else candidates[0]


def _offsets(mechanism) -> dict[str, slice]:
    out, start = {}, 0
    for grasp in mechanism.grasps:
        out[grasp.arm] = slice(start, start + grasp.kind.constraints)
        start += grasp.kind.constraints
    return out


def _functions(mechanism, definition, followers):
    """``terms(x, jet) -> flat`` (one CasADi function, one flat output) and the shapes of its
    parts: per follower J_f, h_f, g_f, g_f' at the measured state x, then per follower
    g_f,d, g_f,d' at the desired jet (pose, pose rate, pose acceleration), then S = [G; E]
    and the load M_o a_d + h_o there."""
    n, size = mechanism.joint_count, mechanism.object.pose_size
    x = ca.SX.sym("x", 3 * n)
    ops = ops_for(x)
    q, q_dot = x[0:n], x[n : 2 * n]
    pose = ca.vertcat(*pose_from_joints(mechanism, q))
    pose_dot = ca.vertcat(*pose_rates_from_joints(mechanism, q, q_dot, pose))
    jet = ca.SX.sym("jet", 3 * size)
    pose_d, rate_d, accel_d = jet[0:size], jet[size : 2 * size], jet[2 * size :]
    measured: list[ca.SX] = []
    planned: list[ca.SX] = []
    for name in followers:
        sl, grasp = mechanism.joint_slice(name), mechanism.grasp_of(name)
        st = ArmState(mechanism.arm(name), q[sl], q_dot[sl])
        _, bias = st.dynamics_terms(mechanism.gravity)
        measured += [ops.matrix(st.tip_jacobian(grasp.kind)), ops.vector(bias)]
        for p, p_dot, out in ((pose, pose_dot, measured), (pose_d, rate_d, planned)):
            target, g_t, _ = grasp_point_terms(mechanism.object, grasp, p, p_dot, ops)
            out += [ca.vertcat(*target), ops.matrix(g_t) @ p_dot]
    m_o, h_o = object_terms(mechanism.object, pose_d, rate_d, mechanism.gravity, ops)
    stack = ca.vertcat(grasp_matrix(mechanism, pose_d), internal_matrix(mechanism, definition, pose_d))
    parts = measured + planned + [stack, ops.matrix(m_o) @ accel_d + ops.vector(h_o)]
    flat = ca.vertcat(*[ca.vec(ca.SX(p)) for p in parts])
    return ca.Function("follower_terms", [x, jet], [flat], {"cse": True}), [ca.SX(p).shape for p in parts]


@dataclass(frozen=True, kw_only=True)
class LeaderFollowerController(ComputedTorqueBase):
    """Leader tracks the path by computed torque; followers are compliant (module doc).

    ``condition_number`` is the largest of cond(J_f) (the follower tip Jacobians,
    Gamma2 for the five-bar) and cond(A_L) (the leader's block of A).
    Other options as in :class:`~._common.ComputedTorqueBase`.

    Parameters
    ----------
    leader : str, optional
        The leading arm's name (default: see :func:`leader_arm`; the paper's left arm).
    follower_stiffness, follower_damping : float, optional
        K (N/m), default (m/N) Kp, and Bd (N s/m), default (m/N) Kd (m: the nominal object
        mass, N: the number of arms); a rigid grasp's angle gets (I/m) times these.
    load_share : bool
        Include the followers' planned share of the object's load (default True; False
        keeps only the internal-force push).
    torque_limit : float or tuple of float, optional
        N m (one, or one per joint), the followers' torques are clipped there before the
        leader compensates (set it to the plant's limit); None: no clipping.

    Attributes
    ----------
    followers : tuple of str
        The other arms, in the mechanism's order (set at init).
    stiffness, damping : float
        K (N/m) and Bd (N s/m) in use (set at init).

    Raises
    ------
    ParameterError
        A chain leader-follower does not apply to (:func:`leader_arm`), a gain or torque
        limit that is not positive, or a bad base option.
    """

    leader: str = None  # type: ignore[assignment]  # None: leader_arm's choice, set at init
    follower_stiffness: float | None = None
    follower_damping: float | None = None
    load_share: bool = True
    torque_limit: float | tuple | None = PAPER_TORQUE_LIMIT
    followers: tuple = field(init=False, repr=False, compare=False)
    stiffness: float = field(init=False, repr=False, compare=False)
    damping: float = field(init=False, repr=False, compare=False)
    _terms: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        mech = self.system.mechanism
        leader = leader_arm(mech, self.leader)
        share = mech.object.mass / len(mech.arms)
        stiffness = (
            share * self.kp
            if self.follower_stiffness is None
            else positive_option(self.follower_stiffness, "follower_stiffness", "N/m")
        )
        damping = (
            share * self.kd
            if self.follower_damping is None
            else positive_option(self.follower_damping, "follower_damping", "N s/m")
        )
        followers = tuple(a.name for a in mech.arms if a.name != leader)
        for name, value in (
            ("leader", leader),
            ("followers", followers),
            ("torque_limit", torque_limits(self.torque_limit, mech.joint_count)),
            ("load_share", bool(self.load_share)),
            ("stiffness", stiffness),
            ("damping", damping),
            ("_terms", _functions(mech, self.system.internal_forces, followers)),
        ):
            object.__setattr__(self, name, value)

    def _gains(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-coordinate stiffness and damping of follower ``name``'s grasp."""
        mech = self.system.mechanism
        scale = [1.0, 1.0]
        if mech.grasp_of(name).kind.constraints == 3:
            obj = mech.object
            scale.append(obj.inertia / obj.mass if isinstance(obj, RigidObject) else 1.0)
        gains = np.array(scale)
        return self.stiffness * gains, self.damping * gains

    def follower_wrenches(self, t: float, x, reference=None) -> list[np.ndarray]:
        """w_f,cmd per follower (:attr:`followers` order): the wrench (N [, N m]) each is
        commanded to exert on the object.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].
        reference : ChannelReference, optional
            The reference at t (default ``self.reference.sample(t)``).

        Returns
        -------
        list of ndarray
            One per follower, (c,) for its grasp's c constraints: N [, N m].
        """
        return self._follower_commands(t, self._state(x), reference)[0]

    def _follower_commands(self, t, x, reference=None):
        reference = self.reference.sample(t) if reference is None else reference
        jet = reference.sample.pose_jet(self.system.mechanism.object.pose_size)
        return self._commands(self._terms[0](x, jet[0:3].ravel()).full().ravel(), reference.internal[0])

    def _commands(self, flat, force_d):
        """(w_f,cmd, J_f, h_f per follower) from the follower terms' flat output at the
        state and the desired jet, and t_d (numpy or SX)."""
        parts = split(flat, self._terms[1])
        count = len(self.followers)
        measured, planned = parts[: 4 * count], parts[4 * count :]
        stack, load = planned[-2], vec(planned[-1])
        plan = solve(
            stack, concat([load if self.load_share else const(np.zeros(load.shape[0]), load), force_d])
        )
        offsets = _offsets(self.system.mechanism)
        wrenches, jacobians, biases = [], [], []
        for k, name in enumerate(self.followers):
            jac, bias, target, rate = measured[4 * k : 4 * k + 4]
            target_d, rate_d = vec(planned[2 * k]), vec(planned[2 * k + 1])
            error = target_d - vec(target)
            if error.shape[0] == 3:
                error = wrap_channels(error, np.array([False, False, True]))
            stiffness, damping = self._gains(name)
            wrenches.append(
                const(stiffness, error) * error
                + const(damping, error) * (rate_d - vec(rate))
                + plan[offsets[name]]
            )
            jacobians.append(jac)
            biases.append(vec(bias))
        return wrenches, jacobians, biases

    def _follower_torques(self, jacobians, biases, wrenches) -> dict:
        """Each arm's torques: the followers' J_f^T w_f,cmd + h_f clipped at the torque
        limit, the leader's zero (numpy or SX)."""
        mech = self.system.mechanism
        limit = (
            None
            if self.torque_limit is None
            else np.broadcast_to(np.asarray(self.torque_limit, float), (mech.joint_count,))
        )
        lead = mech.joint_slice(self.leader)
        pieces = {self.leader: const(np.zeros(lead.stop - lead.start), wrenches[0])}
        for name, jac, bias, wrench in zip(self.followers, jacobians, biases, wrenches):
            sl = mech.joint_slice(name)
            pieces[name] = matvec(jac.T, wrench) + bias
            if limit is not None:
                pieces[name] = clip(pieces[name], -limit[sl], limit[sl])
        return pieces

    def _joined(self, pieces):
        """The arms' torques as one vector in joint order."""
        mech = self.system.mechanism
        order = sorted(pieces, key=lambda name: mech.joint_slice(name).start)
        return concat([pieces[name] for name in order])

    def _leader_torques(self, values, third, pieces):
        """tau (n_q,): the leader's computed torque given the followers' ``pieces``."""
        lead = self.system.mechanism.joint_slice(self.leader)
        rhs = self.acceleration_command(third, values) - values.B - matvec(values.A, self._joined(pieces))
        return self._joined({**pieces, self.leader: solve(values.A[:, lead], rhs)})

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
            ``torque`` (n_q,) N m; ``condition_number`` the largest cond(J_f), cond(A_L).

        Raises
        ------
        SingularConfigurationError
            A cond(J_f) or cond(A_L) not below ``cond_limit`` (ShapeError: a bad x).
        """
        x = self._state(x)
        mech = self.system.mechanism
        q = self._joints(x)
        reference = self.reference.sample(t)
        wrenches, jacobians, biases = self._follower_commands(t, x, reference)
        conds = []
        for name, jac in zip(self.followers, jacobians):
            conds.append(condition_number(jac))
            if not conds[-1] < self.cond_limit:
                raise_singular(t, f"J_{name}", conds[-1], self.cond_limit, q)
        values = self.channel_map.values(x)
        pieces = self._follower_torques(jacobians, biases, wrenches)
        conds.append(condition_number(values.A[:, mech.joint_slice(self.leader)]))
        if not conds[-1] < self.cond_limit:
            raise_singular(t, f"A_{self.leader}", conds[-1], self.cond_limit, q)
        tau = self._leader_torques(values, reference.third, pieces)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            torque=tau,
            condition_number=max(conds),
            outputs_desired=reference.third,
        )

    def torque_graph(self, x, reference) -> TorqueGraph:
        """The law on CasADi symbols (:meth:`~._common.ComputedTorqueBase.torque_graph`):
        its blocks the followers' J_f, then A_L.

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
        reference : casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size, 1)

        Returns
        -------
        TorqueGraph
            ``tau`` (n_q, 1) N m.
        """
        third, force_d, jet = self.reference_parts(reference)
        wrenches, jacobians, biases = self._commands(self._terms[0](x, ca.vertcat(*jet)), force_d)
        values = self.channel_map.symbolic(x)
        pieces = self._follower_torques(jacobians, biases, wrenches)
        return TorqueGraph(
            self._leader_torques(values, third, pieces),
            (*jacobians, values.A[:, self.system.mechanism.joint_slice(self.leader)]),
        )
