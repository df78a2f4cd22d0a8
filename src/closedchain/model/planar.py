"""Kinematics and dynamics of one planar serial arm and of the object, for any back-end.

Written on scalars (numpy floats, CasADi SX or sympy expressions), so each equation
exists once and serves numbers, generated code and symbolic checks alike. Notation of
:mod:`.mechanism`: link k has absolute angle ``theta_k = base_angle + sum_{j<=k} (q_j +
offset_j)``; ``R(theta) s`` rotates a link-frame vector ``s`` into the world;
``perp(v) = (-v_y, v_x)``.

For a point fixed on link k at ``s`` (link frame), with ``P_{j-1}`` the axis of joint j:

* position ``p = base + sum_{j<k} l_j e(theta_j) + R(theta_k) s``;
* Jacobian column j (j <= k): ``perp(p - P_{j-1})`` (joint j turns everything distal);
* velocity product (the acceleration at zero q''):
  ``a_vp = -sum_{j<=k} omega_j^2 seg_j`` with ``omega_j = sum_{m<=j} q'_m`` and
  ``seg_j`` the world vector of link j's part of the path to the point.

Dynamics of a set of rigid bodies (Kane's / d'Alembert's form, exact for planar
motion where omega x I omega = 0): a body of mass m and inertia I about its centre of
mass, whose centre moves with ``v = J_v q'`` and rotates with ``omega = J_w q'``, adds
``m J_v^T J_v + I J_w^T J_w`` to the inertia matrix and
``m J_v^T (a_vp + g e_y)`` to the bias (velocity products and weight) [Featherstone,
Rigid Body Dynamics Algorithms (2008), Sec. 3.3; the planar case of Kane's equations].
"""

from __future__ import annotations

from .._types import Vector
from ._ops import ops_for
from .mechanism import Arm, GraspKind, RigidObject

__all__ = ["ArmState", "body_terms", "grasp_point_terms", "object_terms", "rotate"]


def rotate(ops, angle_cos, angle_sin, vector: Vector):
    """R(theta) v for a 2-vector, given cos(theta) and sin(theta).

    Parameters
    ----------
    ops : module-like
        The back-end's operations (unused: pure arithmetic).
    angle_cos, angle_sin : scalar
        cos(theta) and sin(theta) of the rotation angle.
    vector : sequence, shape (2,)
        Any unit (m in this package).

    Returns
    -------
    tuple, shape (2,)
        The rotated vector, same unit.
    """
    return (angle_cos * vector[0] - angle_sin * vector[1], angle_sin * vector[0] + angle_cos * vector[1])


class ArmState:
    """One arm at given joint angles and (optional) rates.

    Holds the link angles, their sines and cosines and the joint axes once, so every
    quantity below reuses them (in a generated graph: shared subexpressions). Link and
    joint indices below are 0-based; results are nested lists of back-end scalars.

    Parameters
    ----------
    arm : Arm
    q : sequence, shape (n_arm,)
        Joint angles, rad; numpy, CasADi or sympy.
    q_dot : sequence, shape (n_arm,), optional
        Joint rates, rad/s (needed for the velocity products and dynamics).
    """

    def __init__(self, arm: Arm, q: Vector, q_dot: Vector = None):
        self.arm = arm
        self.ops = ops_for(q, q_dot) if q_dot is not None else ops_for(q)
        n = arm.joint_count
        angles, total = [], arm.base_angle
        for k in range(n):
            total = total + q[k] + arm.joint_offsets[k]
            angles.append(total)
        self.angles = angles
        self.cos = [self.ops.cos(a) for a in angles]
        self.sin = [self.ops.sin(a) for a in angles]
        points = [arm.base]
        for k in range(n):
            length = arm.links[k].length
            points.append((points[-1][0] + length * self.cos[k], points[-1][1] + length * self.sin[k]))
        self.points = points  # joint axes P_0 .. P_{n-1}, then the tip
        if q_dot is not None:
            rates, acc = [], 0.0
            for k in range(n):
                acc = acc + q_dot[k]
                rates.append(acc)
            self.rates = rates  # omega_k = sum_{j<=k} q'_j (rad/s)
            self.q_dot = q_dot

    # --------------------------------------------------------------- points
    def point(self, k: int, local) -> tuple:
        """World position of a point fixed on link k.

        Parameters
        ----------
        k : int
            Link, 0-based.
        local : sequence, shape (2,)
            The point in link k's frame, m.

        Returns
        -------
        tuple, shape (2,)
            m.
        """
        offset = rotate(self.ops, self.cos[k], self.sin[k], local)
        return (self.points[k][0] + offset[0], self.points[k][1] + offset[1])

    def point_jacobian(self, k: int, local) -> list[list]:
        """d point / d q of a point fixed on link k; zero beyond link k.

        Parameters
        ----------
        k : int
            Link, 0-based.
        local : sequence, shape (2,)
            The point in link k's frame, m.

        Returns
        -------
        list of list, shape (2, n_arm)
            m/rad.
        """
        p = self.point(k, local)
        n = self.arm.joint_count
        rows = [[0.0] * n, [0.0] * n]
        for j in range(k + 1):
            rows[0][j] = -(p[1] - self.points[j][1])
            rows[1][j] = p[0] - self.points[j][0]
        return rows

    def point_velocity_product(self, k: int, local) -> tuple:
        """The point's acceleration at q'' = 0: -sum_{j<=k} omega_j^2 seg_j.

        Parameters
        ----------
        k : int
            Link, 0-based.
        local : sequence, shape (2,)
            The point in link k's frame, m.

        Returns
        -------
        tuple, shape (2,)
            m/s^2.
        """
        ax, ay = 0.0, 0.0
        for j in range(k + 1):
            if j < k:
                length = self.arm.links[j].length
                seg = (length * self.cos[j], length * self.sin[j])
            else:
                seg = rotate(self.ops, self.cos[k], self.sin[k], local)
            w2 = self.rates[j] * self.rates[j]
            ax, ay = ax - w2 * seg[0], ay - w2 * seg[1]
        return ax, ay

    # ------------------------------------------------------------------ tip
    @property
    def tip(self) -> tuple:
        """Tip position (2,), m."""
        return self.points[-1]

    @property
    def tip_angle(self):
        """Absolute angle of the last link, rad."""
        return self.angles[-1]

    def tip_pose(self, kind: GraspKind) -> list:
        """Tip position, and its angle for a rigid grasp: the grasp's constrained coordinates.

        Parameters
        ----------
        kind : GraspKind
            The arm's grasp: c = 2 for a pin, 3 for a rigid grasp.

        Returns
        -------
        list, shape (c,)
            m [, rad].
        """
        return [*self.tip] + ([self.tip_angle] if kind is GraspKind.RIGID else [])

    def tip_jacobian(self, kind: GraspKind) -> list[list]:
        """d tip_pose / d q: position rows, and a row of ones for the angle.

        Parameters
        ----------
        kind : GraspKind
            The arm's grasp: c = 2 for a pin, 3 for a rigid grasp.

        Returns
        -------
        list of list, shape (c, n_arm)
            m/rad (position rows), 1 (angle row).
        """
        n = self.arm.joint_count
        rows = self.point_jacobian(n - 1, (self.arm.links[-1].length, 0.0))
        return rows + ([[1.0] * n] if kind is GraspKind.RIGID else [])

    def tip_velocity_product(self, kind: GraspKind) -> list:
        """d/dt (tip Jacobian) q': the tip's acceleration at q'' = 0 (angle: 0).

        Parameters
        ----------
        kind : GraspKind
            The arm's grasp: c = 2 for a pin, 3 for a rigid grasp.

        Returns
        -------
        list, shape (c,)
            m/s^2 [, rad/s^2].
        """
        n = self.arm.joint_count
        a = self.point_velocity_product(n - 1, (self.arm.links[-1].length, 0.0))
        return [*a] + ([0.0] if kind is GraspKind.RIGID else [])

    # ------------------------------------------------------------- dynamics
    def dynamics_terms(self, gravity) -> tuple[list[list], list]:
        """Inertia matrix and bias of the arm's links: M q'' + h = torques (free arm).

        Parameters
        ----------
        gravity : float
            m/s^2 along -y.

        Returns
        -------
        M : list of list, shape (n_arm, n_arm)
            kg m^2.
        h : list, shape (n_arm,)
            N m (velocity products and weight).
        """
        n = self.arm.joint_count
        mass_matrix = [[0.0] * n for _ in range(n)]
        bias = [0.0] * n
        for k, link in enumerate(self.arm.links):
            if _is_zero(link.mass) and _is_zero(link.inertia):
                continue
            jac_v = self.point_jacobian(k, link.com)
            jac_w = [1.0] * (k + 1) + [0.0] * (n - k - 1)
            a_vp = self.point_velocity_product(k, link.com)
            body_terms(mass_matrix, bias, link.mass, link.inertia, jac_v, jac_w, a_vp, gravity)
        return mass_matrix, bias


def _is_zero(value) -> bool:
    return isinstance(value, (int, float)) and value == 0.0


def body_terms(mass_matrix, bias, mass, inertia, jac_v, jac_w, a_vp, gravity) -> None:
    """Add one body's terms to an inertia matrix and a bias, in place (module docstring).

    Adds ``m J_v^T J_v + I J_w^T J_w`` to ``mass_matrix`` and ``m J_v^T (a_vp + g e_y)``
    to ``bias`` [Featherstone (2008), Sec. 3.3].

    Parameters
    ----------
    mass_matrix : list of list, shape (n, n)
        kg m^2 (nested lists, modified).
    bias : list, shape (n,)
        N m (modified).
    mass : float
        kg.
    inertia : float
        About the centre of mass, kg m^2.
    jac_v : list of list, shape (2, n)
        Centre-of-mass velocity Jacobian, m/rad.
    jac_w : list, shape (n,)
        Angular velocity Jacobian.
    a_vp : sequence, shape (2,)
        Centre-of-mass acceleration at zero q'', m/s^2.
    gravity : float
        m/s^2 along -y.
    """
    n = len(bias)
    load = (a_vp[0], a_vp[1] + gravity)
    for i in range(n):
        if not (_is_zero(jac_v[0][i]) and _is_zero(jac_v[1][i])):
            bias[i] = bias[i] + mass * (jac_v[0][i] * load[0] + jac_v[1][i] * load[1])
        for j in range(n):
            term = mass * (jac_v[0][i] * jac_v[0][j] + jac_v[1][i] * jac_v[1][j])
            if not (_is_zero(jac_w[i]) or _is_zero(jac_w[j]) or _is_zero(inertia)):
                term = term + inertia * jac_w[i] * jac_w[j]
            mass_matrix[i][j] = mass_matrix[i][j] + term


def object_terms(obj, pose: Vector, pose_dot: Vector, gravity, ops=None) -> tuple[list[list], list]:
    """The object's inertia and bias in pose coordinates: M_o x_o'' + h_o = G w.

    Point object: M_o = m I, h_o = (0, m g). Rigid object with centre of mass c (object
    frame): the centre moves with J_v = [I, perp(R c)], a_vp = -phi'^2 R c, J_w = (0, 0, 1).

    Parameters
    ----------
    obj : PointObject or RigidObject
    pose, pose_dot : sequence, shape (pose_size,)
        Pose (m [, rad]) and rate (m/s [, rad/s]); any back-end.
    gravity : float
        m/s^2 along -y.
    ops : module-like, optional
        The back-end (default: that of the pose).

    Returns
    -------
    M_o : list of list, shape (pose_size, pose_size)
        kg [, kg m, kg m^2].
    h_o : list, shape (pose_size,)
        N [, N m].
    """
    ops = ops or ops_for(pose, pose_dot)
    size = obj.pose_size
    mass_matrix = [[0.0] * size for _ in range(size)]
    bias = [0.0] * size
    if not isinstance(obj, RigidObject):
        jac_v = [[1.0, 0.0], [0.0, 1.0]]
        body_terms(mass_matrix, bias, obj.mass, 0.0, jac_v, [0.0, 0.0], (0.0, 0.0), gravity)
        return mass_matrix, bias
    c, s = ops.cos(pose[2]), ops.sin(pose[2])
    arm_c = rotate(ops, c, s, obj.com)
    jac_v = [[1.0, 0.0, -arm_c[1]], [0.0, 1.0, arm_c[0]]]
    w2 = pose_dot[2] * pose_dot[2]
    body_terms(
        mass_matrix,
        bias,
        obj.mass,
        obj.inertia,
        jac_v,
        [0.0, 0.0, 1.0],
        (-w2 * arm_c[0], -w2 * arm_c[1]),
        gravity,
    )
    return mass_matrix, bias


def grasp_point_terms(obj, grasp, pose: Vector, pose_dot: Vector, ops=None) -> tuple[list, list[list], list]:
    """The grasp's constrained coordinates as functions of the object pose x_o.

    The generalized force of a grasp wrench w on the object is G w: the force, and for a
    rigid object the moment about the frame origin (R r) x f + moment.

    Parameters
    ----------
    obj : PointObject or RigidObject
    grasp : Grasp
    pose, pose_dot : sequence, shape (pose_size,)
        Pose (m [, rad]) and rate (m/s [, rad/s]); any back-end.
    ops : module-like, optional
        The back-end (default: that of the pose).

    Returns
    -------
    target : list, shape (c,)
        Grasp point position, m [, and the tip angle the grasp demands, rad].
    G_T : list of list, shape (c, pose_size)
        G^T = d target / d x_o.
    d : list, shape (c,)
        d/dt(G^T) x_o', the target's acceleration at x_o'' = 0, m/s^2 [, rad/s^2].
    """
    if not isinstance(obj, RigidObject):
        return [pose[0], pose[1]], [[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0]
    ops = ops or ops_for(pose, pose_dot)
    c, s = ops.cos(pose[2]), ops.sin(pose[2])
    r = rotate(ops, c, s, grasp.point)
    target = [pose[0] + r[0], pose[1] + r[1]]
    g_t = [[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]]
    w2 = pose_dot[2] * pose_dot[2]
    d = [-w2 * r[0], -w2 * r[1]]
    if grasp.kind is GraspKind.RIGID:
        target.append(pose[2] + grasp.angle)
        g_t.append([0.0, 0.0, 1.0])
        d.append(0.0)
    return target, g_t, d
