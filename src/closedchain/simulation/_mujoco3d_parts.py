"""Building blocks of :class:`~.mujoco3d.MujocoPlant3D` (private): its option checks, the
MuJoCo addresses it reads, and the readout of the grasp wrenches and the closure error."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ParameterError
from ..model._numeric import FastFunction
from ..model.closure3d import ObjectState3D, TipTerms, _closure
from ..model.mechanism3d import GraspKind3D
from .mujoco_plant import SOLREF_STEPS, _numbers


def solref_of(value, timestep: float) -> tuple:
    if value is None:
        return (SOLREF_STEPS * timestep, 1.0)
    timeconst, ratio = _numbers(value, "solref", 2)
    if not (timeconst >= 2.0 * timestep and ratio > 0.0):
        raise ParameterError(
            f"solref = {value!r}: expected (timeconst s, dampratio) with "
            f"timeconst >= 2 timestep = {2 * timestep:g} s (MuJoCo would clamp "
            "it) and dampratio > 0"
        )
    return (timeconst, ratio)


def solimp_of(value) -> tuple:
    dmin, dmax, width, midpoint, power = numbers = _numbers(value, "solimp", 5)
    if not (
        1e-4 <= dmin <= 0.9999
        and 1e-4 <= dmax <= 0.9999
        and width > 0.0
        and 0.0 <= midpoint <= 1.0
        and power >= 1.0
    ):
        raise ParameterError(
            f"solimp = {value!r}: expected (dmin, dmax, width m, midpoint, "
            "power) with dmin, dmax in [1e-4, 0.9999] (MuJoCo's range), "
            "width > 0, midpoint in [0, 1], power >= 1"
        )
    return numbers


def addresses(mujoco, m, mechanism) -> dict:
    """The MuJoCo ids and addresses a :class:`~.mujoco3d.MujocoPlant3D` reads (joints, the
    object's free joint, equalities, sites, actuators) and its closure function."""
    kind = mujoco.mjtObj

    def ident(what, name):
        return mujoco.mj_name2id(m, getattr(kind, what), name)

    names = mechanism.joint_names
    joints = [ident("mjOBJ_JOINT", name) for name in names]
    free = ident("mjOBJ_JOINT", "object")
    arms = [g.arm for g in mechanism.grasps]
    return dict(
        qpos=np.array([m.jnt_qposadr[j] for j in joints]),
        dof=np.array([m.jnt_dofadr[j] for j in joints]),
        object_qpos=m.jnt_qposadr[free] + np.arange(7),
        object_dof=m.jnt_dofadr[free] + np.arange(6),
        object_body=ident("mjOBJ_BODY", "object"),
        equality=[ident("mjOBJ_EQUALITY", f"grasp.{a}") for a in arms],
        tip_site=[ident("mjOBJ_SITE", f"{a}.tip") for a in arms],
        frame_site=[ident("mjOBJ_SITE", f"object@{a}") for a in arms],
        actuators=np.array([ident("mjOBJ_ACTUATOR", name) for name in names]),
        equality_type=int(mujoco.mjtConstraint.mjCNSTR_EQUALITY),
        closure=closure_function(mechanism),
    )


def closure_function(mechanism) -> FastFunction:
    """(object origin (3), rotation (3, 3), per grasp tip position, rotation) -> the
    model's stacked grasp mismatches (n_c,)."""
    position, rotation = ca.SX.sym("p", 3), ca.SX.sym("R", 3, 3)
    tips, inputs = [], [position, rotation]
    for grasp in mechanism.grasps:
        p, r = ca.SX.sym(f"p_{grasp.arm}", 3), ca.SX.sym(f"R_{grasp.arm}", 3, 3)
        tips.append(TipTerms(p, r, None, None))
        inputs += [p, r]
    state = ObjectState3D(position, rotation, position + rotation @ ca.DM(mechanism.object.com))
    return FastFunction(ca.Function("closure_mujoco_3d", inputs, [_closure(mechanism, state, tips)]))


def grasp_wrenches(mechanism, m, ids, d) -> list[np.ndarray]:
    """Per grasp, the arm's wrench on the object from the equality rows' forces (the
    module docstring of :mod:`.mujoco3d`: Readout)."""
    nefc, body = d.nefc, ids["object_body"]
    force = d.efc_force[:nefc]
    equality = d.efc_type[:nefc] == ids["equality_type"]
    which = d.efc_id[:nefc]
    jacobian = d.efc_J[: nefc * m.nv].reshape(nefc, m.nv)[:, ids["object_dof"]]  # dense
    rotation, origin = d.xmat[body].reshape(3, 3), d.xpos[body]
    out = []
    for grasp, eq, site in zip(mechanism.grasps, ids["equality"], ids["frame_site"]):
        rows = equality & (which == eq)
        generalized = jacobian[rows].T @ force[rows]
        f = generalized[:3]
        if grasp.kind is GraspKind3D.RIGID:
            x, y, z = d.site_xpos[site] - origin  # lever r; r x f inline:
            turn = np.array([y * f[2] - z * f[1], z * f[0] - x * f[2], x * f[1] - y * f[0]])
            out.append(np.concatenate([f, rotation @ generalized[3:] - turn]))
        else:
            out.append(f)
    return out


def closure_error(ids, d) -> float:
    """The largest entry of the model's grasp mismatches of MuJoCo's tip and object frames."""
    body = ids["object_body"]
    args = [d.xpos[body], d.xmat[body].reshape(3, 3)]
    for site in ids["tip_site"]:
        args += [d.site_xpos[site], d.site_xmat[site].reshape(3, 3)]
    return float(np.abs(ids["closure"](*args)[0]).max())
