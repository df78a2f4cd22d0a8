"""Choosing a plant by name: the reduced model or an independent physics engine.

The engines are optional extras, imported only when asked for; a missing one
gives a :class:`~closedchain.errors.MissingDependencyError` that says how to
install it.
"""

from __future__ import annotations

from ..errors import MissingDependencyError, ParameterError
from ..model import FiveBar
from .plant import Plant
from .reduced_plant import ReducedPlant

__all__ = ["PLANTS", "make_plant"]

PLANTS = ("reduced", "mujoco", "pinocchio")
_EXTRAS = {"mujoco": ("mujoco", "MuJoCo"), "pinocchio": ("pinocchio", "Pinocchio")}


def make_plant(kind: str, model: FiveBar, *, torque_limit: float = 150.0,
               link_mass: float = 1e-3, substeps: int = 4, method: str = "rk4") -> Plant:
    """A plant of ``kind`` ("reduced", "mujoco" or "pinocchio") for the mechanism ``model``.

    link_mass (kg per link) applies to the engines (the reduced model's links are
    massless); substeps and method to the reduced model.
    """
    if kind == "reduced":
        return ReducedPlant(model, torque_limit=torque_limit, substeps=substeps, method=method)
    if kind not in _EXTRAS:
        raise ParameterError(f"plant = {kind!r}: expected one of {', '.join(PLANTS)}")
    module, name = _EXTRAS[kind]
    try:
        __import__(module)
    except ImportError:
        raise MissingDependencyError(
            f"{name} is not installed: pip install 'closedchain[{kind}]'") from None
    if kind == "mujoco":
        from .mujoco_plant import MujocoPlant
        return MujocoPlant(model, torque_limit=torque_limit, link_mass=link_mass)
    from .pinocchio_plant import PinocchioPlant
    return PinocchioPlant(model, torque_limit=torque_limit, link_mass=link_mass)
