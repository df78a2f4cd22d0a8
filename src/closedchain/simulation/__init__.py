"""Plants and the sampled-data closed loop."""

from .. import _casadi_setup  # noqa: F401  (CasADi's numpy mode, chosen explicitly)

from .compiled_loop import CompiledClosedLoop, simulate_compiled
from .plant import Observation, Plant, rk4_period, saturated_torque
from .reduced_plant import ReducedPlant, ReducedPlantData
from .result import RunLayout, RunStatus, SimulationResult, timeseries_columns
from .limits import Criterion, Failure, RunLimits
from .noise import SensorNoise
from .simulate import judge, simulate, start_state, start_torques
from .plant3d import ReducedPlant3D, SimulationResult3D, simulate_3d

__all__ = [
    "CompiledClosedLoop",
    "Observation",
    "Plant",
    "ReducedPlant",
    "ReducedPlantData",
    "SensorNoise",
    "RunLayout",
    "RunStatus",
    "SimulationResult",
    "rk4_period",
    "saturated_torque",
    "simulate",
    "simulate_compiled",
    "start_state",
    "start_torques",
    "timeseries_columns",
    "Criterion",
    "Failure",
    "RunLimits",
    "judge",
    "ReducedPlant3D",
    "SimulationResult3D",
    "simulate_3d",
]
