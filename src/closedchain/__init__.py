"""closedchain: control of closed kinematic chains with redundant actuation.

The public API, layer by layer (imports flow one way: interfaces -> analysis ->
simulation -> control -> model):

* model: :class:`Mechanism` (:class:`Arm`, :class:`Link`, :class:`PointObject`,
  :class:`RigidObject`, :class:`Grasp`), :func:`constrained_dynamics`; the paper's
  :class:`FiveBar` preset (closed forms) and :class:`TwoLinkArm`
* trajectories: :class:`Line`, :class:`Circle`, :class:`FigureEight`, :class:`Hold`,
  :class:`Turning`, :class:`CallableTrajectory`
* control: :func:`io_linearize`, :class:`ExtendedSystem`, :class:`LinearizingFeedback`,
  :class:`OuterLoop`, :class:`TrajectoryForceController`, :class:`ConstantForce`,
  :class:`CompiledLaw`, :class:`CompiledController`
* simulation: :class:`ReducedPlant`, :func:`simulate`, :class:`SimulationResult`,
  :class:`CompiledClosedLoop`, :func:`simulate_compiled`
"""

import casadi as _casadi

try:   # numpy functions on CasADi values keep CasADi 3.7's behaviour, said once and explicitly
    if _casadi.GlobalOptions.getNumpyMode() == 0:   # CasADi >= 3.7.2 warns unless a mode is
        _casadi.GlobalOptions.setNumpyMode(-1)      # chosen; a mode the user chose is kept
except AttributeError:                              # older CasADi: that behaviour is the only one
    pass

from .control import (AugmentedController, CompiledController, CompiledLaw, ConstantForce,
                      ConstantSetpoint, ExtendedSystem, IntegralAction, LinearizingFeedback,
                      MassAdaptation, OuterLoop, TrajectoryForceController, io_linearize)
from .errors import (ClosedChainError, ConfigError, Interrupted, ParameterError, ShapeError,
                     SingularConfigurationError, UnreachableError)
from .model import (Arm, FiveBar, Grasp, GraspKind, Link, Mechanism, PointObject, RigidObject,
                    TwoLinkArm, constrained_dynamics)
from .simulation import (CompiledClosedLoop, ReducedPlant, SimulationResult, simulate,
                         simulate_compiled)
from .trajectories import CallableTrajectory, Circle, FigureEight, Hold, Line, Turning

__all__ = [
    "AugmentedController", "IntegralAction", "MassAdaptation",
    "Arm", "CallableTrajectory", "Circle", "ClosedChainError", "CompiledClosedLoop",
    "CompiledController", "CompiledLaw", "ConfigError", "ConstantForce", "ConstantSetpoint",
    "ExtendedSystem", "FigureEight", "FiveBar", "Grasp", "GraspKind", "Hold", "Interrupted", "Line",
    "LinearizingFeedback", "Link", "Mechanism", "OuterLoop", "ParameterError", "PointObject",
    "ReducedPlant", "RigidObject", "ShapeError", "SimulationResult",
    "SingularConfigurationError", "TrajectoryForceController", "Turning", "TwoLinkArm",
    "UnreachableError", "constrained_dynamics", "io_linearize", "simulate", "simulate_compiled",
]
__version__ = "0.1.0"
