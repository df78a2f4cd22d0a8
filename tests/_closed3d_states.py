"""Closure-consistent states of 3-D chains for the tests: choose the object's pose and
twist, solve the arms' inverse kinematics for their grasp frames (the model's
:func:`~closedchain.model.assembly3d.assemble_3d`), and give each arm rates J^+ (grasp
twist) plus a random null-space motion."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from closedchain.errors import UnreachableError
from closedchain.model import urdf as u
from closedchain.model.assembly3d import assemble_3d
from closedchain.model.mechanism3d import Grasp3D, Mechanism3D, RigidBody

S = math.sqrt(0.5)
#: The right grasp frame: the tip's z axis along -y (towards the left arm).
RIGHT_GRASP = (S, 0.0, 0.0, S)
#: The left one: the right one turned by pi about z (the layout is symmetric under it),
#: z(pi) * x(pi/2) = (0, S, S, 0); a test checks it against scipy.
LEFT_GRASP = (0.0, S, S, 0.0)
#: The object's nominal pose: centre between the bases, 0.45 m up, object axes = world.
NOMINAL = np.array([0.0, 0.0, 0.45])
#: IK seeds at the nominal pose (found by a random search; either arm, by symmetry).
SEEDS = {
    "panda": np.array([-2.5105, 1.1448, 2.3941, -2.886, -2.7029, 2.6355, 1.2819]),
    "ur5": np.array([-0.5252, -2.0501, 1.8489, 0.2012, 1.0456, 0.0]),
}


def arm(robot, side):
    """A Panda or UR5 of the two-arm layout: bases 0.9 m apart on y, facing each other."""
    make = u.panda_arm if robot == "panda" else u.ur5_arm
    sign = -1.0 if side == "left" else 1.0
    return make(base_position=(0.0, 0.45 * sign, 0.0), base_orientation=(0.0, 0.0, -sign * S, S), name=side)


def pair(left="panda", right="panda", kinds=("rigid", "rigid"), com=(0.01, 0.0, -0.005)):
    """Two arms holding a 2 kg box 0.3 m wide (0.1 x 0.3 x 0.1 m) at its y faces."""
    box = RigidBody.box(2.0, (0.1, 0.3, 0.1), com=com)
    grasps = (
        Grasp3D("left", (0.0, -0.15, 0.0), kinds[0], LEFT_GRASP),
        Grasp3D("right", (0.0, 0.15, 0.0), kinds[1], RIGHT_GRASP),
    )
    return Mechanism3D((arm(left, "left"), arm(right, "right")), box, grasps)


class State(NamedTuple):
    q: np.ndarray
    q_dot: np.ndarray
    tau: np.ndarray
    position: np.ndarray  # the object frame's origin, chosen
    rotation: np.ndarray  # the object's rotation, chosen
    twist: np.ndarray  # (v_c, w) chosen, world frame


def states(mechanism: Mechanism3D, seeds, count, rng, *, spread=(0.03, 0.2), nominal=NOMINAL):
    """``count`` closure-consistent states near the ``nominal`` object position (position
    +-spread[0] m, rotation vector +-spread[1] rad), twist (+-0.3 m/s, +-1 rad/s), torques
    +-10 N m."""
    com = np.array(mechanism.object.com)
    out = []
    for _ in range(20 * count):
        if len(out) == count:
            break
        position = nominal + rng.uniform(-spread[0], spread[0], 3)
        rotation = Rotation.from_rotvec(rng.uniform(-spread[1], spread[1], 3)).as_matrix()
        twist = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-1.0, 1.0, 3)])
        near = [seed + rng.normal(0.0, 0.05, a.n_joints) for a, seed in zip(mechanism.arms, seeds)]
        try:
            q = assemble_3d(mechanism, position, rotation, near, iterations=60)
        except UnreachableError:
            continue
        rates, start = [], 0
        for a, g in zip(mechanism.arms, mechanism.grasps):
            q_arm = q[start : start + a.n_joints]
            start += a.n_joints
            lever = rotation @ (np.array(g.position) - com)
            target = np.concatenate([twist[:3] + np.cross(twist[3:], lever), twist[3:]])
            c = g.kind.constraints
            jacobian = u.tip_jacobian(a, q_arm)[:c]
            pinv = np.linalg.pinv(jacobian)
            null = (np.eye(a.n_joints) - pinv @ jacobian) @ rng.normal(0.0, 0.5, a.n_joints)
            rates.append(pinv @ target[:c] + null)
        out.append(
            State(q, np.concatenate(rates), rng.uniform(-10.0, 10.0, q.size), position, rotation, twist)
        )
    assert len(out) == count, "inverse kinematics failed too often"
    return out
