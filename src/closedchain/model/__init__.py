"""Mechanism models: kinematics and dynamics, no controllers.

* :mod:`.mechanism` - a planar closed chain as data (arms, object, grasps);
* :mod:`.planar`, :mod:`.closure`, :mod:`.dynamics`, :mod:`.internal`, :mod:`.statics` -
  its kinematics, closure, constrained dynamics, internal wrenches and static torques;
* :mod:`.urdf` - a fixed-base serial arm from a URDF file (:class:`UrdfArm`), its mass
  matrix, bias forces, tip pose, Jacobian and drift (Featherstone's RNEA and CRBA);
* :class:`FiveBar`, :class:`TwoLinkArm` - the paper's mechanism in closed form (eqs.
  (1)-(7)), kept as the reference the general model is tested against; ``FiveBar(...).
  mechanism()`` is its general description.
"""

from .. import _casadi_setup  # noqa: F401  (CasADi's numpy mode, chosen explicitly)

from .arm import TwoLinkArm
from .closure import Chart
from .dynamics import chain_dynamics, constrained_dynamics
from .fivebar import FiveBar
from .internal import InternalForces, grasp_matrix, internal_matrix, internal_names
from .mechanism import (Arm, Grasp, GraspKind, JointRef, Link, Mechanism, PointObject,
                        RigidObject, as_mechanism)
from .statics import assemble, static_torques
from .urdf import UrdfArm, example_robot_urdf, panda_arm, ur5_arm

__all__ = ["Arm", "Chart", "FiveBar", "Grasp", "GraspKind", "InternalForces", "JointRef", "Link",
           "Mechanism", "PointObject", "RigidObject", "TwoLinkArm", "UrdfArm", "as_mechanism",
           "assemble", "chain_dynamics", "constrained_dynamics", "example_robot_urdf",
           "grasp_matrix", "internal_matrix", "internal_names", "panda_arm", "static_torques",
           "ur5_arm"]
