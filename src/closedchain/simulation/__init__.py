"""Plants and the sampled-data closed loop."""

from .plant import ReducedPlant, rk4_period
from .result import TIMESERIES_COLUMNS, SimulationResult
from .simulate import initial_state, simulate

__all__ = ["ReducedPlant", "SimulationResult", "TIMESERIES_COLUMNS", "initial_state",
           "rk4_period", "simulate"]
