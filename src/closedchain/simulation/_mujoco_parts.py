"""Private parts of :mod:`.mujoco_plant` (whose module docstring gives the layout and the
readout): the planar MJCF's pieces (numbers, links, arms and the object as XML strings)
and the document made of them, the model's name-to-address table, the data at rest, and
the readout: the grasp wrenches read from the constraint rows and the closure residual
of the sites' frames."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..model.mechanism import GraspKind, RigidObject
from ._engine_common import closure_residual, quaternion_z
from .plant import Observation

#: A point object's (unused: it has no hinge) inertia per kg, kg m^2 / kg: MuJoCo rejects
#: moving bodies whose inertia is below mjMINVAL.
OBJECT_GYRATION2 = 1e-8
#: Inertia of a link about its own axis relative to that about z (a valid inertia; unused
#: in the plane).
ROD_AXIAL = 1e-2
#: Inertia floor of a link with mass but no inertia, relative to m l^2 (MuJoCo's check again;
#: changes the dynamics by that relative amount).
INERTIA_FLOOR = 1e-12


def _f(value) -> str:
    return repr(float(value))


def _vec(*values) -> str:
    return " ".join(_f(v) for v in values)


def _quat(angle: float) -> str:
    return _vec(*quaternion_z(angle))


def _link_inertial(link) -> str:
    izz = max(float(link.inertia), INERTIA_FLOOR * float(link.mass) * link.length**2)
    return (
        f'<inertial pos="{_vec(*link.com, 0.0)}" mass="{_f(link.mass)}" '
        f'diaginertia="{_vec(ROD_AXIAL * izz, izz, izz)}"/>'
    )


def _arm_xml(arm) -> str:
    opening = ""
    for k, link in enumerate(arm.links):
        name = f"{arm.name}.{k + 1}"
        if k == 0:
            pos, angle = (*arm.base, 0.0), arm.base_angle + arm.joint_offsets[0]
        else:
            pos, angle = (arm.links[k - 1].length, 0.0, 0.0), arm.joint_offsets[k]
        opening += (
            f'<body name="{name}" pos="{_vec(*pos)}" quat="{_quat(angle)}">'
            f'<joint name="{name}" type="hinge" axis="0 0 1"/>{_link_inertial(link)}'
            f'<geom type="capsule" fromto="0 0 0 {_f(link.length)} 0 0" '
            f'size="{_f(0.02 * link.length)}"/>'
        )
    tip = f'<site name="{arm.name}.tip" pos="{_f(arm.links[-1].length)} 0 0"/>'
    return opening + tip + "</body>" * arm.joint_count


def _object_xml(mechanism) -> str:
    obj = mechanism.object
    joints = (
        '<joint name="object.x" type="slide" axis="1 0 0"/><joint name="object.y" type="slide" axis="0 1 0"/>'
    )
    if isinstance(obj, RigidObject):
        joints += '<joint name="object.angle" type="hinge" axis="0 0 1"/>'
        inertial = (
            f'<inertial pos="{_vec(*obj.com, 0.0)}" mass="{_f(obj.mass)}" '
            f'diaginertia="{_vec(obj.inertia / 2, obj.inertia / 2, obj.inertia)}"/>'
        )
    else:
        small = OBJECT_GYRATION2 * obj.mass
        inertial = f'<inertial pos="0 0 0" mass="{_f(obj.mass)}" diaginertia="{_vec(small, small, small)}"/>'
    sites = "".join(
        f'<site name="object@{g.arm}" pos="{_vec(*g.point, 0.0)}" '
        f'quat="{_quat(g.angle if g.kind is GraspKind.RIGID else 0.0)}"/>'
        for g in mechanism.grasps
    )
    return (
        f'<body name="object" pos="0 0 0">{joints}{inertial}<geom type="sphere" size="0.02"/>{sites}</body>'
    )


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_ " else "_" for c in str(name))


def _numbers(value, name: str, size: int) -> tuple:
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r}: expected {size} numbers") from None
    if len(numbers) != size or not all(math.isfinite(v) for v in numbers):
        raise ParameterError(f"{name} = {value!r}: expected {size} finite numbers")
    return numbers


def mjcf_document(mechanism, limits, timestep, integrator, solref, solimp, iterations, tolerance) -> str:
    """The MJCF of :func:`~.mujoco_plant.mechanism_mjcf` for an engine mechanism (massless
    links already given a mass) and checked settings: ``limits`` (n_q,) N m, ``timestep``
    s, ``solref`` (2,), ``solimp`` (5,), the Newton solver's ``iterations`` and
    ``tolerance``."""
    impedance = f'solref="{_vec(*solref)}" solimp="{_vec(*solimp)}"'
    equalities = "".join(
        f'<{"weld" if g.kind is GraspKind.RIGID else "connect"} name="grasp.{g.arm}" '
        f'site1="object@{g.arm}" site2="{g.arm}.tip" {impedance}/>'
        for g in mechanism.grasps
    )
    motors = "".join(
        f'<motor name="{name}" joint="{name}" gear="1" ctrllimited="true" ctrlrange="{_vec(-limit, limit)}"/>'
        for name, limit in zip(mechanism.joint_names, limits)
    )
    return (
        f'<mujoco model="{_safe(mechanism.name)}">'
        '<compiler angle="radian" inertiafromgeom="false" autolimits="true"/>'
        f'<option timestep="{_f(timestep)}" integrator="{integrator}" '
        f'gravity="0 {_f(-mechanism.gravity)} 0" solver="Newton" iterations="{int(iterations)}" '
        f'tolerance="{_f(tolerance)}" jacobian="dense"><flag contact="disable"/></option>'
        '<default><joint damping="0" armature="0" limited="false"/>'
        '<geom contype="0" conaffinity="0" group="1" mass="0"/></default>'
        f"<worldbody>{''.join(_arm_xml(a) for a in mechanism.arms)}{_object_xml(mechanism)}"
        f"</worldbody><equality>{equalities}</equality><actuator>{motors}</actuator></mujoco>"
    )


def model_ids(mujoco, m, mechanism) -> dict:
    """{what: MuJoCo addresses} of the planar model ``m`` of ``mechanism`` (joints' qpos and
    dof addresses in the model's order, the object's, the grasps' equalities and sites, the
    motors)."""
    kind = mujoco.mjtObj

    def ident(what, name):
        return mujoco.mj_name2id(m, getattr(kind, what), name)

    size = mechanism.object.pose_size
    joints = [ident("mjOBJ_JOINT", n) for n in mechanism.joint_names]
    pose_joints = [ident("mjOBJ_JOINT", n) for n in ("object.x", "object.y", "object.angle")[:size]]
    grasps = mechanism.grasps
    return dict(
        qpos=np.array([m.jnt_qposadr[j] for j in joints]),
        dof=np.array([m.jnt_dofadr[j] for j in joints]),
        pose_qpos=np.array([m.jnt_qposadr[j] for j in pose_joints]),
        pose_dof=np.array([m.jnt_dofadr[j] for j in pose_joints]),
        object_body=ident("mjOBJ_BODY", "object"),
        equality=[ident("mjOBJ_EQUALITY", f"grasp.{g.arm}") for g in grasps],
        tip_site=[ident("mjOBJ_SITE", f"{g.arm}.tip") for g in grasps],
        frame_site=[ident("mjOBJ_SITE", f"object@{g.arm}") for g in grasps],
        actuators=np.array([ident("mjOBJ_ACTUATOR", n) for n in mechanism.joint_names]),
    )


def grasp_wrenches(mujoco, m, d, mechanism, ids) -> list[np.ndarray]:
    """Each grasp's wrench of the arm on the object from its constraint rows, Q = J_obj^T
    efc_force (module docstring of :mod:`.mujoco_plant`): (fx, fy) N, and m N m about the
    grasp point for a rigid grasp."""
    jac = d.efc_J[: d.nefc * m.nv].reshape(d.nefc, m.nv)
    equality = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    origin = d.xpos[ids["object_body"], 0:2]
    out = []
    for grasp, eq, site in zip(mechanism.grasps, ids["equality"], ids["frame_site"]):
        rows = np.flatnonzero(equality & (d.efc_id == eq))
        force = jac[rows][:, ids["pose_dof"]].T @ d.efc_force[rows]
        if grasp.kind is GraspKind.RIGID:
            lever = d.site_xpos[site, 0:2] - origin
            moment = force[2] - (lever[0] * force[1] - lever[1] * force[0])
            out.append(np.array([force[0], force[1], moment]))
        else:
            out.append(force[0:2].copy())
    return out


def rest_data(mujoco, m, ids, q, pose, tau):
    """A ``mujoco.MjData`` of ``m`` at rest at (q (n_q,) rad, pose m [, rad]) with the
    motors at ``tau`` (n_q,) N m, forward-computed (``ids``: :func:`model_ids`)."""
    data = mujoco.MjData(m)
    data.qpos[ids["qpos"]] = q
    data.qpos[ids["pose_qpos"]] = pose
    data.qvel[:] = 0.0
    data.ctrl[ids["actuators"]] = tau
    mujoco.mj_forward(m, data)
    return data


def closure_of(d, mechanism, ids) -> float:
    """The closure residual, m (:func:`~._engine_common.closure_residual`), of the tip and
    object sites' frames of the data ``d`` (``ids``: :func:`model_ids`)."""

    def frame(site):
        rotation = d.site_xmat[site]
        return d.site_xpos[site, 0:2], math.atan2(rotation[3], rotation[0])

    return closure_residual(
        mechanism, [frame(s) for s in ids["tip_site"]], [frame(s) for s in ids["frame_site"]]
    )


def readout(mujoco, m, d, tau, mechanism, ids) -> Observation:
    """The :class:`~.plant.Observation` of :meth:`~.mujoco_plant.MujocoPlant.observe` of the
    forward-computed data ``d`` at the torque state ``tau`` (n_q,) N m: joints, the object's
    pose and rate (model order), the grasp wrenches (:func:`grasp_wrenches`) and the closure
    residual (:func:`closure_of`)."""
    return Observation(
        theta=d.qpos[ids["qpos"]].copy(),
        theta_dot=d.qvel[ids["dof"]].copy(),
        torque=tau.copy(),
        pose=d.qpos[ids["pose_qpos"]].copy(),
        pose_dot=d.qvel[ids["pose_dof"]].copy(),
        wrenches=np.concatenate(grasp_wrenches(mujoco, m, d, mechanism, ids)),
        closure_error=closure_of(d, mechanism, ids),
    )
