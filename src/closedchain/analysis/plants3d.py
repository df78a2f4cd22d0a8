"""The 3-D plants by name: the reduced model and the engines' plants, looked up so that an
engine's plant is used once installed in this build (:mod:`.scenario3d` re-exports them).
"""

from __future__ import annotations

import importlib

from ..errors import ConfigError
from ..model.mechanism3d import Mechanism3D
from ..simulation.plant3d import ReducedPlant3D

__all__ = ["ENGINE_PLANTS", "PLANTS_3D", "make_plant_3d", "plant_class_3d"]

PLANTS_3D = ("reduced", "mujoco", "pinocchio")
#: plant -> (module, class) of the engines' 3-D plants, constructed as
#: ``cls(mechanism, torque_limit=...)``.
ENGINE_PLANTS = {
    "mujoco": ("closedchain.simulation.mujoco3d", "MujocoPlant3D"),
    "pinocchio": ("closedchain.simulation.pinocchio_plant3d", "PinocchioPlant3D"),
}


def plant_class_3d(kind: str):
    """The class of the 3-D plant ``kind``.

    Parameters
    ----------
    kind : str
        One of :data:`PLANTS_3D`.

    Returns
    -------
    type

    Raises
    ------
    ConfigError
        An unknown plant, or an engine that is not in this build.
    """
    if kind == "reduced":
        return ReducedPlant3D
    if kind not in ENGINE_PLANTS:
        raise ConfigError(f"plant {kind!r}: expected one of {', '.join(map(repr, PLANTS_3D))}")
    module, name = ENGINE_PLANTS[kind]
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        raise ConfigError(
            f"plant {kind!r} for a 3-D scenario: not available in this build ({module}.{name} is missing)"
        ) from None


def make_plant_3d(kind: str, mechanism: Mechanism3D, *, torque_limit, substeps: int = 4):
    """The 3-D plant ``kind`` of ``mechanism`` (:func:`plant_class_3d`).

    Parameters
    ----------
    kind : str
        One of :data:`PLANTS_3D`.
    mechanism : Mechanism3D
    torque_limit : float or tuple of float
        N m, one or one per joint.
    substeps : int
        The reduced plant's RK4 steps per period.

    Returns
    -------
    ReducedPlant3D or MujocoPlant3D or PinocchioPlant3D
    """
    cls = plant_class_3d(kind)
    if cls is ReducedPlant3D:
        return cls(mechanism, torque_limit=torque_limit, substeps=substeps)
    return cls(mechanism, torque_limit=torque_limit)
