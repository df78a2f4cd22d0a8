"""adam-robotics (IIT's URDF -> CasADi rigid-body algorithms) on the same arm as an
:class:`closedchain.model.urdf.UrdfArm`: an independent implementation for the tests and
for ``benchmarks/bench_urdf.py``.

adam models the whole URDF tree as a floating base at its root link, with the joints in
``joints_name_list`` actuated and every other joint fixed *at zero*. So, to get the same
fixed-base arm: locked joints at non-zero values are written as fixed joints (origin times
the joint's motion, mimic tags dropped) into a copy of the URDF text; the base transform
is the root link's pose that puts ``base_link`` at the arm's base pose; the base velocity
is zero; and the joint-space part is the lower-right block (rows and columns 6:).
Frame velocities in adam's MIXED representation are Pinocchio's LOCAL_WORLD_ALIGNED.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from closedchain.model.urdf import UrdfArm, quaternion_matrix


def _locked_urdf(arm: UrdfArm) -> str:
    """The URDF text with the arm's locked joints as fixed joints at their values."""
    tree = ElementTree.parse(arm.urdf)
    locked = dict(arm.locked)
    for joint in tree.getroot().findall("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            joint.remove(mimic)
        name = joint.get("name")
        if name not in locked:
            continue
        origin = joint.find("origin")
        if origin is None:
            origin = ElementTree.SubElement(joint, "origin")
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
        rotation = Rotation.from_euler("xyz", rpy).as_matrix()
        axis_element = joint.find("axis")
        axis = np.array(
            [float(v) for v in (axis_element.get("xyz") if axis_element is not None else "1 0 0").split()]
        )
        axis /= np.linalg.norm(axis)
        if joint.get("type") == "prismatic":
            xyz = xyz + rotation @ axis * locked[name]
        else:
            rotation = rotation @ Rotation.from_rotvec(axis * locked[name]).as_matrix()
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(float(v)) for v in Rotation.from_matrix(rotation).as_euler("xyz")))
        joint.set("type", "fixed")
    return ElementTree.tostring(tree.getroot(), encoding="unicode")


def _homogeneous(rotation, position) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


class AdamArm:
    """adam's fixed-base functions of ``arm`` (tip: the tip link's frame; the arm must have
    no tip offset): ``mass_matrix(q)``, ``bias(q, v)``, ``pose(q)`` (4, 4),
    ``jacobian(q)`` (6, n) and ``drift(q, v)`` (6,), all CasADi SX functions of q (and
    v) with the base fixed; ``gravity`` (3,) m/s^2 in the world."""

    def __init__(self, arm: UrdfArm, *, gravity=(0.0, 0.0, -9.81)):
        from adam.casadi import KinDynComputations

        assert arm.tip_position == (0.0, 0.0, 0.0) and arm.tip_orientation == (0, 0, 0, 1)
        n = arm.n_joints
        kin = KinDynComputations(
            _locked_urdf(arm), list(arm.joint_names), gravity=np.array([*gravity, 0.0, 0.0, 0.0])
        )
        self.kin = kin
        root_to_base = np.array(kin.forward_kinematics_fun(arm.base_link)(np.eye(4), np.zeros(n)))
        base = _homogeneous(quaternion_matrix(arm.base_orientation), arm.base_position)
        h = ca.DM(base @ np.linalg.inv(root_to_base))
        q, v = ca.SX.sym("q", n), ca.SX.sym("v", n)
        zero = ca.SX.zeros(6, 1)
        self.mass_matrix = ca.Function("M", [q], [kin.mass_matrix(h, q)[6:, 6:]])
        self.bias = ca.Function("h", [q, v], [kin.bias_force(h, q, zero, v)[6:]])
        self.pose = ca.Function("H", [q], [kin.forward_kinematics(arm.tip_link, h, q)])
        self.jacobian = ca.Function("J", [q], [kin.jacobian(arm.tip_link, h, q)[:, 6:]])
        self.drift = ca.Function(
            "Jdot_v", [q, v], [ca.mtimes(kin.jacobian_dot(arm.tip_link, h, q, zero, v)[:, 6:], v)]
        )
