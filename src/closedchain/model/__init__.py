"""Mechanism models: kinematics and dynamics, no controllers.

* :mod:`.mechanism` - a planar closed chain as data (arms, object, grasps);
* :mod:`.planar`, :mod:`.closure`, :mod:`.dynamics`, :mod:`.internal`, :mod:`.statics` -
  its kinematics, closure, constrained dynamics, internal wrenches and static torques;
* :mod:`.urdf` - a fixed-base serial arm from a URDF file (:class:`UrdfArm`), its mass
  matrix, bias forces, tip pose, Jacobian and drift (Featherstone's RNEA and CRBA);
* :mod:`.mechanism3d`, :mod:`.closure3d`, :mod:`.dynamics3d`, :mod:`.internal3d` - a 3-D
  closed chain of URDF arms holding a rigid body (:class:`Mechanism3D`), its chart and
  closure, constrained dynamics, grasp matrix and internal wrench coordinates;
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
from .mechanism import (
    Arm,
    Grasp,
    GraspKind,
    JointRef,
    Link,
    Mechanism,
    PointObject,
    RigidObject,
    as_mechanism,
)
from .statics import assemble, static_torques
from .urdf import UrdfArm, example_robot_urdf, finger_arm, panda_arm, shipped_urdf, ur5_arm
from .mechanism3d import Grasp3D, GraspKind3D, Mechanism3D, RigidBody
from .closure3d import ObjectState3D, closure_errors_3d, closure_rate_errors_3d, object_state_3d
from .dynamics3d import ChainMotion3D, constrained_dynamics_3d
from .internal3d import grasp_matrix_3d, internal_basis_3d, internal_matrix_3d, internal_names_3d
from .assembly3d import assemble_3d
from .statics3d import static_torques_3d

__all__ = [
    "Arm",
    "ChainMotion3D",
    "Chart",
    "FiveBar",
    "Grasp",
    "Grasp3D",
    "GraspKind",
    "GraspKind3D",
    "InternalForces",
    "JointRef",
    "Link",
    "Mechanism",
    "Mechanism3D",
    "ObjectState3D",
    "PointObject",
    "RigidBody",
    "RigidObject",
    "TwoLinkArm",
    "UrdfArm",
    "as_mechanism",
    "assemble",
    "assemble_3d",
    "chain_dynamics",
    "closure_errors_3d",
    "closure_rate_errors_3d",
    "constrained_dynamics",
    "constrained_dynamics_3d",
    "example_robot_urdf",
    "finger_arm",
    "grasp_matrix",
    "grasp_matrix_3d",
    "internal_basis_3d",
    "internal_matrix",
    "internal_matrix_3d",
    "internal_names",
    "internal_names_3d",
    "object_state_3d",
    "panda_arm",
    "shipped_urdf",
    "static_torques",
    "static_torques_3d",
    "ur5_arm",
]
