"""Test mechanisms of every kind the general model covers, with a reachable start each.

Each entry of :data:`CASES` is (mechanism, chart coordinates s0 at a well-conditioned
configuration). They exercise massless and heavy links, pin and rigid grasps, point and
rigid objects, two and three arms, redundant arms (self-motion joints) and a legged
stance (bases at the feet, the trunk as the object).
"""

from __future__ import annotations

import math

import numpy as np

from closedchain import FiveBar
from closedchain.model.mechanism import Arm, Grasp, GraspKind, Link, Mechanism, PointObject, RigidObject


def rod(length: float, mass: float) -> Link:
    """A uniform rod: centre of mass mid-link, inertia m l^2 / 12."""
    return Link(length, mass, inertia=mass * length**2 / 12.0)


def five_bar() -> Mechanism:
    return FiveBar().mechanism()


def heavy_five_bar(link_mass: float = 1.0) -> Mechanism:
    """The paper's geometry with uniform links of ``link_mass`` kg (object chart)."""
    arms = (
        Arm("left", (rod(1.0, link_mass), rod(1.0, link_mass)), elbow=-1),
        Arm("right", (rod(1.0, link_mass), rod(1.0, link_mass)), (1.0, 0.0), elbow=1),
    )
    return Mechanism(arms, PointObject(10.0), (Grasp("left"), Grasp("right")), name="heavy five-bar")


def dual_arm_box(joints: int = 3) -> Mechanism:
    """Two arms of ``joints`` 1 kg links rigidly holding a 2 kg box 0.4 m wide; with
    ``joints = 4`` each arm's first joint is a self-motion coordinate."""
    length = 0.45 if joints == 3 else 0.36
    links = tuple(rod(length, 1.0) for _ in range(joints))
    arms = (Arm("left", links, (-0.45, 0.0), elbow=-1), Arm("right", links, (0.45, 0.0), elbow=1))
    box = RigidObject(2.0, 2.0 * (0.4**2 + 0.1**2) / 12.0)
    grasps = (
        Grasp("left", (-0.2, 0.0), GraspKind.RIGID, angle=0.0),
        Grasp("right", (0.2, 0.0), GraspKind.RIGID, angle=math.pi),
    )
    motion = ("left.1", "right.1") if joints == 4 else ()
    return Mechanism(arms, box, grasps, self_motion=motion, name=f"box, {joints}-R arms")


def three_finger_disc() -> Mechanism:
    """Three 2-R fingers (light links) with pin grasps on a disc of radius 0.05 m."""
    radius, base_radius = 0.05, 0.13
    arms, grasps = [], []
    for k in range(3):
        a = 2.0 * math.pi * k / 3.0 + math.pi / 2.0
        arms.append(
            Arm(
                f"f{k + 1}",
                (rod(0.08, 0.05), rod(0.07, 0.04)),
                (base_radius * math.cos(a), base_radius * math.sin(a)),
                base_angle=a + math.pi,
                elbow=1,
            )
        )
        grasps.append(Grasp(f"f{k + 1}", (radius * math.cos(a), radius * math.sin(a))))
    disc = RigidObject(0.2, 0.5 * 0.2 * radius**2)
    return Mechanism(tuple(arms), disc, tuple(grasps), name="three-finger disc")


def biped_stance() -> Mechanism:
    """Two 3-R legs (ankle, knee, hip) with feet at (-0.15, 0) and (0.15, 0) rigidly
    holding a 10 kg trunk at its hips (+-0.1 m)."""
    leg = (rod(0.4, 2.0), rod(0.4, 1.5), rod(0.1, 0.5))
    arms = (Arm("left_leg", leg, (-0.15, 0.0), elbow=1), Arm("right_leg", leg, (0.15, 0.0), elbow=1))
    trunk = RigidObject(10.0, 10.0 * (0.2**2 + 0.5**2) / 12.0, com=(0.0, 0.2))
    grasps = (
        Grasp("left_leg", (-0.1, 0.0), GraspKind.RIGID, angle=0.0),
        Grasp("right_leg", (0.1, 0.0), GraspKind.RIGID, angle=math.pi),
    )
    return Mechanism(arms, trunk, grasps, name="biped stance")


#: name -> (mechanism factory, chart coordinates at a well-conditioned start)
CASES = {
    "five_bar": (five_bar, np.array([0.35, 2.1])),  # left.1, left.2 (rad)
    "heavy_five_bar": (heavy_five_bar, np.array([0.5, 1.4])),  # object x, y (m)
    "dual_arm_box": (dual_arm_box, np.array([0.0, 0.55, 0.1])),
    "redundant_box": (lambda: dual_arm_box(4), np.array([0.0, 0.55, 0.1, 1.9, 1.25])),
    "three_finger_disc": (three_finger_disc, np.array([0.004, -0.003, 0.2])),
    "biped_stance": (biped_stance, np.array([0.02, 0.72, 0.05])),
}


def point_object_count() -> int:
    return sum(isinstance(f().object, PointObject) for f, _ in CASES.values())
