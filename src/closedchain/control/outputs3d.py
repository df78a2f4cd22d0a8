"""The dynamically extended 3-D chain and its outputs (issue 10, step 3).

Yun & Kumar (1991), Section III, carried to a :class:`~closedchain.model.Mechanism3D`
(URDF arms holding a rigid body). As in the planar :mod:`.outputs`, the torques become
states and their rates the inputs (dynamic extension, eqs. (8)-(9)):

    x = [q (n), q_dot (n), tau (n)]                                    (3 n,)
    x_dot = f(x) + g u,  f = [q_dot; q_ddot(q, q_dot, tau); 0],  g = [0; 0; I],  u = tau_dot

with q_ddot from :func:`closedchain.model.dynamics3d.dynamics_graph` (the exact KKT
solution, no Baumgarte terms: the closure manifold is invariant under f). The outputs, in
this order (n in all: 6 + (n_c - 6) + (n - n_c)):

* ``com.x|y|z`` (m, third order): the object's centre of mass, world frame;
* ``chart.x|y|z`` (third order): the orientation in the **Gibbs (Cayley, Rodrigues)
  chart** about a constant reference rotation R_ref,
  ``c(R) = 2 vee(R~) / (1 + tr R~)`` with ``R~ = R_ref^T R`` and ``vee(S) = (S_32 - S_23,
  S_13 - S_31, S_21 - S_12) / 2``: ``c = tan(phi / 2) a`` for R~ a turn by phi about the
  unit axis a (object... reference axes). Rational in R (no trigonometry in the graph),
  a diffeomorphism from the turns of less than pi onto R^3, singular only at phi = pi
  (1 + tr R~ = 0). :func:`chart_angle` gives phi; the reference generator refuses a
  desired path that comes within :data:`CHART_LIMIT` of the singularity;
* the internal wrench coordinates ``t = E(R) w`` (first order; N or N m) of
  :func:`closedchain.model.internal3d.internal_matrix_3d`, named by
  :func:`~closedchain.model.internal3d.internal_names_3d`;
* the self-motion joints (third order, rad): one chosen joint per redundant degree of
  freedom (``n_i - c_i`` of each arm, ``n - n_c`` in all), e.g. each Panda's
  ``panda_joint7``; another count on an arm is a rank-deficient output set (refused).

Relative degrees are derived by :func:`.lie.io_linearize`, never assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import rotation_matrix
from ..errors import ParameterError
from ..model.closure3d import _object_state, tip_terms, vee
from ..model.dynamics3d import dynamics_graph
from ..model.internal3d import internal_matrix_3d, internal_names_3d
from ..model.mechanism3d import Mechanism3D
from .outputs import Channel, ChannelCounts, ChannelKind, StateLayout

__all__ = ["CHART_LIMIT", "ExtendedSystem3D", "chart_angle", "gibbs_chart"]

#: Largest turn (rad) from R_ref that a desired path may reach: 150 deg, where the chart's
#: scale d|c|/dphi = (1 + |c|^2) / 2 is 7.5 (1/2 at R_ref; infinite at pi).
CHART_LIMIT = math.radians(150.0)


def gibbs_chart(rotation, reference):
    """The Gibbs vector ``2 vee(R_ref^T R) / (1 + tr(R_ref^T R))`` = tan(phi / 2) a (module
    docstring).

    Parameters
    ----------
    rotation : casadi.SX or ndarray, shape (3, 3)
        R, object to world.
    reference : array_like, shape (3, 3)
        R_ref.

    Returns
    -------
    casadi.SX, shape (3, 1)
        Dimensionless; CasADi in, CasADi out (numpy: a DM).
    """
    relative = ca.DM(reference).T @ rotation
    return 2.0 * vee(relative) / (1.0 + ca.trace(relative))


def chart_angle(rotation, reference) -> float:
    """The angle of the turn R_ref^T R.

    Parameters
    ----------
    rotation, reference : array_like, shape (3, 3)
        R and R_ref (numpy).

    Returns
    -------
    float
        phi in [0, pi], rad.
    """
    relative = np.asarray(reference, float).T @ np.asarray(rotation, float)
    return float(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))


@dataclass(frozen=True)
class ExtendedSystem3D(ChannelCounts):
    """f, g, h of the dynamically extended 3-D chain (see the module docstring).

    Parameters
    ----------
    mechanism : Mechanism3D
        The controller's chain (nominal masses).
    self_motion : tuple of str
        Joint names (``arm.joint``, :attr:`Mechanism3D.joint_names`) of the self-motion
        outputs, exactly ``n_i - c_i`` of each arm (its self-motion once the object is fixed;
        none for two UR5s, one per Panda).
    orientation_reference : array_like, shape (3, 3)
        R_ref of the chart (default the identity).

    Raises
    ------
    ParameterError
        Not a Mechanism3D; unknown, repeated or too few/many self-motion joints, or a
        rank-deficient choice per arm; a reference that is not a rotation.
    """

    mechanism: Mechanism3D
    self_motion: tuple = ()
    orientation_reference: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    layout: StateLayout = field(init=False, repr=False, compare=False)
    channels: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        mech = self.mechanism
        if not isinstance(mech, Mechanism3D):
            raise ParameterError(f"mechanism = {type(mech).__name__}: expected a Mechanism3D")
        joints = (self.self_motion,) if isinstance(self.self_motion, str) else tuple(self.self_motion)
        unknown = [j for j in joints if j not in mech.joint_names]
        if unknown or len(set(joints)) != len(joints):
            raise ParameterError(
                f"self_motion = {list(joints)}: expected distinct joints of {list(mech.joint_names)}"
            )
        if len(joints) != mech.self_motion_count:
            raise ParameterError(
                f"self_motion = {list(joints)}: expected {mech.self_motion_count} joints "
                f"(n - n_c = {mech.joint_count} - {mech.constraint_count}: one per redundant "
                "degree of freedom)"
            )
        per_arm = [
            (
                arm.name,
                arm.n_joints - grasp.kind.constraints,
                sum(j.split(".", 1)[0] == arm.name for j in joints),
            )
            for arm, grasp in zip(mech.arms, mech.grasps)
        ]
        if any(free != chosen for _, free, chosen in per_arm):
            counts = ", ".join(f"{name}: {chosen} for {free}" for name, free, chosen in per_arm)
            raise ParameterError(
                f"self_motion = {list(joints)}: a rank-deficient output set (per arm, outputs "
                f"for redundant degrees of freedom: {counts}); expected n_i - c_i joints of "
                "each arm (its self-motion once the object is fixed)"
            )
        object.__setattr__(self, "self_motion", joints)
        object.__setattr__(
            self,
            "orientation_reference",
            rotation_matrix(self.orientation_reference, "orientation_reference"),
        )
        object.__setattr__(self, "layout", StateLayout(mech.joint_count))
        internal = [
            Channel(name, ChannelKind.INTERNAL, "N" if name.startswith("tension") else "N m", False)
            for name in internal_names_3d(mech)
        ]
        channels = (
            [Channel(f"com.{a}", ChannelKind.MOTION, "m", False) for a in "xyz"]
            + [Channel(f"chart.{a}", ChannelKind.MOTION, "-", False) for a in "xyz"]
            + internal
            + [Channel(j, ChannelKind.SELF_MOTION, "rad", False) for j in joints]
        )
        object.__setattr__(self, "channels", tuple(channels))

    @property
    def reference_rotation(self) -> np.ndarray:
        """R_ref (3, 3) as an array."""
        return np.array(self.orientation_reference)

    # ---------------------------------------------------------- symbolic
    def pose_outputs(self, q):
        """The motion outputs at the joints.

        Parameters
        ----------
        q : casadi.SX, shape (n_q, 1)
            Joints, rad or m.

        Returns
        -------
        com : casadi.SX, shape (3, 1)
            The centre of mass, m, world.
        chart : casadi.SX, shape (3, 1)
            The Gibbs vector about R_ref.
        """
        state = _object_state(self.mechanism, q, None, tip_terms(self.mechanism, q))
        return state.com, gibbs_chart(state.rotation, self.reference_rotation)

    def outputs(self, q, rotation, wrenches):
        """h from the joints, the object's rotation and the grasp wrenches.

        Parameters
        ----------
        q : casadi.SX, shape (n_q, 1)
            Joints.
        rotation : casadi.SX, shape (3, 3)
            The object's rotation.
        wrenches : sequence of casadi.SX
            Per grasp (c, 1), N and N m (:class:`~.dynamics3d.ChainMotion3D`).

        Returns
        -------
        casadi.SX, shape (n_q, 1)
            com (m), chart, internal coordinates (N, N m), self-motion joints (rad).
        """
        mech = self.mechanism
        com, chart = self.pose_outputs(q)
        internal = internal_matrix_3d(mech, rotation) @ ca.vertcat(*wrenches)
        joints = [q[mech.joint_names.index(j)] for j in self.self_motion]
        return ca.vertcat(com, chart, internal, *joints)

    def dynamics(self, x) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Symbolic f, g, h at a state symbol.

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
            [q; q_dot; tau].

        Returns
        -------
        f : casadi.SX, shape (3 n_q, 1)
            The drift.
        g : casadi.SX, shape (3 n_q, n_q)
            The input map.
        h : casadi.SX, shape (n_q, 1)
            The outputs.
        """
        layout, mech = self.layout, self.mechanism
        q, q_dot, tau = x[layout.q], x[layout.q_dot], x[layout.tau]
        motion = dynamics_graph(mech, q, q_dot, tau)
        rotation = _object_state(mech, q, None, tip_terms(mech, q)).rotation
        n = layout.joints
        f = ca.vertcat(q_dot, motion.q_ddot, ca.SX(n, 1))
        g = ca.vertcat(ca.SX(2 * n, n), ca.SX.eye(n))
        return f, g, self.outputs(q, rotation, motion.wrenches)
