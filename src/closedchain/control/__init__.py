"""Controllers: the general linearization routine, the paper's feedback and outer loop."""

from .compiled import CompiledController, CompiledLaw
from .controller import ConstantForce, ControlOutput, Controller, TrajectoryForceController
from .lie import IOLinearization, io_linearize, lie_derivative
from .linearizing import LinearizingFeedback, extended_dynamics
from .outer_loop import OuterLoop, triple_integrator_gains

__all__ = [
    "CompiledController", "CompiledLaw", "ConstantForce", "ControlOutput", "Controller", "IOLinearization", "LinearizingFeedback", "OuterLoop",
    "TrajectoryForceController", "extended_dynamics", "io_linearize", "lie_derivative",
    "triple_integrator_gains",
]
