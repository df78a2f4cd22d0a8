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

import importlib as _importlib

#: Where each public name lives. The package loads lazily (PEP 562): ``import closedchain``
#: and the CLI's ``--help`` import no numerical code; ``closedchain.Mechanism`` or ``from
#: closedchain import Mechanism`` imports its layer on first use.
_HOMES = {
    "control": (
        "AugmentedController",
        "CompiledController",
        "CompiledLaw",
        "ConstantForce",
        "ConstantSetpoint",
        "ExtendedSystem",
        "IntegralAction",
        "LinearizingFeedback",
        "MassAdaptation",
        "OuterLoop",
        "TrajectoryForceController",
        "io_linearize",
    ),
    "errors": (
        "ClosedChainError",
        "ConfigError",
        "Interrupted",
        "ParameterError",
        "ShapeError",
        "SingularConfigurationError",
        "UnreachableError",
    ),
    "model": (
        "Arm",
        "FiveBar",
        "Grasp",
        "GraspKind",
        "Link",
        "Mechanism",
        "PointObject",
        "RigidObject",
        "TwoLinkArm",
        "constrained_dynamics",
    ),
    "simulation": ("CompiledClosedLoop", "ReducedPlant", "SimulationResult", "simulate", "simulate_compiled"),
    "trajectories": ("CallableTrajectory", "Circle", "FigureEight", "Hold", "Line", "Turning"),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    module = _HOME_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'closedchain' has no attribute {name!r}")
    value = getattr(_importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "AugmentedController",
    "IntegralAction",
    "MassAdaptation",
    "Arm",
    "CallableTrajectory",
    "Circle",
    "ClosedChainError",
    "CompiledClosedLoop",
    "CompiledController",
    "CompiledLaw",
    "ConfigError",
    "ConstantForce",
    "ConstantSetpoint",
    "ExtendedSystem",
    "FigureEight",
    "FiveBar",
    "Grasp",
    "GraspKind",
    "Hold",
    "Interrupted",
    "Line",
    "LinearizingFeedback",
    "Link",
    "Mechanism",
    "OuterLoop",
    "ParameterError",
    "PointObject",
    "ReducedPlant",
    "RigidObject",
    "ShapeError",
    "SimulationResult",
    "SingularConfigurationError",
    "TrajectoryForceController",
    "Turning",
    "TwoLinkArm",
    "UnreachableError",
    "constrained_dynamics",
    "io_linearize",
    "simulate",
    "simulate_compiled",
]
__version__ = "0.1.0"
