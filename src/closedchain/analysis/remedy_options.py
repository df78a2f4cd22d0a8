"""Scenario-file options of the mass-error remedies (issue 11, part 1), both ways (for
:mod:`.config`):

    [controller] integral = true | false (integral action on the motion channels),
                 integral_pole (1/s, negative; default -30), anti_windup = "conditional" |
                 "bumpless" | "hold" | "none" (closedchain.control.integral)
    [adaptation] the object-mass estimator, present = on (closedchain.control.adaptive):
                 gain (in (0, 2), default 0.5), initial_mass (kg; default the nominal),
                 mass_bounds = [min, max] (kg; default 0.01 and 100 times the initial);
                 parameters = ["mass"] (default) or, on a rigid object, ["mass", "inertia"]
                 / ["inertia"] (the least-squares law, closedchain.control.inertial), or
                 with "first_moment" too (m c, with "inertia"), initial_inertia,
                 inertia_bounds (kg m^2, as for the mass), prior_spread (the prior's
                 relative standard deviation, default 1e3), com_radius (m, the com's clip)
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..control.adaptive import MassAdaptation
from ..control.integral import IntegralAction
from ..errors import ClosedChainError, ConfigError

__all__ = [
    "adaptation_document",
    "adaptation_option",
    "integral_document",
    "integral_option",
    "with_remedies",
]


def with_remedies(scenario, integral: IntegralAction | None, adaptation: MassAdaptation | None):
    """``scenario`` with the remedies; the controller built once to check them (the
    estimator's bounds against the nominal mass).

    Parameters
    ----------
    scenario : Scenario
    integral : IntegralAction, optional
        The ``[controller]`` integral action (None: none).
    adaptation : MassAdaptation, optional
        The ``[adaptation]`` estimator (None: none).

    Returns
    -------
    Scenario
        ``scenario`` itself when both are None.

    Raises
    ------
    ConfigError
        The controller refuses them: one line naming the table (``[adaptation]`` or
        ``[controller]``) and the controller's reason.
    """
    if integral is None and adaptation is None:
        return scenario
    scenario = dataclasses.replace(scenario, integral=integral, adaptation=adaptation)
    try:
        scenario.controller()
    except ClosedChainError as error:
        where = "[adaptation]" if adaptation is not None else "[controller]"
        raise ConfigError(f"{where} {error}") from None
    return scenario


def integral_option(table) -> IntegralAction | None:
    """The ``[controller]`` table's integral keys as an IntegralAction.

    Parameters
    ----------
    table : object
        The parsed ``[controller]`` table (attributes ``integral``, ``integral_pole`` 1/s
        or None, ``anti_windup``).

    Returns
    -------
    IntegralAction or None
        None when ``integral`` is false.

    Raises
    ------
    ConfigError
        ``integral_pole`` or a non-default ``anti_windup`` without ``integral = true``.
    """
    if not table.integral:
        if table.integral_pole is not None or table.anti_windup != "conditional":
            raise ConfigError("[controller] integral_pole, anti_windup: expected integral = true")
        return None
    options = {"anti_windup": table.anti_windup}
    if table.integral_pole is not None:
        options["integral_pole"] = table.integral_pole
    return IntegralAction(**options)


def adaptation_option(table) -> MassAdaptation | None:
    """The ``[adaptation]`` table as a MassAdaptation.

    Parameters
    ----------
    table : object or None
        The parsed ``[adaptation]`` table (the module docstring's keys: masses kg, inertias
        kg m^2, ``com_radius`` m), or None where the file has none.

    Returns
    -------
    MassAdaptation or None
        None without the table.
    """
    if table is None:
        return None
    bounds = None if table.mass_bounds is None else tuple(table.mass_bounds)
    turning = None if table.inertia_bounds is None else tuple(table.inertia_bounds)
    return MassAdaptation(
        gain=table.gain,
        initial_mass=table.initial_mass,
        mass_bounds=bounds,
        parameters=tuple(table.parameters),
        initial_inertia=table.initial_inertia,
        inertia_bounds=turning,
        prior_spread=table.prior_spread,
        com_radius=table.com_radius,
    )


def integral_document(integral: IntegralAction | None) -> dict:
    """The ``[controller]`` keys that write ``integral`` back to a scenario file.

    Parameters
    ----------
    integral : IntegralAction, optional

    Returns
    -------
    dict
        ``{"integral": True, "integral_pole": 1/s, "anti_windup": str}``; empty for None.
    """
    if integral is None:
        return {}
    return {"integral": True, "integral_pole": integral.integral_pole, "anti_windup": integral.anti_windup}


def adaptation_document(adaptation: MassAdaptation | None) -> dict:
    """The ``[adaptation]`` table that writes ``adaptation`` back to a scenario file.

    Parameters
    ----------
    adaptation : MassAdaptation, optional

    Returns
    -------
    dict
        ``{"adaptation": table}``, the table holding ``gain`` and each key that differs
        from its default (kg, kg m^2, m); empty for None.
    """
    if adaptation is None:
        return {}
    table: dict[str, Any] = {"gain": adaptation.gain}
    if adaptation.initial_mass is not None:
        table["initial_mass"] = adaptation.initial_mass
    if adaptation.mass_bounds is not None:
        table["mass_bounds"] = list(adaptation.mass_bounds)
    if adaptation.parameters != ("mass",):
        table["parameters"] = list(adaptation.parameters)
    if adaptation.prior_spread != MassAdaptation.prior_spread:
        table["prior_spread"] = adaptation.prior_spread
    if adaptation.initial_inertia is not None:
        table["initial_inertia"] = adaptation.initial_inertia
    if adaptation.inertia_bounds is not None:
        table["inertia_bounds"] = list(adaptation.inertia_bounds)
    if adaptation.com_radius is not None:
        table["com_radius"] = adaptation.com_radius
    return {"adaptation": table}
