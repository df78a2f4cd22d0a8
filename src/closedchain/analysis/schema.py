"""The scenario file's schema, declared with pydantic (every table ``extra="forbid"``).

Numbers are strict (a string or a bool is not a number), finite, and 0 or of magnitude
:data:`MAGNITUDE`; pairs are arrays of two numbers. :func:`first_error` turns pydantic's
report into the project's one-line message that names the table, the key and the value.
The meaning of every key is in :mod:`.config`.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    ValidationError,
    create_model,
)

from ..simulation.limits import RunLimits
from ._schema_errors import _TABLES, _TYPES, _is_tag, _unit, _where

__all__ = ["MAGNITUDE", "MAX_SUBSTEPS", "ScenarioFile", "first_error", "is_number"]

#: Magnitudes a number in a scenario file may have, zero apart (SI units): beyond them a
#: value is a typo (1e308 kg, a 1e-320 s period) and would only overflow or underflow deep
#: inside numpy. 1e-12 s is far below any control period, 1e12 above any gain.
MAGNITUDE = (1e-12, 1e12)
#: Most RK4 steps per control period (the compiled loop unrolls or maps them).
MAX_SUBSTEPS = 1000


def is_number(value) -> bool:
    """True for an int or float a scenario file accepts: finite, 0 or of magnitude
    MAGNITUDE (bools, huge integers and NaN are not numbers here).

    Parameters
    ----------
    value : object
        A value read from a scenario file.

    Returns
    -------
    bool
    """
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        magnitude = abs(float(value))
    except OverflowError:  # a 400-digit TOML integer
        return False
    return magnitude == 0.0 or MAGNITUDE[0] <= magnitude <= MAGNITUDE[1]


def _number(value):
    if not is_number(value):
        raise ValueError(
            f"expected a finite number (0, or of magnitude {MAGNITUDE[0]:g} to {MAGNITUDE[1]:g})"
        )
    return float(value)


def _positive(value):
    if not value > 0:
        raise ValueError("expected a positive number")
    return value


def _non_negative(value):
    if not value >= 0:
        raise ValueError("expected a non-negative number")
    return value


Number = Annotated[Union[StrictInt, StrictFloat], AfterValidator(_number)]
Positive = Annotated[Number, AfterValidator(_positive)]
NonNegative = Annotated[Number, AfterValidator(_non_negative)]
Pair = Annotated[list[Number], Field(min_length=2, max_length=2)]
Sign = Literal[-1, 1]
Profile = Literal["constant", "minimum_jerk"]


class Table(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class LinkFile(Table):
    length: Positive
    mass: NonNegative = 0.0
    com: Pair | None = None
    inertia: NonNegative = 0.0


class ArmFile(Table):
    name: str
    links: Annotated[list[LinkFile], Field(min_length=1)]
    base: Pair = [0.0, 0.0]
    base_angle: Number = 0.0
    joint_offsets: list[Number] | None = None
    joint_limits: list[Pair] | None = None
    elbow: Sign = 1


class ObjectFile(Table):
    kind: Literal["point", "rigid"] = "point"
    mass: Positive
    inertia: Positive | None = None
    com: Pair = [0.0, 0.0]


class GraspFile(Table):
    arm: str
    point: Pair = [0.0, 0.0]
    kind: Literal["pin", "rigid"] = "pin"
    angle: Number = 0.0


class MechanismFile(Table):
    """General keys, and the paper's five-bar preset keys (used when no [[arm]] is given)."""

    gravity: NonNegative = 9.81
    self_motion: list[str] = []
    coordinates: str | None = None
    base_separation: Positive | None = None
    left_links: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = None
    right_links: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = None
    object_mass: Positive | None = None
    elbow_signs: Annotated[list[Sign], Field(min_length=2, max_length=2)] | None = None


Poles = list[Pair]


class ControllerFile(Table):
    nominal_mass: Positive | None = None
    nominal_inertia: Positive | None = None
    nominal_com: Pair | None = None
    links: Literal["plant", "massless"] = "plant"
    position_poles: Poles | list[Poles] | None = None
    self_motion_poles: Poles | list[Poles] | None = None
    force_gain: Positive | list[Positive] | None = None
    force_setpoint: list[Number] | None = None
    internal_forces: Literal["paper", "virtual_linkage"] | None = None
    motion: str | None = None
    self_motion_setpoint: list[Number] | None = None
    gain_design: Literal["continuous", "sampled"] = "continuous"
    integral: bool = False
    integral_pole: Number | None = None
    anti_windup: Literal["conditional", "bumpless", "hold", "none"] = "conditional"


class AdaptationFile(Table):
    """``[adaptation]``: the object-mass (and inertia) estimator (closedchain.control.adaptive,
    closedchain.control.inertial)."""

    gain: Positive = 0.5
    initial_mass: Positive | None = None
    mass_bounds: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = None
    parameters: list[Literal["mass", "first_moment", "inertia"]] = ["mass"]
    initial_inertia: Positive | None = None
    inertia_bounds: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = None
    prior_spread: Positive = 1e3
    com_radius: Positive | None = None


class RotationFile(Table):
    start_angle: Number = 0.0
    end_angle: Number
    duration: Positive
    profile: Profile = "minimum_jerk"


class LineFile(Table):
    kind: Literal["line"]
    start: Pair
    end: Pair
    duration: Positive
    profile: Profile = "constant"
    rotation: RotationFile | None = None


class CircleFile(Table):
    kind: Literal["circle"]
    center: Pair
    radius: Positive
    period: Positive
    start_angle: Number = 0.0
    direction: Literal[-1, 1] = 1
    rotation: RotationFile | None = None


class FigureEightFile(Table):
    kind: Literal["figure_eight"]
    center: Pair
    half_width: Positive
    half_height: Positive
    period: Positive
    rotation: RotationFile | None = None


class HoldFile(Table):
    kind: Literal["hold"]
    point: Pair
    duration: Positive = 1.0
    rotation: RotationFile | None = None


TrajectoryFile = Annotated[
    Union[LineFile, CircleFile, FigureEightFile, HoldFile], Field(discriminator="kind")
]


class SimulationFile(Table):
    initial_position: Annotated[list[Number], Field(min_length=2, max_length=3)] | None = None
    initial_self_motion: list[Number] | None = None
    duration: Positive | None = None
    control_period: Positive = 1e-3
    torque_limit: Positive | list[Positive] = 150.0
    initial_torques: Literal["equilibrium", "zero"] = "equilibrium"
    rk4_substeps: Annotated[StrictInt, Field(ge=1, le=MAX_SUBSTEPS)] = 4
    integrator: Literal["rk4", "solve_ivp"] = "rk4"
    input_delay: NonNegative = 0.0
    sensor_noise: "SensorNoiseFile | None" = None


class SensorNoiseFile(Table):
    """``[simulation] sensor_noise``: noise on the measured joint angles and rates."""

    angle_std: NonNegative = 0.0
    rate_std: NonNegative = 0.0
    seed: Annotated[StrictInt, Field(ge=0)] = 0


class ActuatorFailureFile(Table):
    """``[actuator_failure]``: one joint's actuator lost (closedchain.control.actuator_loss)."""

    time: NonNegative
    joint: str
    mode: Literal["zero", "stuck"] = "zero"
    switch: bool = True
    keep: list[str] | None = None
    detect: Literal["declared", "residual"] = "declared"
    threshold: Positive | None = None
    consecutive: Annotated[StrictInt, Field(ge=1)] | None = None
    window: Annotated[StrictInt, Field(ge=1)] | None = None
    armed_after: NonNegative | None = None
    time_constant: NonNegative | None = None


#: ``[limits]``: the fields and defaults of closedchain.simulation.limits.RunLimits, each
#: positive except the windows (``*_after_s``, non-negative).
LimitsFile = create_model(  # type: ignore[call-overload]  # pydantic's dynamic model
    "LimitsFile",
    __base__=Table,
    __doc__="The failure and tolerance criteria (RunLimits).",
    **{
        f.name: (NonNegative if f.name.endswith("_after_s") else Positive, f.default)
        for f in dataclasses.fields(RunLimits)
    },
)


class ContactFile(Table):
    grasp: str
    normal: Pair
    mu: Positive
    crush_limit: Positive


class FrictionFile(Table):
    """Frictional point contacts, one per grasp (closedchain.analysis.friction)."""

    setpoint: Literal["online", "constant"] = "online"
    margin: NonNegative = 0.5
    contact: Annotated[list[ContactFile], Field(min_length=1)]


class ScenarioFile(Table):
    name: str | None = None
    mechanism: MechanismFile = MechanismFile()
    arm: list[ArmFile] = []
    object: ObjectFile | None = None
    grasp: list[GraspFile] = []
    controller: ControllerFile = ControllerFile()
    trajectory: TrajectoryFile
    simulation: SimulationFile = SimulationFile()
    limits: LimitsFile = LimitsFile()  # type: ignore[valid-type]  # pydantic's dynamic model
    friction: FrictionFile | None = None
    adaptation: AdaptationFile | None = None
    sweep: dict | None = None
    actuator_failure: ActuatorFailureFile | None = None


def first_error(error: ValidationError, document: dict) -> str:
    """The first problem of ``error`` as one line: where, the value, and what was expected.

    Parameters
    ----------
    error : pydantic.ValidationError
        The validation of ``document`` against :class:`ScenarioFile`.
    document : dict
        The scenario file as read (TOML).

    Returns
    -------
    str
        E.g. ``"[simulation] duration = -1: expected a positive number (s)"``.
    """
    errors = error.errors(include_url=False)
    item = errors[0]
    kind, location = item["type"], tuple(item["loc"])
    where = _where(location)
    value = item.get("input")
    ctx = item.get("ctx", {})
    if kind == "extra_forbidden":
        if len([p for p in location if not _is_tag(p)]) == 1:
            return (
                f"unknown table or key {where!r}; expected name or one of "
                f"{', '.join(f'[{t}]' for t in sorted(_TABLES))}"
            )
        if location and location[0] == "trajectory" and len(location) > 1:
            return f"{where}: not a key of kind = {location[1]!r}"
        return f"{where}: unknown key"
    if kind == "missing":
        return f"{where}: missing"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        shown = value.get("kind") if isinstance(value, dict) else value
        return f"{where} kind = {shown!r}: expected one of {ctx.get('expected_tags', '')}"
    siblings = {
        e["type"]
        for e in errors
        if [p for p in e["loc"] if not _is_tag(p)] == [p for p in location if not _is_tag(p)]
    }
    message = item["msg"].removeprefix("Value error, ")
    if kind == "literal_error":
        message = f"expected {ctx.get('expected', message)}"
    elif kind in _TYPES:
        message = (
            "expected a number"
            if {"int_type", "float_type"} & siblings and kind in ("int_type", "float_type")
            else f"expected {_TYPES[kind]}"
        )
    elif kind in ("too_short", "too_long"):
        low, high = ctx.get("min_length"), ctx.get("max_length")
        count = high if kind == "too_long" else low
        message = f"expected {'at most' if kind == 'too_long' else 'at least'} {count} values"
    elif kind in ("greater_than_equal", "less_than_equal"):
        bound = ctx.get("ge", ctx.get("le"))
        message = f"expected an integer {'>=' if kind == 'greater_than_equal' else '<='} {bound}"
    elif not message.startswith("expected"):
        message = "expected " + message[0].lower() + message[1:]
    if message.startswith(
        (
            "expected a positive",
            "expected a non-negative",
            "expected a finite",
            "expected a number",
            "expected an integer",
        )
    ):
        message += _unit(location)
    shown = value if not isinstance(value, dict) else "{...}"
    return f"{where} = {shown!r}: {message}"
