"""The MuJoCo model of a 3-D closed chain, built with ``mujoco.MjSpec`` from the same URDF
files as the model (:mod:`closedchain.simulation.mujoco3d` documents the layout).

Per arm, MuJoCo's own URDF importer reads the file with every ``<visual>`` and
``<collision>`` removed in code (no meshes are loaded, no geom exists, so no geom can
carry mass); then, on that spec:

* every joint: no damping, friction loss, armature, range or actuator-force limit (the
  model has none; the Panda's URDF gives damping 0.003 and 0.3);
* each locked joint is removed and its value folded into its body's placement (a hinge
  turns the body about the joint axis at the body origin - URDF joints sit at the child
  link's origin - a slide moves it along the axis); the importer's equalities (a URDF
  ``<mimic>``) are dropped (the model has no mimic couplings);
* a site ``tip`` on the tip link at the arm's tip offset.

The subtree of ``base_link`` is then attached to the world at the arm's base pose, names
prefixed ``{arm}.``, so its joints are :attr:`Mechanism3D.joint_names`. The compiler
keeps every inertial as written (``inertiafromgeom`` false, no ``fusestatic``,
``balanceinertia``, ``boundmass`` or ``boundinertia``), so the compiled bodies carry the
URDF's masses, centres of mass and inertia tensors (tests/test_mujoco3d.py checks each).
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import numpy as np

from ..errors import UrdfError
from ..model.mechanism3d import GraspKind3D

__all__ = ["build_spec", "wxyz"]


def wxyz(quaternion) -> list[float]:
    """MuJoCo's quaternion order (w, x, y, z) of the project's (x, y, z, w)."""
    x, y, z, w = (float(v) for v in quaternion)
    return [w, x, y, z]


def _stripped_urdf(path: str) -> str:
    """The URDF's text without ``<visual>`` or ``<collision>`` elements (meshes)."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as error:
        raise UrdfError(f"URDF file {path!r}: not readable XML ({error})") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    return ElementTree.tostring(root, encoding="unicode")


def _fold_locked(mujoco, spec, joint, value: float) -> None:
    """Remove ``joint`` (held at ``value``) and place its body where the joint held it."""
    body = joint.parent
    quat = np.array(body.quat, dtype=float)
    axis = np.array(joint.axis, dtype=float)
    axis /= np.linalg.norm(axis)
    if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn, out = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, value)
        mujoco.mju_mulQuat(out, quat, turn)
        body.quat = out
    else:
        shift = np.zeros(3)
        mujoco.mju_rotVecQuat(shift, axis * value, quat)
        body.pos = np.array(body.pos, dtype=float) + shift
    spec.delete(joint)


def _arm_spec(mujoco, arm):
    """MuJoCo's spec of one arm's URDF, cleaned as the module docstring says."""
    spec = mujoco.MjSpec.from_string(_stripped_urdf(arm.urdf))
    for equality in list(spec.equalities):
        spec.delete(equality)
    locked = dict(arm.locked)
    for joint in list(spec.joints):
        if joint.name in locked:
            _fold_locked(mujoco, spec, joint, locked[joint.name])
            continue
        joint.damping = np.zeros_like(np.asarray(joint.damping, dtype=float))
        joint.frictionloss = 0.0
        joint.armature = 0.0
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
    tip = spec.body(arm.tip_link)
    tip.add_site(name="tip", pos=list(arm.tip_position), quat=wxyz(arm.tip_orientation))
    return spec


def _compiler(mujoco, compiler) -> None:
    compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    compiler.fusestatic = False
    compiler.balanceinertia = False
    compiler.boundmass = 0.0
    compiler.boundinertia = 0.0
    compiler.autolimits = True


def build_spec(
    mujoco,
    mechanism,
    *,
    timestep: float,
    integrator: str,
    solref,
    solimp,
    iterations: int,
    tolerance: float,
    torque_limit,
):
    """The ``MjSpec`` of ``mechanism`` (a Mechanism3D): arms (module docstring), the object
    as a free body ``object`` (frame = object frame, the RigidBody's mass, com and full
    inertia), sites ``object@{arm}`` at the grasp frames, one equality ``grasp.{arm}``
    per grasp (weld for rigid, connect for point) from site ``object@{arm}`` to
    ``{arm}.tip``, and a motor per joint (gear 1, ctrlrange +- torque_limit (n,) N m)."""
    spec = mujoco.MjSpec()
    spec.modelname = "closed_chain_3d"
    _compiler(mujoco, spec.compiler)
    option = spec.option
    option.timestep = timestep
    option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    option.gravity = list(mechanism.gravity)
    option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    option.iterations = int(iterations)
    option.tolerance = tolerance
    option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    for arm in mechanism.arms:
        child = _arm_spec(mujoco, arm)
        frame = spec.worldbody.add_frame(pos=list(arm.base_position), quat=wxyz(arm.base_orientation))
        frame.attach_body(child.body(arm.base_link), f"{arm.name}.", "")
    body = mechanism.object
    obj = spec.worldbody.add_body(name="object")
    obj.add_freejoint(name="object")
    inertia = np.array(body.inertia)
    obj.explicitinertial = True
    obj.mass = body.mass
    obj.ipos = list(body.com)
    obj.fullinertia = [
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    ]
    for grasp in mechanism.grasps:
        obj.add_site(name=f"object@{grasp.arm}", pos=list(grasp.position), quat=wxyz(grasp.orientation))
        kind = mujoco.mjtEq.mjEQ_WELD if grasp.kind is GraspKind3D.RIGID else mujoco.mjtEq.mjEQ_CONNECT
        spec.add_equality(
            name=f"grasp.{grasp.arm}",
            type=kind,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=f"object@{grasp.arm}",
            name2=f"{grasp.arm}.tip",
            solref=list(solref),
            solimp=list(solimp),
        )
    for name, limit in zip(mechanism.joint_names, torque_limit):
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[1.0, 0, 0, 0, 0, 0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-float(limit), float(limit)],
        )
    return spec
