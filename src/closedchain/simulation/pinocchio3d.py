"""A 3-D closed chain (:class:`~closedchain.model.mechanism3d.Mechanism3D`) as one
Pinocchio tree plus rigid grasp constraints: the independent reference for the model's
constrained dynamics, and the base of the 3-D Pinocchio plant.

* Model (:func:`pinocchio_model_3d`), built in code from the same URDF files: per arm,
  ``buildModelFromUrdf`` (kinematics and inertias, no meshes) reduced by
  ``buildReducedModel`` at the arm's locked joints, its first joint placed at the arm's
  base pose; its joints copied under the universe as ``arm.joint`` (placements and
  inertias as Pinocchio read them, so nothing of the project's parser is reused); frame
  ``arm.tip`` at the tip link (and tip offset). Then the object: a ``JointModelFreeFlyer``
  ``object`` (q = position, quaternion (x, y, z, w); v = the frame origin's velocity and
  the angular velocity in object axes) carrying the body's inertia, frames ``object@arm``
  at each grasp frame and ``object.com`` at the centre of mass (world-parallel axes at
  q = neutral: object axes).
* Grasps (:func:`grasp_constraints_3d`): one ``RigidConstraintModel`` per grasp between
  ``object@arm`` (joint 1: ``contact_force`` is the wrench ON THE OBJECT) and
  ``arm.tip`` (joint 2): CONTACT_6D (rigid) or CONTACT_3D (point), in the reference frame
  asked (LOCAL_WORLD_ALIGNED: world axes at the grasp point, the model's convention;
  LOCAL: the grasp frame's axes, rotated to the world by :func:`constraint_dynamics_3d`).
"""

from __future__ import annotations

import numpy as np

from ..model.closure3d import object_state_3d
from ..model.dynamics3d import ChainMotion3D
from ..model.mechanism3d import GraspKind3D, Mechanism3D
from ..model.urdf import quaternion_matrix
from ._engine_common import import_engine

__all__ = [
    "constraint_dynamics_3d",
    "constraint_workspace_3d",
    "contact_wrenches_3d",
    "grasp_constraints_3d",
    "pinocchio_model_3d",
    "pinocchio_state_3d",
    "reduced_arm_model",
]


def reduced_arm_model(arm):
    """Pinocchio's model of ``arm``'s URDF (kinematics and inertias, no meshes), its
    locked joints removed by ``buildReducedModel`` at their values; the base is not placed
    (the URDF's root at the world origin).

    Parameters
    ----------
    arm : UrdfArm
        Its URDF, locked joints (rad or m) and chain.

    Returns
    -------
    pinocchio.Model

    Raises
    ------
    MissingDependencyError
        Pinocchio is not installed.
    """
    pin = import_engine("pinocchio")
    full = pin.buildModelFromUrdf(arm.urdf)
    locked = dict(arm.locked)
    q0 = pin.neutral(full)
    for name, value in locked.items():
        q0[full.joints[full.getJointId(name)].idx_q] = value
    return pin.buildReducedModel(full, [full.getJointId(k) for k in locked], q0) if locked else full


def _arm_model(pin, arm):
    """The arm's reduced Pinocchio model, base placed, and its tip (joint, placement)."""
    model = reduced_arm_model(arm)
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != list(arm.joint_names):
        raise ValueError(
            f"arm {arm.name!r}: Pinocchio's joints {names} are not the chain {list(arm.joint_names)}"
        )
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    root_to_base = data.oMf[model.getFrameId(arm.base_link)]
    base = pin.XYZQUATToSE3(np.array([*arm.base_position, *arm.base_orientation]))
    model.jointPlacements[1] = base * root_to_base.inverse() * model.jointPlacements[1]
    tip = model.frames[model.getFrameId(arm.tip_link)]
    offset = pin.SE3(quaternion_matrix(arm.tip_orientation), np.array(arm.tip_position))
    return model, tip.parentJoint, tip.placement * offset


def pinocchio_model_3d(mechanism: Mechanism3D):
    """The ``pinocchio.Model`` of the chain (module docstring): arms' joints first, in
    :attr:`Mechanism3D.joint_names` order, then the free-flyer object; gravity set.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.

    Returns
    -------
    pinocchio.Model
        n_q + 7 configuration and n_q + 6 velocity entries.

    Raises
    ------
    MissingDependencyError
        Pinocchio is not installed.
    """
    pin = import_engine("pinocchio")
    robot = pin.Model()
    robot.name = "closed_chain_3d"
    for arm in mechanism.arms:
        model, tip_joint, tip_placement = _arm_model(pin, arm)
        mapped = {0: 0}
        for j in range(1, model.njoints):
            jid = robot.addJoint(
                mapped[model.parents[j]],
                model.joints[j],
                model.jointPlacements[j],
                f"{arm.name}.{model.names[j]}",
            )
            robot.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
            mapped[j] = jid
        robot.addFrame(pin.Frame(f"{arm.name}.tip", mapped[tip_joint], tip_placement, pin.FrameType.OP_FRAME))
    body = mechanism.object
    jid = robot.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
    robot.appendBodyToJoint(
        jid, pin.Inertia(body.mass, np.array(body.com), np.array(body.inertia)), pin.SE3.Identity()
    )
    for grasp in mechanism.grasps:
        placement = pin.SE3(grasp.rotation, np.array(grasp.position))
        robot.addFrame(pin.Frame(f"object@{grasp.arm}", jid, placement, pin.FrameType.OP_FRAME))
    robot.addFrame(
        pin.Frame("object.com", jid, pin.SE3(np.eye(3), np.array(body.com)), pin.FrameType.OP_FRAME)
    )
    robot.gravity.linear[:] = mechanism.gravity
    return robot


def _frame(robot, name):
    frame = robot.frames[robot.getFrameId(name)]
    return frame.parentJoint, frame.placement


def grasp_constraints_3d(robot, mechanism: Mechanism3D, *, reference: str = "local_world_aligned"):
    """One ``RigidConstraintModel`` per grasp (grasp order) on ``robot``
    (:func:`pinocchio_model_3d`), expressed in ``reference`` ("local_world_aligned" or
    "local"), no Baumgarte correction.

    Parameters
    ----------
    robot : pinocchio.Model
        :func:`pinocchio_model_3d` of ``mechanism``.
    mechanism : Mechanism3D
        The chain.
    reference : str
        "local_world_aligned" or "local".

    Returns
    -------
    pinocchio.StdVec_RigidConstraintModel
        One per grasp, named ``grasp.<arm>``.
    """
    pin = import_engine("pinocchio")
    frame = {
        "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        "local": pin.ReferenceFrame.LOCAL,
    }[reference]
    constraints = pin.StdVec_RigidConstraintModel()
    for grasp in mechanism.grasps:
        kind = pin.ContactType.CONTACT_6D if grasp.kind is GraspKind3D.RIGID else pin.ContactType.CONTACT_3D
        c = pin.RigidConstraintModel(
            kind, robot, *_frame(robot, f"object@{grasp.arm}"), *_frame(robot, f"{grasp.arm}.tip"), frame
        )
        c.name = f"grasp.{grasp.arm}"
        constraints.append(c)
    return constraints


def pinocchio_state_3d(mechanism: Mechanism3D, q, q_dot):
    """Pinocchio's (q, v) of the chain's state: the object's pose and twist from the
    model's chart (:func:`~closedchain.model.closure3d.object_state_3d`).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q : array_like, shape (n_q,)
        Joint angles, rad.
    q_dot : array_like, shape (n_q,)
        Their rates, rad/s.

    Returns
    -------
    q_pin : ndarray, shape (n_q + 7,)
        q, the object frame's origin (m) and quaternion (x, y, z, w).
    v_pin : ndarray, shape (n_q + 6,)
        q_dot, the origin's velocity (m/s) and the angular velocity (rad/s), object axes.
    """
    pin = import_engine("pinocchio")
    state = object_state_3d(mechanism, q, q_dot)
    rotation = state.rotation
    origin_velocity = state.velocity - np.cross(state.angular_velocity, state.com - state.position)
    quaternion = pin.Quaternion(rotation).coeffs()
    return (
        np.concatenate([q, state.position, quaternion]),
        np.concatenate([q_dot, rotation.T @ origin_velocity, rotation.T @ state.angular_velocity]),
    )


def constraint_workspace_3d(robot, constraints):
    """A fresh ``(Data, StdVec_RigidConstraintData)`` of ``robot`` and its ``constraints``,
    initialised for ``constraintDynamics``.

    Parameters
    ----------
    robot : pinocchio.Model
    constraints : pinocchio.StdVec_RigidConstraintModel
        :func:`grasp_constraints_3d`.

    Returns
    -------
    data : pinocchio.Data
    datas : pinocchio.StdVec_RigidConstraintData
    """
    pin = import_engine("pinocchio")
    data = robot.createData()
    datas = pin.StdVec_RigidConstraintData()
    for constraint in constraints:
        datas.append(constraint.createData())
    pin.initConstraintDynamics(robot, data, constraints, datas)
    return data, datas


def contact_wrenches_3d(mechanism: Mechanism3D, constraints, datas) -> tuple:
    """Per grasp (grasp order), the wrench (c,) ON THE OBJECT at the grasp point in world
    axes (force N [, moment N m]) from the ``contact_force`` of the last
    ``constraintDynamics`` call: as is for LOCAL_WORLD_ALIGNED constraints, turned by the
    grasp frame's rotation (``oMc1``) for LOCAL ones.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    constraints : pinocchio.StdVec_RigidConstraintModel
    datas : pinocchio.StdVec_RigidConstraintData
        After a ``constraintDynamics`` call.

    Returns
    -------
    tuple of ndarray
        One per grasp, shape (c,) (6 rigid, 3 point): N [, N m].
    """
    pin = import_engine("pinocchio")
    wrenches = []
    for grasp, constraint, cdata in zip(mechanism.grasps, constraints, datas):
        force = cdata.contact_force
        wrench = np.concatenate([force.linear, force.angular])
        if constraint.reference_frame == pin.ReferenceFrame.LOCAL:
            turn = cdata.oMc1.rotation
            wrench = np.concatenate([turn @ force.linear, turn @ force.angular])
        wrenches.append(wrench[: grasp.kind.constraints])
    return tuple(wrenches)


def constraint_dynamics_3d(
    mechanism: Mechanism3D, robot, constraints, q, q_dot, tau, *, settings=None
) -> ChainMotion3D:
    """Pinocchio's ``constraintDynamics`` at the chain's state, in the model's conventions
    (:class:`~closedchain.model.dynamics3d.ChainMotion3D`): joint accelerations, the centre
    of mass's classical acceleration and angular acceleration (world), and per grasp the
    contact force on the object at the grasp point in world axes.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    robot : pinocchio.Model
        :func:`pinocchio_model_3d` of ``mechanism``.
    constraints : pinocchio.StdVec_RigidConstraintModel
        :func:`grasp_constraints_3d`.
    q, q_dot : array_like, shape (n_q,)
        rad, rad/s (closure-consistent).
    tau : array_like, shape (n_q,)
        N m.
    settings : pinocchio.ProximalSettings, optional
        Default: accuracy 1e-14, no regularization, one iteration.

    Returns
    -------
    ChainMotion3D
        Its arrays as :class:`~closedchain.model.dynamics3d.ChainMotion3D` documents them.
    """
    pin = import_engine("pinocchio")
    data, datas = constraint_workspace_3d(robot, constraints)
    settings = settings or pin.ProximalSettings(1e-14, 0.0, 1)
    q_pin, v_pin = pinocchio_state_3d(mechanism, q, q_dot)
    tau_pin = np.concatenate([tau, np.zeros(6)])
    a_pin = pin.constraintDynamics(robot, data, q_pin, v_pin, tau_pin, constraints, datas, settings).copy()
    pin.forwardKinematics(robot, data, q_pin, v_pin, a_pin)
    pin.updateFramePlacements(robot, data)
    com = pin.getFrameClassicalAcceleration(
        robot, data, robot.getFrameId("object.com"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    n = mechanism.joint_count
    return ChainMotion3D(
        a_pin[:n],
        np.concatenate([com.linear, com.angular]),
        contact_wrenches_3d(mechanism, constraints, datas),
    )
