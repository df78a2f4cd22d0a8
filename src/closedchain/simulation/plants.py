"""Choosing a plant by name: the reduced model or an independent physics engine.

The engines are optional extras, imported only when asked for; a missing one gives a
:class:`~closedchain.errors.MissingDependencyError` that says how to install it. An
engine cannot hold massless links: it simulates :func:`engine_mechanism` of the
mechanism (massless links get ``link_mass`` kg as thin uniform rods) and reports that
mechanism as its ``model``.
"""

from __future__ import annotations

import importlib.util

from ..errors import ParameterError
from ._engine_common import DEFAULT_LINK_MASS, engine_mechanism, import_engine
from .plant import Plant
from .reduced_plant import ReducedPlant

__all__ = ["DEFAULT_LINK_MASS", "ENGINES", "PLANTS", "engine_available", "engine_mechanism", "make_plant"]

PLANTS = ("reduced", "mujoco", "pinocchio")
ENGINES = PLANTS[1:]


def engine_available(kind: str) -> bool:
    """True when the engine ``kind`` is installed (not imported).

    Parameters
    ----------
    kind : str
        "mujoco" or "pinocchio".

    Returns
    -------
    bool

    Raises
    ------
    ParameterError
        Another name.
    """
    if kind not in ENGINES:
        raise ParameterError(f"engine = {kind!r}: expected one of {', '.join(ENGINES)}")
    return importlib.util.find_spec(kind) is not None


def make_plant(
    kind: str,
    mechanism,
    *,
    torque_limit=150.0,
    link_mass: float = DEFAULT_LINK_MASS,
    substeps: int = 4,
    method: str = "rk4",
) -> Plant:
    """A plant of ``kind`` ("reduced", "mujoco" or "pinocchio") for ``mechanism`` (a
    Mechanism or a FiveBar).

    Parameters
    ----------
    kind : str
        "reduced", "mujoco" or "pinocchio".
    mechanism : Mechanism or FiveBar
        The chain to simulate.
    torque_limit : float or sequence of float
        N m, one or one per joint (n_q,).
    link_mass : float
        kg given by the engines to links of zero mass (the reduced model ignores it).
    substeps : int
        The reduced model's RK4 steps per control period.
    method : str
        The reduced model's integrator; the engines take their own step sizes (MuJoCo
        1e-4 s, Pinocchio at most 2.5e-4 s), so an engine refuses a method other than
        "rk4".

    Returns
    -------
    Plant

    Raises
    ------
    ParameterError
        An unknown plant, or an engine with a method other than "rk4".
    MissingDependencyError
        The engine is not installed (with the install line).
    """
    if kind in ENGINES and method != "rk4":
        raise ParameterError(
            f"integrator = {method!r}: only the reduced plant offers it; "
            f"the {kind} plant integrates with its own RK4 "
            "(use integrator = 'rk4')"
        )
    if kind == "reduced":
        return ReducedPlant(mechanism, torque_limit=torque_limit, substeps=substeps, method=method)
    if kind not in ENGINES:
        raise ParameterError(f"plant = {kind!r}: expected one of {', '.join(PLANTS)}")
    import_engine(kind)  # MissingDependencyError with the install line
    if kind == "mujoco":
        from .mujoco_plant import MujocoPlant

        return MujocoPlant(mechanism, torque_limit=torque_limit, link_mass=link_mass)
    from .pinocchio_plant import PinocchioPlant

    return PinocchioPlant(mechanism, torque_limit=torque_limit, link_mass=link_mass)
