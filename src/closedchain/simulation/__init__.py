"""Plants and the sampled-data closed loop."""

from .plant import (Observation, Plant, ReducedPlant, ReducedPlantData, rk4_period,
                    saturated_torque)
from .result import TIMESERIES_COLUMNS, SimulationResult
from .simulate import starting_torques, simulate

__all__ = ["Observation", "Plant", "ReducedPlant", "ReducedPlantData", "SimulationResult",
           "TIMESERIES_COLUMNS", "starting_torques", "rk4_period", "saturated_torque", "simulate"]
