"""The messages of the scenario file's schema (private: :mod:`.schema` is the API).

The pieces :func:`~.schema.first_error` builds its one-line message from: the file's
top-level tables, the ``[table] key`` place of a pydantic error location (union and
validator tags dropped, array entries 1-based), the SI unit of each key and the words for
pydantic's type errors. Moved here so that the schema's module stays small.
"""

from __future__ import annotations

_TABLES = {
    "arm",
    "grasp",
    "mechanism",
    "object",
    "controller",
    "trajectory",
    "simulation",
    "limits",
    "sweep",
    "friction",
    "actuator_failure",
    "adaptation",
}


def _is_tag(part) -> bool:
    """A pydantic union/validator tag in an error location (not a key or an index)."""
    return isinstance(part, str) and (
        part in ("int", "float", "str", "bool") or any(c in part for c in "[](),") or part.endswith("File")
    )


def _where(location: tuple) -> str:
    """``[table] key`` (1-based entries of arrays: ``[arm 2] links 1 mass``)."""
    parts = [p for p in location if not _is_tag(p)]
    if (
        parts
        and parts[0] == "trajectory"
        and len(parts) > 1
        and parts[1] in ("line", "circle", "figure_eight", "hold", "line_turn")
    ):
        parts = [parts[0], *parts[2:]]
    if not parts:
        return "file"
    head, rest = parts[0], parts[1:]
    if head in ("arm", "grasp") and rest and isinstance(rest[0], int):
        head, rest = f"{head} {rest[0] + 1}", rest[1:]
    words = [str(p + 1) if isinstance(p, int) else str(p) for p in rest]
    if head.split(" ")[0] in _TABLES:
        return f"[{head}]" + (" " + " ".join(words) if words else "")
    return " ".join([str(head), *words])


#: Units of the keys, for the messages (SI).
UNITS = {
    "mass": "kg",
    "object_mass": "kg",
    "nominal_mass": "kg",
    "inertia": "kg m^2",
    "nominal_inertia": "kg m^2",
    "nominal_com": "m",
    "com_radius": "m",
    "length": "m",
    "base_separation": "m",
    "left_links": "m",
    "right_links": "m",
    "radius": "m",
    "half_width": "m",
    "half_height": "m",
    "duration": "s",
    "period": "s",
    "control_period": "s",
    "gravity": "m/s^2",
    "force_gain": "1/s",
    "torque_limit": "N m",
    "rk4_substeps": "steps",
    "base": "m",
    "point": "m",
    "com": "m",
    "start": "m",
    "end": "m",
    "center": "m",
    "initial_position": "m, rad",
    "base_angle": "rad",
    "angle": "rad",
    "start_angle": "rad",
    "end_angle": "rad",
    "force_setpoint": "N, N m",
    "tracking_tolerance_m": "m",
    "angle_tolerance_rad": "rad",
    "force_tolerance_N": "N",
    "tracking_after_s": "s",
    "force_after_s": "s",
    "closure_limit_m": "m",
    "mu": "-",
    "crush_limit": "N",
    "margin": "N",
    "normal": "object frame",
    "time": "s",
}


def _unit(location) -> str:
    keys = [p for p in location if isinstance(p, str) and p in UNITS]
    return f" ({UNITS[keys[-1]]})" if keys else ""


_TYPES = {
    "int_type": "an integer",
    "int_from_float": "an integer",
    "float_type": "a number",
    "list_type": "an array",
    "string_type": "a string",
    "model_type": "a table",
    "model_attributes_type": "a table",
    "dict_type": "a table",
    "bool_type": "a boolean",
}
