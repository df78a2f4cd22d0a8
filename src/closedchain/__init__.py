"""closedchain: control of closed kinematic chains with redundant actuation.

The public API, layer by layer (imports flow one way: interfaces -> analysis ->
simulation -> control -> model):

* model: :class:`FiveBar`, :class:`TwoLinkArm`
* trajectories: :class:`Line`, :class:`Circle`, :class:`CallableTrajectory`
* control: :func:`io_linearize`, :class:`LinearizingFeedback`, :class:`OuterLoop`,
  :class:`TrajectoryForceController`, :class:`ConstantForce`
* simulation: :class:`ReducedPlant`, :func:`simulate`, :class:`SimulationResult`
"""

from .control import (CompiledController, CompiledLaw, ConstantForce, LinearizingFeedback, OuterLoop, TrajectoryForceController,
                      io_linearize)
from .errors import (ClosedChainError, ConfigError, ParameterError, ShapeError,
                     SingularConfigurationError, UnreachableError)
from .model import FiveBar, TwoLinkArm
from .simulation import (CompiledClosedLoop, ReducedPlant, SimulationResult, simulate,
                         simulate_compiled)
from .trajectories import CallableTrajectory, Circle, FigureEight, Line

__all__ = [
    "CallableTrajectory", "CompiledClosedLoop", "CompiledController", "CompiledLaw", "Circle", "ClosedChainError", "ConfigError", "ConstantForce", "FigureEight",
    "FiveBar",
    "Line", "LinearizingFeedback", "OuterLoop", "ParameterError", "ReducedPlant", "ShapeError",
    "SimulationResult", "SingularConfigurationError", "TrajectoryForceController", "TwoLinkArm",
    "UnreachableError", "io_linearize", "simulate", "simulate_compiled",
]
__version__ = "0.1.0"
