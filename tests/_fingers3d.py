"""The three-finger hand turning a ball (issue 10, scenario 3), for the tests: three
copies of closedchain's 3-DOF finger (``robots/finger3.urdf``, :func:`finger_arm`) on a
palm at the world origin (palm normal +z), turned by 0, 120 and 240 deg about it, each
holding a 0.2 kg ball of radius 0.03 m by a point grasp on the ball's equator, facing
its knuckle. The ball's centre is 0.06 m above the palm: there the distal links meet the
ball nearly tangentially (proximal 0.24 rad, distal 1.30 rad: 88 deg of flexion).
"""

from __future__ import annotations

import math

import numpy as np

from closedchain.model.mechanism3d import Grasp3D, Mechanism3D, RigidBody
from closedchain.model.urdf import finger_arm

NAMES = ("thumb", "index", "middle")
ANGLES = tuple(2.0 * math.pi * k / 3.0 for k in range(3))  # rad, about the palm normal
BALL_MASS, BALL_RADIUS = 0.2, 0.03  # kg, m
CENTRE = np.array([0.0, 0.0, 0.06])  # m, the ball's centre
#: IK seed (abduction, proximal, distal flexion) rad of each finger at the nominal pose.
SEED = np.array([0.0, 0.25, 1.3])


def finger(name: str, angle: float):
    """A finger of the hand: the palm frame turned by ``angle`` rad about +z."""
    return finger_arm(base_orientation=(0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)), name=name)


def grasp_points() -> list[tuple]:
    """The contacts (3,) m in ball coordinates: on the equator, towards each knuckle."""
    return [(BALL_RADIUS * math.cos(a), BALL_RADIUS * math.sin(a), 0.0) for a in ANGLES]


def hand() -> Mechanism3D:
    """The three-finger hand holding the ball (module doc)."""
    return Mechanism3D(
        tuple(finger(n, a) for n, a in zip(NAMES, ANGLES)),
        RigidBody.sphere(BALL_MASS, BALL_RADIUS),
        tuple(Grasp3D(n, p, "point") for n, p in zip(NAMES, grasp_points())),
    )


#: The mechanism tables of the scenario (analysis.mechanism3d_file), equal to hand().
S3 = math.sqrt(3.0) / 2.0
TOML = f"""
[[arm]]
name = "thumb"
robot = "finger"

[[arm]]
name = "index"
robot = "finger"
base_orientation = [0.0, 0.0, {S3!r}, 0.5]        # 120 deg about the palm normal

[[arm]]
name = "middle"
robot = "finger"
base_orientation = [0.0, 0.0, {S3!r}, -0.5]       # 240 deg

[object]                                           # a 0.2 kg ball, radius 0.03 m
mass = 0.2
inertia = [[7.2e-05, 0.0, 0.0], [0.0, 7.2e-05, 0.0], [0.0, 0.0, 7.2e-05]]

[[grasp]]
arm = "thumb"
position = [0.03, 0.0, 0.0]
kind = "point"

[[grasp]]
arm = "index"
position = [-0.015, {0.03 * S3!r}, 0.0]
kind = "point"

[[grasp]]
arm = "middle"
position = [-0.015, {-0.03 * S3!r}, 0.0]
kind = "point"
"""
