"""Independent references for a planar closed chain: a full-coordinate KKT model and a
Pinocchio model, both built from a :class:`Mechanism`'s data fields only.

Nothing here calls closedchain's kinematics or dynamics (``closedchain.model.planar``,
``.closure``, ``.dynamics``); only the Mechanism's data (arms, links, object, grasps,
gravity) is read. States are generated elsewhere (the package's Chart) and checked
here with this module's own forward kinematics.

KKT formulation
---------------
Generalized coordinates ``xi = (q, x_o)``: all joint angles (arms in order, base to
tip) then the object pose ((x, y) or (x, y, phi)). Link k of an arm has absolute angle
``theta_k = base_angle + sum_{j<=k} (q_j + offset_j)``, its joint axis at ``P_{k-1}``
(``P_0`` = base, ``P_k = P_{k-1} + l_k e(theta_k)``) and its centre of mass at
``P_{k-1} + R(theta_k) com_k``. With ``v = d/dt`` of the centres (CasADi ``jtimes``):

    T = sum 1/2 m |v_c|^2 + 1/2 I omega^2 (links and object),  V = sum m g y_c,
    phi(xi) = tip_i(q_i) - (p + R(phi) r_i)  [and theta_tip_i - (phi + angle_i)], per grasp,

    M = d^2 T / d xi'^2,  C = d/dxi (dT/dxi') xi' - dT/dxi,  G = dV/dxi,  J = dphi/dxi.

Lagrange's equations with the constraint force written ``-J^T nu`` and the closure at
acceleration level give one linear system,

    [[M, J^T], [J, 0]] [xi''; nu] = [Q - C - G; -J' xi'],   Q = (tau, 0).

Sign and frame of nu: the arm-i rows of ``-J^T nu`` read ``J_tip,i^T (-nu_i)``, and a
wrench (f, m) acting ON the arm's last link at its tip (world frame) has generalized force
``J_tip,i^T (f, m)`` (the tip-position rows are the point Jacobian, the angle row is the
link angle's gradient, a row of ones). So ``-nu_i`` is the wrench the object exerts on
the arm, and by Newton's third law ``w_i = +nu_i`` is the wrench the ARM EXERTS ON THE
OBJECT, world frame, the force applied at the grasp point. Check on the object rows:
``-d phi_i / d x_o = +G_i`` with ``G_i^T = d(p + R r_i, phi + angle_i)/d x_o``, so the
object receives ``G_i w_i = (f, (R r_i) x f + m)``: the force at the grasp point plus the
couple m, i.e. m is the moment about the grasp point. nu is unique when J has full row
rank; the KKT matrix is invertible when, in addition, M is positive definite on the null
space of J (true even for massless links: there the object's mass carries the motion).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from closedchain.model.mechanism import GraspKind, RigidObject


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def arm_slices(mechanism) -> dict:
    """name -> slice of the arm's joints in q (arms in order, base to tip)."""
    out, start = {}, 0
    for arm in mechanism.arms:
        out[arm.name] = slice(start, start + len(arm.links))
        start += len(arm.links)
    return out


def _rot(angle, v):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


def _arm_bodies(arm, q):
    """[(mass, inertia, com (2,) SX, angle SX)] per link, tip (2,) SX and tip angle."""
    angle, axis, bodies = arm.base_angle, ca.DM(list(arm.base)), []
    for k, link in enumerate(arm.links):
        angle = angle + q[k] + arm.joint_offsets[k]
        bodies.append((link.mass, link.inertia, axis + _rot(angle, ca.DM(list(link.com))), angle))
        axis = axis + link.length * ca.vertcat(ca.cos(angle), ca.sin(angle))
    return bodies, axis, angle


class KKTReference:
    """The full-coordinate Lagrange/KKT model of ``mechanism`` (module docstring)."""

    def __init__(self, mechanism):
        self.mechanism = mechanism
        self.slices = arm_slices(mechanism)
        self.n_q = sum(len(a.links) for a in mechanism.arms)
        obj = mechanism.object
        self.rigid = isinstance(obj, RigidObject)
        self.pose_size = 3 if self.rigid else 2
        n = self.n_q + self.pose_size
        xi, xid = ca.SX.sym("xi", n), ca.SX.sym("xid", n)
        q, pose = xi[: self.n_q], xi[self.n_q :]
        g = mechanism.gravity
        kinetic, potential, tips = 0.0, 0.0, {}
        bodies = []
        for arm in mechanism.arms:
            arm_b, tip, tip_angle = _arm_bodies(arm, q[self.slices[arm.name]])
            bodies += arm_b
            tips[arm.name] = (tip, tip_angle)
        phi_o = pose[2] if self.rigid else 0.0
        com_o = ca.vertcat(pose[0], pose[1]) + (_rot(phi_o, ca.DM(list(obj.com))) if self.rigid else 0.0)
        bodies.append((obj.mass, obj.inertia if self.rigid else 0.0, com_o, phi_o))
        for mass, inertia, com, angle in bodies:
            v = ca.jtimes(com, xi, xid)
            omega = ca.jtimes(angle, xi, xid) if isinstance(angle, ca.SX) else 0.0
            kinetic = kinetic + 0.5 * mass * ca.dot(v, v) + 0.5 * inertia * omega**2
            potential = potential + mass * g * com[1]
        rows, self.angle_rows = [], []
        for grasp in mechanism.grasps:
            tip, tip_angle = tips[grasp.arm]
            point = ca.vertcat(pose[0], pose[1]) + (
                _rot(phi_o, ca.DM(list(grasp.point))) if self.rigid else 0.0
            )
            rows.append(tip - point)
            if grasp.kind is GraspKind.RIGID:
                self.angle_rows.append(sum(r.shape[0] for r in rows))
                rows.append(tip_angle - (phi_o + grasp.angle))
        phi = ca.vertcat(*rows)
        self.n_c = phi.shape[0]
        mass_matrix = ca.hessian(kinetic, xid)[0]
        coriolis = ca.jtimes(ca.gradient(kinetic, xid), xi, xid) - ca.gradient(kinetic, xi)
        bias = coriolis + ca.gradient(potential, xi)
        jac = ca.jacobian(phi, xi)
        jdot_xid = ca.jtimes(ca.mtimes(jac, xid), xi, xid)
        self._f = ca.Function("kkt_terms", [xi, xid], [mass_matrix, bias, jac, jdot_xid, phi])

    def terms(self, q, q_dot, pose, pose_dot):
        """(M, C + G, J, J' xi', phi) as numpy arrays at one state."""
        out = self._f(np.r_[q, pose], np.r_[q_dot, pose_dot])
        return tuple(np.array(x, dtype=float) for x in out)

    def closure_residuals(self, q, q_dot, pose, pose_dot) -> tuple[float, float]:
        """(max |phi(xi)| (angle rows wrapped), max |J xi'|) at a state."""
        _, _, jac, _, phi = self.terms(q, q_dot, pose, pose_dot)
        phi = phi.ravel()
        phi[self.angle_rows] = wrap(phi[self.angle_rows])
        return float(np.max(np.abs(phi))), float(np.max(np.abs(jac @ np.r_[q_dot, pose_dot])))

    def solve(self, q, q_dot, pose, pose_dot, tau):
        """(q_ddot (n_q,), pose_ddot, wrenches per grasp (arm on object), cond(KKT))."""
        mass_matrix, bias, jac, jdot_xid, _ = self.terms(q, q_dot, pose, pose_dot)
        n = self.n_q + self.pose_size
        kkt = np.block([[mass_matrix, jac.T], [jac, np.zeros((self.n_c, self.n_c))]])
        rhs = np.r_[np.r_[tau, np.zeros(self.pose_size)] - bias.ravel(), -jdot_xid.ravel()]
        sol = np.linalg.solve(kkt, rhs)
        nu, wrenches, row = sol[n:], [], 0
        for grasp in self.mechanism.grasps:
            size = 3 if grasp.kind is GraspKind.RIGID else 2
            wrenches.append(nu[row : row + size])
            row += size
        return sol[: self.n_q], sol[self.n_q : n], wrenches, float(np.linalg.cond(kkt))


def length_scale(mechanism) -> float:
    """Mean link length (m): the size of the chain."""
    lengths = [link.length for arm in mechanism.arms for link in arm.links]
    return float(np.mean(lengths))


def random_states(mechanism, chart, s0, rng, count):
    """``count`` consistent states (q, q_dot, pose, pose_dot, tau) near ``s0``.

    Natural scales of the chain (L the mean link length): chart positions s0 +- 0.02 L,
    angles +- 0.02 rad; rates omega_0 = sqrt(g / L) rad/s (and omega_0 L m/s), where the
    velocity products are as large as gravity; torques the typical gravity torque
    g (total mass) L / n_q, so every term of the dynamics matters at its own size.
    """
    length = length_scale(mechanism)
    g = mechanism.gravity
    omega = math.sqrt(g / length)
    total = mechanism.object.mass + sum(link.mass for a in mechanism.arms for link in a.links)
    n_q = sum(len(a.links) for a in mechanism.arms)
    torque = g * total * length / n_q
    linear = np.array([length if name in ("x", "y") else 1.0 for name in chart.names])
    states = []
    for _ in range(count):
        s = np.asarray(s0, dtype=float) + 0.02 * linear * rng.standard_normal(len(s0))
        s_dot = omega * linear * rng.standard_normal(len(s0))
        q, pose = chart.configuration(s)
        q_dot, pose_dot = chart.rates(q, pose, s_dot)
        states.append(
            tuple(np.array(x, dtype=float).ravel() for x in (q, q_dot, pose, pose_dot))
            + (torque * rng.standard_normal(n_q),)
        )
    return states


# --------------------------------------------------------------------------- Pinocchio
class PinocchioChain:
    """``mechanism`` as a Pinocchio tree plus one rigid constraint per grasp.

    Planar chains become 3-D models in the x-y plane: each arm is a chain of revolute-z
    joints under the universe (joint 1 at (base, 0) turned by base_angle + offset_1, joint
    k at (l_{k-1}, 0, 0) of link k-1 turned by offset_k, so Pinocchio's q equals ours), the
    object a free planar body (``JointModelPlanar``: q = (x, y, cos phi, sin phi), v = (R^T
    p', phi'), velocity in the body frame) or, for a point object, a prismatic x then a
    prismatic y joint. Every grasp is a ``RigidConstraintModel`` between the object
    (joint 1, at the grasp point, turned by the grasp angle) and the arm's last link at its
    tip (joint 2), expressed LOCAL_WORLD_ALIGNED: a pin is CONTACT_3D (its z row is
    identically zero: redundant), a rigid grasp CONTACT_6D (rows f_z, m_x, m_y redundant),
    so the Delassus matrix is singular and the proximal algorithm (mu > 0) is needed.
    Links lighter than ``mass_floor`` get that mass (at the link's com, inertia
    mass_floor l^2 / 12) so that Pinocchio's mass matrix is positive definite.
    """

    def __init__(self, mechanism, mass_floor=1e-9):
        import pinocchio as pin

        self.pin, self.mechanism = pin, mechanism
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, -mechanism.gravity, 0.0]), np.zeros(3))
        last = {}
        for arm in mechanism.arms:
            parent, where = 0, pin.SE3(_rz(arm.base_angle), np.r_[arm.base, 0.0])
            for k, link in enumerate(arm.links):
                place = pin.SE3(where.rotation @ _rz(arm.joint_offsets[k]), where.translation)
                parent = model.addJoint(parent, pin.JointModelRZ(), place, f"{arm.name}.{k + 1}")
                mass, inertia = link.mass, link.inertia
                if mass < mass_floor:
                    mass, inertia = mass_floor, mass_floor * link.length**2 / 12.0
                model.appendBodyToJoint(
                    parent, pin.Inertia(mass, np.r_[link.com, 0.0], inertia * np.eye(3)), pin.SE3.Identity()
                )
                where = pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
            last[arm.name] = (parent, where)
        obj = mechanism.object
        self.rigid = isinstance(obj, RigidObject)
        if self.rigid:
            body = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "object")
            model.appendBodyToJoint(
                body, pin.Inertia(obj.mass, np.r_[obj.com, 0.0], obj.inertia * np.eye(3)), pin.SE3.Identity()
            )
        else:
            slide = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "object_x")
            body = model.addJoint(slide, pin.JointModelPY(), pin.SE3.Identity(), "object_y")
            model.appendBodyToJoint(
                body, pin.Inertia(obj.mass, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity()
            )
        self.model, self.object_joint = model, body
        self.constraints = pin.StdVec_RigidConstraintModel()
        self.frames = []
        for grasp in mechanism.grasps:
            rigid = grasp.kind is GraspKind.RIGID
            on_object = pin.SE3(_rz(grasp.angle if rigid else 0.0), np.r_[grasp.point, 0.0])
            joint, at_tip = last[grasp.arm]
            c = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D if rigid else pin.ContactType.CONTACT_3D,
                model,
                body,
                on_object,
                joint,
                at_tip,
                pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
            )
            c.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(0.0, 0.0))
            self.constraints.append(c)
            self.frames.append((body, on_object, joint, at_tip, rigid))
        self.data = model.createData()
        self.datas = pin.StdVec_RigidConstraintData()
        for c in self.constraints:
            self.datas.append(c.createData())
        pin.initConstraintDynamics(model, self.data, self.constraints, self.datas)

    def state(self, q, q_dot, pose, pose_dot):
        """Pinocchio's (q, v) for our (q, q_dot, pose, pose_dot)."""
        if not self.rigid:
            return np.r_[q, pose], np.r_[q_dot, pose_dot]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        body_v = np.array([[c, s], [-s, c]]) @ pose_dot[:2]
        return np.r_[q, pose[:2], c, s], np.r_[q_dot, body_v, pose_dot[2]]

    def solve(self, q, q_dot, pose, pose_dot, tau, mu=1e-9, accuracy=1e-14, max_iter=100):
        """(q_ddot (n_q,), wrenches per grasp (arm on object, world, moment about the grasp
        point), the full Pinocchio acceleration, the stacked contact forces, iterations)."""
        pin = self.pin
        qp, vp = self.state(q, q_dot, pose, pose_dot)
        n_q = len(q)
        tau_p = np.r_[tau, np.zeros(self.model.nv - n_q)]
        settings = pin.ProximalSettings(accuracy, accuracy, mu, max_iter)
        a = pin.constraintDynamics(
            self.model, self.data, qp, vp, tau_p, self.constraints, self.datas, settings
        ).copy()
        wrenches, forces = [], []
        for d, (*_, rigid) in zip(self.datas, self.frames):
            f = d.contact_force
            forces.append(f.vector.copy() if rigid else f.linear.copy())
            wrenches.append(np.r_[f.linear[:2], f.angular[2]] if rigid else f.linear[:2].copy())
        return a[:n_q], wrenches, a, forces, settings.iter

    def equation_residual(self, q, q_dot, pose, pose_dot, tau, a, forces):
        """max |M a + nle - tau - sum_c (J_obj,c - J_tip,c)^T f_c|, with J the 6-D
        LOCAL_WORLD_ALIGNED Jacobians of the two constraint frames (object side, tip side):
        zero iff f_c acts ON THE OBJECT at the grasp point in world axes (its moment about
        the grasp point) and -f_c on the arm's tip."""
        pin, model = self.pin, self.model
        qp, vp = self.state(q, q_dot, pose, pose_dot)
        data = model.createData()
        mass_matrix = pin.crba(model, data, qp)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        nle = pin.nonLinearEffects(model, data, qp, vp)
        pin.computeJointJacobians(model, data, qp)
        residual = mass_matrix @ a + nle - np.r_[tau, np.zeros(model.nv - len(q))]
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for (body, on_object, joint, at_tip, rigid), f in zip(self.frames, forces):
            j_obj = _frame_jacobian(pin, model, data, body, on_object, lwa)
            j_tip = _frame_jacobian(pin, model, data, joint, at_tip, lwa)
            rows = slice(0, 6) if rigid else slice(0, 3)
            residual -= (j_obj[rows] - j_tip[rows]).T @ f
        return float(np.max(np.abs(residual)))


def _frame_jacobian(pin, model, data, joint, placement, frame):
    """6 x nv Jacobian of a point fixed at ``placement`` on ``joint``, in ``frame``."""
    j_local = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL)
    j_point = placement.inverse().toActionMatrix() @ j_local  # the point's LOCAL
    if frame == pin.ReferenceFrame.LOCAL:
        return j_point
    rotation = (data.oMi[joint] * placement).rotation
    out = np.zeros_like(j_point)
    out[:3], out[3:] = rotation @ j_point[:3], rotation @ j_point[3:]
    return out


def _rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
