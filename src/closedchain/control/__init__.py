"""Controllers: the general linearization routine, the paper's feedback and outer loop."""

from .. import _casadi_setup  # noqa: F401  (CasADi's numpy mode, chosen explicitly)
from .adaptive import MassAdaptation
from .augmented import AugmentedController, ControllerMemory
from .compiled import CompiledController, CompiledLaw
from .controller import ConstantForce, ControlOutput, Controller, TrajectoryForceController, condition_number
from .feedback import LinearizingFeedback
from .integral import IntegralAction
from .lie import IOLinearization, io_linearize, lie_derivative
from .outer_loop import OuterLoop, triple_integrator_gains
from .outputs import Channel, ChannelKind, ExtendedSystem, StateLayout, as_mechanism
from .outputs3d import ExtendedSystem3D
from .controller3d import TrajectoryForceController3D
from .reference import ChannelReference, ConstantSetpoint, ReferenceGenerator

__all__ = [
    "AugmentedController",
    "ControllerMemory",
    "IntegralAction",
    "MassAdaptation",
    "Channel",
    "ChannelKind",
    "ChannelReference",
    "CompiledController",
    "CompiledLaw",
    "ConstantForce",
    "ConstantSetpoint",
    "ControlOutput",
    "Controller",
    "ExtendedSystem",
    "ExtendedSystem3D",
    "IOLinearization",
    "LinearizingFeedback",
    "OuterLoop",
    "ReferenceGenerator",
    "StateLayout",
    "TrajectoryForceController",
    "TrajectoryForceController3D",
    "as_mechanism",
    "condition_number",
    "io_linearize",
    "lie_derivative",
    "triple_integrator_gains",
]
