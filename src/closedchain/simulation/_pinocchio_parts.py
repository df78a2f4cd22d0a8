"""Private parts of :mod:`.pinocchio_plant` (whose module docstring gives the model): the
tree's builder, the frames' lookup, the grasp constraints, the proximal solver's work
space, the constrained dynamics call and the readout (grasp wrenches and the closure
residual of the grasp frames)."""

from __future__ import annotations

import math

import numpy as np

from ..model.mechanism import GraspKind, RigidObject
from ._engine_common import closure_residual
from .plant import Observation

#: Inertia of a link about its own axis relative to that about z (unused in the plane).
ROD_AXIAL = 1e-2
#: Proximal settings: regularisation mu, stop when lambda changes < 1e-10 N, at most 10 iterations.
PROXIMAL_MU, PROXIMAL_ACCURACY, PROXIMAL_MAX_ITER = 1e-8, 1e-10, 10


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _inertia(pin, mass, com, izz):
    return pin.Inertia(float(mass), np.array([com[0], com[1], 0.0]), np.diag([ROD_AXIAL * izz, izz, izz]))


def build_model(pin, mechanism, object_joints):
    """The ``pinocchio.Model`` of :func:`~.pinocchio_plant.mechanism_pinocchio_model` for an
    engine mechanism (massless links already given a mass); ``object_joints``: the names of
    the object's x, y [and angle] joints."""
    robot = pin.Model()
    robot.name = str(mechanism.name)
    robot.gravity = pin.Motion(np.array([0.0, -mechanism.gravity, 0.0]), np.zeros(3))
    frame_type = pin.FrameType.OP_FRAME
    for arm in mechanism.arms:
        parent = 0
        for k, link in enumerate(arm.links):
            if k == 0:
                place = pin.SE3(
                    _rz(arm.base_angle + arm.joint_offsets[0]), np.array([arm.base[0], arm.base[1], 0.0])
                )
            else:
                place = pin.SE3(_rz(arm.joint_offsets[k]), np.array([arm.links[k - 1].length, 0.0, 0.0]))
            parent = robot.addJoint(parent, pin.JointModelRZ(), place, f"{arm.name}.{k + 1}")
            robot.appendBodyToJoint(
                parent, _inertia(pin, link.mass, link.com, link.inertia), pin.SE3.Identity()
            )
        tip = pin.SE3(np.eye(3), np.array([arm.links[-1].length, 0.0, 0.0]))
        robot.addFrame(pin.Frame(f"{arm.name}.tip", parent, tip, frame_type), False)
    obj = mechanism.object
    body = robot.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), object_joints[0])
    body = robot.addJoint(body, pin.JointModelPY(), pin.SE3.Identity(), object_joints[1])
    if isinstance(obj, RigidObject):
        body = robot.addJoint(body, pin.JointModelRZ(), pin.SE3.Identity(), object_joints[2])
        inertia = pin.Inertia(
            obj.mass,
            np.array([obj.com[0], obj.com[1], 0.0]),
            np.diag([obj.inertia / 2, obj.inertia / 2, obj.inertia]),
        )
    else:
        inertia = pin.Inertia(obj.mass, np.zeros(3), np.zeros((3, 3)))
    robot.appendBodyToJoint(body, inertia, pin.SE3.Identity())
    for grasp in mechanism.grasps:
        angle = grasp.angle if grasp.kind is GraspKind.RIGID else 0.0
        place = pin.SE3(_rz(angle), np.array([grasp.point[0], grasp.point[1], 0.0]))
        robot.addFrame(pin.Frame(f"object@{grasp.arm}", body, place, frame_type), False)
    return robot


def _frame(robot, name: str):
    frame = robot.frames[robot.getFrameId(name)]
    return frame.parentJoint, frame.placement


def frames_residual(mechanism, placements, frames) -> float:
    """The largest grasp residual, m (:func:`~._engine_common.closure_residual`), of the tip
    and object frames ``frames`` [((joint, placement) of arm.tip, of object@arm), ...] at
    the joint placements ``placements`` (``Data.oMi``)."""

    def frame(joint_and_place):
        joint, place = joint_and_place
        world = placements[joint] * place
        return world.translation[0:2], math.atan2(world.rotation[1, 0], world.rotation[0, 0])

    return closure_residual(mechanism, [frame(t) for t, _ in frames], [frame(o) for _, o in frames])


def constraint_models(pin, robot, grasps, w: float):
    """The ``StdVec_RigidConstraintModel`` of :func:`~.pinocchio_plant.grasp_constraints`:
    one per grasp of ``grasps`` on ``robot``, Baumgarte gains Kp = w^2 (1/s^2), Kd = 2 w (1/s)
    for ``w`` rad/s (already checked)."""
    constraints = pin.StdVec_RigidConstraintModel()
    for grasp in grasps:
        kind = pin.ContactType.CONTACT_6D if grasp.kind is GraspKind.RIGID else pin.ContactType.CONTACT_3D
        c = pin.RigidConstraintModel(
            kind,
            robot,
            *_frame(robot, f"object@{grasp.arm}"),
            *_frame(robot, f"{grasp.arm}.tip"),
            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        )
        c.name = f"grasp.{grasp.arm}"
        c.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(w * w, 2.0 * w))
        constraints.append(c)
    return constraints


def workspace(pin, robot, constraints) -> tuple:
    """Fresh work space of :meth:`~.pinocchio_plant.PinocchioPlant.new_workspace`: (Data,
    constraint datas, ProximalSettings of :data:`PROXIMAL_MU` and the stops)."""
    pin_data = robot.createData()
    datas = pin.StdVec_RigidConstraintData()
    for constraint in constraints:
        datas.append(constraint.createData())
    pin.initConstraintDynamics(robot, pin_data, constraints, datas)
    settings = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_ACCURACY, PROXIMAL_MU, PROXIMAL_MAX_ITER)
    return pin_data, datas, settings


def constraint_dynamics(parts: dict, data, q, v, full_torque) -> np.ndarray:
    """The accelerations (nv,) of ``constraintDynamics`` at (q, v) under the generalized
    torques ``full_torque`` (nv,), in the plant's work space ``data``; ``parts``: the
    plant's ``module``, ``robot`` and ``constraints``."""
    pin = parts["module"]
    return pin.constraintDynamics(
        parts["robot"],
        data.pin_data,
        q,
        v,
        full_torque,
        parts["constraints"],
        data.constraint_datas,
        data.settings,
    ).copy()


def readout(mechanism, data, frames) -> Observation:
    """The :class:`~.plant.Observation` of :meth:`~.pinocchio_plant.PinocchioPlant.observe`
    once ``constraintDynamics`` ran at the data's state: the wrenches from each grasp's
    ``contact_force`` ((fx, fy) N per pin, (fx, fy, m) N, N m per rigid grasp) and the
    closure residual of the grasp ``frames``."""
    n = mechanism.joint_count
    wrenches = []
    for grasp, constraint in zip(mechanism.grasps, data.constraint_datas):
        f = constraint.contact_force
        wrenches.append(
            np.array([f.linear[0], f.linear[1], f.angular[2]])
            if grasp.kind is GraspKind.RIGID
            else f.linear[0:2].copy()
        )
    return Observation(
        theta=data.q[:n].copy(),
        theta_dot=data.v[:n].copy(),
        torque=data.tau.copy(),
        pose=data.q[n:].copy(),
        pose_dot=data.v[n:].copy(),
        wrenches=np.concatenate(wrenches),
        closure_error=frames_residual(mechanism, data.pin_data.oMi, frames),
    )
