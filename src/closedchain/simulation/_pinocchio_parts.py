"""Private parts of :mod:`.pinocchio_plant` (whose module docstring gives the model): the
tree's builder, the frames' lookup and the closure residual of the grasp frames."""

from __future__ import annotations

import math

import numpy as np

from ..model.mechanism import GraspKind, RigidObject
from ._engine_common import closure_residual

#: Inertia of a link about its own axis relative to that about z (unused in the plane).
ROD_AXIAL = 1e-2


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
