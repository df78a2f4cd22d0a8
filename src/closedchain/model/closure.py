"""Loop closure of a planar chain: inverse kinematics, the object pose, the plant's chart.

Inverse kinematics of one arm (:func:`arm_inverse_kinematics`). An arm grasping with
c constraints (2 for a pin, 3 for a rigid grasp) keeps exactly c *free* joints; its
self-motion joints have given values. Fixing a joint merges its two links into one
rigid piece, so the free joints always form a 2-R chain (pin: the tip reaches a point)
or a 2-R chain followed by a wrist (rigid: the tip reaches a pose), solved in closed
form. With ``s1`` the vector from the first free joint's axis to the second's (first
free link's frame) and ``s2`` from the second to the target point (the tip, or for a
rigid grasp the third free joint's axis), lengths L1, L2 and angles gamma1, gamma2 in
their frames, and d the target relative to the first free axis:

    cos psi = (|d|^2 - L1^2 - L2^2) / (2 L1 L2),  psi = elbow * acos(cos psi)
    A1 = atan2(d_y, d_x) - atan2(L2 sin psi, L1 + L2 cos psi)

``A1`` is the world angle of ``s1`` and ``A1 + psi`` that of ``s2``: ``elbow`` is the
sign of the angle psi between the two segments (for a 2-R arm, of its elbow angle q2).
The paper's 2-R arm (s1 = (l1, 0), s2 = (l2, 0)) gives its printed formula.

The plant's chart (:class:`Chart`): the independent coordinates it integrates - the
object pose and the self-motion joints, or (``Mechanism.coordinates = arm``) that arm's
joints, from which the pose follows by forward kinematics. Everything else follows by
the closure. Numeric calls check reach and raise :class:`UnreachableError` naming the
arm and the point; symbolic calls are not checked.
"""

from __future__ import annotations

import numpy as np

from .._types import Vector
from ._closure_parts import REACH_MARGIN, _ChartLayout, _pin_pair, _polar, _pose_arm, _segment, _two_link
from ._linalg import inverse_small
from ._ops import NUMPY, ops_for
from .mechanism import Arm, GraspKind, Mechanism, PointObject
from .planar import ArmState, grasp_point_terms, rotate

__all__ = [
    "Chart",
    "REACH_MARGIN",
    "arm_branches",
    "arm_inverse_kinematics",
    "free_joints",
    "pose_from_joints",
    "pose_rates_from_joints",
]


def free_joints(mechanism: Mechanism, arm: Arm) -> list[int]:
    """The joints of ``arm`` that are not self-motion coordinates.

    Parameters
    ----------
    mechanism : Mechanism
    arm : Arm
        One of its arms.

    Returns
    -------
    list of int
        0-based indices along the arm, as many as its grasp's constraints.
    """
    fixed = {int(j.split(".")[1]) - 1 for j in mechanism.self_motion if j.split(".")[0] == arm.name}
    return [k for k in range(arm.joint_count) if k not in fixed]


def arm_inverse_kinematics(
    arm: Arm, kind: GraspKind, target: Vector, free: list[int], fixed: Vector, *, what: str = "grasp point"
) -> list[Vector]:
    """Joint angles of ``arm`` putting its tip at ``target`` (see the module docstring).

    Parameters
    ----------
    arm : Arm
    kind : GraspKind
        The arm's grasp (pin: a point target; rigid: a pose target).
    target : array_like, shape (c,)
        Tip position (m), plus the tip angle (rad) for a rigid grasp; numpy, CasADi or sympy.
    free : list of int
        The c free joints (0-based, :func:`free_joints`).
    fixed : sequence, shape (n_arm,)
        Angles (rad) of the other joints; the free entries are ignored.
    what : str
        How the target is named in error messages.

    Returns
    -------
    list, shape (n_arm,)
        Joint angles, rad (free ones wrapped to (-pi, pi] when numeric).

    Raises
    ------
    UnreachableError
        A numeric target out of reach (names the arm, the point and the reach).
    """
    return _arm_solve(arm, kind, target, free, fixed, what)[0]


def _arm_solve(arm: Arm, kind: GraspKind, target: Vector, free: list[int], fixed: Vector, what: str):
    """(:func:`arm_inverse_kinematics`' angles, the two-link solve's reach slack (m,
    :func:`~._closure_parts.reach_slack`))."""
    ops = ops_for(target, fixed)
    n = arm.joint_count
    q: list[Vector] = [fixed[k] if k not in free else None for k in range(n)]
    j1, j2 = free[0], free[1]
    before = arm.base_angle
    origin = arm.base
    for k in range(j1):
        before = before + q[k] + arm.joint_offsets[k]
        length = arm.links[k].length
        origin = (origin[0] + length * ops.cos(before), origin[1] + length * ops.sin(before))
    s1, delta12 = _segment(arm, q, j1, j2, ops)
    if kind is GraspKind.PIN:
        point = (target[0], target[1])
        s2, _ = _segment(arm, q, j2, n, ops)
    else:
        j3 = free[2]
        after = 0.0
        for k in range(j3 + 1, n):
            after = after + q[k] + arm.joint_offsets[k]
        theta3 = target[2] - after  # absolute angle of link j3
        s3, _ = _segment(arm, q, j3, n, ops)
        reach = rotate(ops, ops.cos(theta3), ops.sin(theta3), s3)
        point = (target[0] - reach[0], target[1] - reach[1])
        s2, delta23 = _segment(arm, q, j2, j3, ops)
    via = None if kind is GraspKind.PIN else ((target[0], target[1]), f"joint {free[2] + 1}'s axis")
    a1, psi, g1, g2, slack = _two_link(arm, origin, point, s1, s2, ops, what, j1, via)
    theta1 = a1 - g1
    q[j1] = theta1 - before - arm.joint_offsets[j1]
    q[j2] = psi + g1 - g2 - delta12 - arm.joint_offsets[j2]
    if kind is GraspKind.RIGID:
        theta2 = theta1 + delta12 + q[j2] + arm.joint_offsets[j2]
        q[j3] = theta3 - theta2 - delta23 - arm.joint_offsets[j3]
    if ops is NUMPY:
        q = [float(np.angle(np.exp(1j * v))) if k in free else float(v) for k, v in enumerate(q)]
    return q, slack


def arm_branches(mechanism: Mechanism, q: Vector) -> np.ndarray:
    """The angle psi between the two segments of each arm's closed-form inverse kinematics.

    Its sign is the arm's branch (``elbow``). From the solution above, ``psi = q_j2 +
    offset_j2 + delta12 + gamma2 - gamma1`` (numeric).

    Parameters
    ----------
    mechanism : Mechanism
    q : array_like, shape (n_q,)
        Joint angles, rad.

    Returns
    -------
    ndarray, shape (n_arms,)
        psi per arm in order, rad.
    """
    q = np.asarray(q, dtype=float)
    psis = []
    for arm in mechanism.arms:
        sl = mechanism.joint_slice(arm.name)
        angles = list(q[sl])
        free = free_joints(mechanism, arm)
        kind = mechanism.grasp_of(arm.name).kind
        j1, j2 = free[0], free[1]
        s1, delta12 = _segment(arm, angles, j1, j2, NUMPY)
        s2, _ = _segment(arm, angles, j2, arm.joint_count if kind is GraspKind.PIN else free[2], NUMPY)
        (_, g1), (_, g2) = _polar(s1, NUMPY), _polar(s2, NUMPY)
        psis.append(angles[j2] + arm.joint_offsets[j2] + delta12 + g2 - g1)
    return np.array(psis, dtype=float)


def pose_from_joints(mechanism: Mechanism, q: Vector):
    """Object pose from all joint angles, by forward kinematics.

    Of the arm whose grasp fixes the pose, or of two pin grasps (a rigid object held by
    pins: the angle of the line between the two tips).

    Parameters
    ----------
    mechanism : Mechanism
    q : array_like, shape (n_q,)
        Joint angles, rad; any back-end.

    Returns
    -------
    list, shape (pose_size,)
        Pose, m [, rad].
    """
    ops = ops_for(q)
    states = {}

    def state(name):
        if name not in states:
            states[name] = ArmState(mechanism.arm(name), q[mechanism.joint_slice(name)])
        return states[name]

    name = _pose_arm(mechanism)
    if name is not None:
        st, grasp = state(name), mechanism.grasp_of(name)
        if isinstance(mechanism.object, PointObject):
            return [st.tip[0], st.tip[1]]
        angle = st.tip_angle - grasp.angle
        r = rotate(ops, ops.cos(angle), ops.sin(angle), grasp.point)
        return [st.tip[0] - r[0], st.tip[1] - r[1], angle]
    first, second = _pin_pair(mechanism)
    t1, t2 = state(first.arm).tip, state(second.arm).tip
    body = (second.point[0] - first.point[0], second.point[1] - first.point[1])
    angle = ops.arctan2(t2[1] - t1[1], t2[0] - t1[0]) - float(np.arctan2(body[1], body[0]))
    r = rotate(ops, ops.cos(angle), ops.sin(angle), first.point)
    return [t1[0] - r[0], t1[1] - r[1], angle]


def pose_rates_from_joints(mechanism: Mechanism, q: Vector, q_dot: Vector, pose: Vector):
    """d/dt of :func:`pose_from_joints`.

    Parameters
    ----------
    mechanism : Mechanism
    q, q_dot : array_like, shape (n_q,)
        Joint angles (rad) and rates (rad/s); any back-end.
    pose : array_like, shape (pose_size,)
        The pose at q.

    Returns
    -------
    list, shape (pose_size,)
        Pose rate, m/s [, rad/s].
    """
    ops = ops_for(q, q_dot)

    def tip_velocity(name):
        sl = mechanism.joint_slice(name)
        st = ArmState(mechanism.arm(name), q[sl])
        jac = st.tip_jacobian(GraspKind.RIGID)
        rates = q_dot[sl]
        return [sum(row[k] * rates[k] for k in range(st.arm.joint_count)) for row in jac]

    name = _pose_arm(mechanism)
    if name is not None:
        v = tip_velocity(name)
        if isinstance(mechanism.object, PointObject):
            return [v[0], v[1]]
        r = rotate(ops, ops.cos(pose[2]), ops.sin(pose[2]), mechanism.grasp_of(name).point)
        return [v[0] + v[2] * r[1], v[1] - v[2] * r[0], v[2]]
    first, second = _pin_pair(mechanism)
    v1, v2 = tip_velocity(first.arm), tip_velocity(second.arm)
    st1 = ArmState(mechanism.arm(first.arm), q[mechanism.joint_slice(first.arm)])
    st2 = ArmState(mechanism.arm(second.arm), q[mechanism.joint_slice(second.arm)])
    d = (st2.tip[0] - st1.tip[0], st2.tip[1] - st1.tip[1])
    dd = (v2[0] - v1[0], v2[1] - v1[1])
    omega = (d[0] * dd[1] - d[1] * dd[0]) / (d[0] * d[0] + d[1] * d[1])
    r = rotate(ops, ops.cos(pose[2]), ops.sin(pose[2]), first.point)
    return [v1[0] + omega * r[1], v1[1] - omega * r[0], omega]


class Chart(_ChartLayout):
    """The reduced plant's independent coordinates s (size: the mobility) and the closure.

    Layout: the object pose then the self-motion joints (``Mechanism.coordinates`` None),
    or the chart arm's joints then the other arms' self-motion joints.

    Parameters
    ----------
    mechanism : Mechanism

    Attributes
    ----------
    names : tuple of str
        Each entry's name (``x``, ``y``, ``angle`` or ``arm.k``).
    size : int
        The mobility.
    """

    def __init__(self, mechanism: Mechanism):
        self.mechanism = mechanism
        self.arm = mechanism.coordinates
        motion = [j for j in mechanism.self_motion]
        if self.arm is None:
            pose_names = ["x", "y", "angle"][: mechanism.object.pose_size]
            self.names = tuple(pose_names + motion)
        else:
            arm = mechanism.arm(self.arm)
            self.names = tuple([f"{arm.name}.{k + 1}" for k in range(arm.joint_count)] + motion)
        self.size = len(self.names)
        self.motion_indices = [mechanism.joint_index(j) for j in motion]
        self.free = {a.name: free_joints(mechanism, a) for a in mechanism.arms}

    def configuration(self, s: Vector, *, what: str = "object pose"):
        """The configuration at chart coordinates s (any back-end).

        Parameters
        ----------
        s : array_like, shape (mobility,)
            Chart coordinates, m, rad.
        what : str
            How the pose is named in error messages.

        Returns
        -------
        q : list, shape (n_q,)
            Joint angles, rad.
        pose : list, shape (pose_size,)
            Object pose, m [, rad].

        Raises
        ------
        UnreachableError
            A numeric grasp point out of an arm's reach.
        """
        q, pose, _ = self.configuration_and_slack(s, what=what)
        return q, pose

    def configuration_and_slack(self, s: Vector, *, what: str = "object pose"):
        """:meth:`configuration` and, per arm it solves, the reach slack of its two-link
        inverse kinematics (:func:`~._closure_parts.reach_slack`: positive exactly where
        the numeric check accepts the point), from the same solve.

        Parameters
        ----------
        s : array_like, shape (mobility,)
            Chart coordinates, m, rad.
        what : str
            How the pose is named in error messages.

        Returns
        -------
        q : list, shape (n_q,)
            Joint angles, rad.
        pose : list, shape (pose_size,)
            Object pose, m [, rad].
        slack : list, shape (n_solved,)
            m, one per arm other than the chart's arm, in the mechanism's order.

        Raises
        ------
        UnreachableError
            A numeric grasp point out of an arm's reach.
        """
        mech = self.mechanism
        ops = ops_for(s)
        q, pose = self._unpack(s)
        if pose is None:
            pose = pose_from_joints(mech, q)
        slack = []
        for arm in mech.arms:
            if arm.name == self.arm:
                continue
            sl = mech.joint_slice(arm.name)
            grasp = mech.grasp_of(arm.name)
            target, _, _ = grasp_point_terms(mech.object, grasp, pose, [0.0] * mech.object.pose_size, ops)
            fixed = [q[k] if q[k] is not None else 0.0 for k in range(sl.start, sl.stop)]
            # a rigid object's grasp points are not its pose: say which point is out of reach
            where = what if mech.object.pose_size == 2 else f"{what}: its {arm.name} grasp point"
            q[sl], arm_slack = _arm_solve(arm, grasp.kind, target, self.free[arm.name], fixed, where)
            slack.append(arm_slack)
        return q, pose, slack

    def rates(self, q: Vector, pose: Vector, s_dot: Vector):
        """Joint and pose rates for chart rates at a configuration (any back-end).

        Parameters
        ----------
        q : sequence, shape (n_q,)
            Joint angles, rad (from :meth:`configuration`).
        pose : sequence, shape (pose_size,)
            Object pose, m [, rad].
        s_dot : array_like, shape (mobility,)
            Chart rates.

        Returns
        -------
        q_dot : list, shape (n_q,)
            Joint rates, rad/s.
        pose_dot : list, shape (pose_size,)
            Pose rate, m/s [, rad/s].
        """
        mech = self.mechanism
        ops = ops_for(s_dot, q)
        q_dot, pose_dot = self._unpack(s_dot)
        if pose_dot is None:
            pose_dot = pose_rates_from_joints(mech, q, q_dot, pose)
        for arm in mech.arms:
            if arm.name == self.arm:
                continue
            sl = mech.joint_slice(arm.name)
            grasp = mech.grasp_of(arm.name)
            _, g_t, _ = grasp_point_terms(mech.object, grasp, pose, pose_dot, ops)
            st = ArmState(arm, q[sl])
            jac = st.tip_jacobian(grasp.kind)
            free = self.free[arm.name]
            twist = [
                sum(g_t[r][c] * pose_dot[c] for c in range(mech.object.pose_size)) for r in range(len(jac))
            ]
            for k in range(arm.joint_count):
                if k not in free:
                    twist = [twist[r] - jac[r][k] * q_dot[sl.start + k] for r in range(len(jac))]
            inverse = inverse_small(ops.matrix([[jac[r][k] for k in free] for r in range(len(jac))]))
            solved = inverse @ ops.vector(twist)
            for i, k in enumerate(free):
                q_dot[sl.start + k] = solved[i]
        return q_dot, pose_dot
