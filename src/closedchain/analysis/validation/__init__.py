"""Scenarios on every plant (the reduced model, MuJoCo, Pinocchio): agreement tables and the
link-mass studies (:mod:`.study`), ``validation.md`` (:mod:`.report`)."""

from .report import render_validation
from .study import (
    ENGINE_LINK_MASS,
    LINK_MASSES,
    Validation,
    available_plants,
    heavy_scenarios,
    run_validation,
)

__all__ = [
    "ENGINE_LINK_MASS",
    "LINK_MASSES",
    "Validation",
    "available_plants",
    "heavy_scenarios",
    "render_validation",
    "run_validation",
]
