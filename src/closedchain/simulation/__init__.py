"""Plants and the sampled-data closed loop."""

from .compiled_loop import CompiledClosedLoop, simulate_compiled
from .plant import (Observation, Plant, ReducedPlant, ReducedPlantData, rk4_period,
                    saturated_torque)
from .result import TIMESERIES_COLUMNS, SimulationResult
from .simulate import starting_torques, simulate

__all__ = ["CompiledClosedLoop", "Observation", "Plant", "ReducedPlant", "ReducedPlantData", "SimulationResult",
           "TIMESERIES_COLUMNS", "starting_torques", "rk4_period", "saturated_torque", "simulate", "simulate_compiled"]
