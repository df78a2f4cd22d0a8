"""The 3-D scenario file's schema, declared with pydantic (private: :mod:`.config3d` is the API).

The tables other than the mechanism's (those are :mod:`.mechanism3d_file`'s):
``[controller]``, ``[trajectory]`` (one model per kind), ``[simulation]`` and the whole
file, with :mod:`.schema`'s strict numbers (SI units: m, kg, s, rad, N, N m; a rotation is a
unit quaternion ``[x, y, z, w]`` or a rotation matrix, rows). The meaning of every key is
in :mod:`.config3d`. Moved here so that the file module stays small.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, StrictInt

from .mechanism3d_file import Triple
from .schema import (
    MAX_SUBSTEPS,
    LimitsFile,
    NonNegative,
    Number,
    Pair,
    Positive,
    Profile,
    SensorNoiseFile,
    Table,
)
from .scenario3d import PLANTS_3D

_IDENTITY = [0.0, 0.0, 0.0, 1.0]
Orientation = Union[
    Annotated[list[Number], Field(min_length=4, max_length=4)],
    Annotated[list[Triple], Field(min_length=3, max_length=3)],
]
Poles = list[Pair]


class Controller3DFile(Table):
    position_poles: Poles | list[Poles] | None = None
    self_motion_poles: Poles | list[Poles] | None = None
    force_gain: Positive | list[Positive] | None = None
    internal_setpoint: str | list[Number] | None = None
    self_motion: list[str] = []
    self_motion_setpoint: list[Number] | None = None
    orientation_reference: Orientation | None = None


class Hold3DFile(Table):
    kind: Literal["hold"]
    position: Triple
    orientation: Orientation = _IDENTITY
    duration: Positive = 1.0


class LineTurn3DFile(Table):
    kind: Literal["line_turn"]
    start: Triple
    end: Triple
    duration: Positive
    axis: Triple = [0.0, 0.0, 1.0]
    angle: Number = 0.0
    start_orientation: Orientation = _IDENTITY
    profile: Profile = "minimum_jerk"


class Circle3DFile(Table):
    kind: Literal["circle"]
    center: Triple
    radius: Positive
    period: Positive
    normal: Triple = [1.0, 0.0, 0.0]
    start_angle: Number = 0.0
    turn_axis: Triple = [0.0, 0.0, 1.0]
    turn_angle: Number = 0.0
    start_orientation: Orientation = _IDENTITY
    profile: Profile = "minimum_jerk"


class Simulation3DFile(Table):
    ik_seed: dict[str, list[Number]]
    duration: Positive | None = None
    control_period: Positive = 1e-3
    torque_limit: Positive | list[Positive] | None = None
    rk4_substeps: Annotated[StrictInt, Field(ge=1, le=MAX_SUBSTEPS)] = 4
    plant: Literal[PLANTS_3D] = "reduced"  # type: ignore[valid-type]  # pydantic reads the names
    initial_position: Triple | None = None
    initial_orientation: Orientation | None = None
    input_delay: NonNegative = 0.0
    sensor_noise: SensorNoiseFile | None = None


class Scenario3DFile(Table):
    name: str | None = None
    mechanism: dict = {}
    arm: list = []
    object: dict | None = None
    grasp: list = []
    controller: Controller3DFile = Controller3DFile()
    trajectory: Annotated[Union[Hold3DFile, LineTurn3DFile, Circle3DFile], Field(discriminator="kind")]
    simulation: Simulation3DFile
    limits: LimitsFile = LimitsFile()
