"""Scenario files (TOML) -> :class:`~.scenario.Scenario`, with one-line errors.

Tables and keys (SI units; every key optional unless marked *):

    name = "..."                                     # optional label
    [mechanism]  base_separation, left_links = [l1, l2], right_links = [l3, l4],
                 object_mass (the PLANT's), gravity, elbow_signs = [s2, s4]
    [controller] nominal_mass, position_poles = [[re, im], ...], force_gain,
                 force_setpoint = [FIx, FIy]
    [trajectory] kind* = "line" | "circle"
                 line:   start*, end*, duration*, profile = "constant" | "minimum_jerk"
                 circle: center*, radius*, period*, start_angle, direction = 1 | -1
    [simulation] initial_position, duration, control_period, torque_limit,
                 initial_torques = "equilibrium" | "zero", rk4_substeps,
                 integrator = "rk4" | "solve_ivp"

Defaults are the paper's (Section IV); a missing initial_position starts on
the path, a missing duration is the line's duration or one circle period.
Unknown keys, wrong types and bad values raise :class:`ConfigError` whose
one-line message names the file, the key and the value.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..control import OuterLoop
from ..errors import ClosedChainError, ConfigError
from ..model import FiveBar
from ..trajectories import Circle, Line
from .scenario import Scenario

__all__ = ["load_scenario", "parse_scenario", "read_toml"]

_NUMBER, _PAIR, _INT, _STRING, _POLES, _SIGNS = "number", "pair", "integer", "string", "poles", "signs"

SCHEMA = {
    "mechanism": {"base_separation": _NUMBER, "left_links": _PAIR, "right_links": _PAIR,
                  "object_mass": _NUMBER, "gravity": _NUMBER, "elbow_signs": _SIGNS},
    "controller": {"nominal_mass": _NUMBER, "position_poles": _POLES, "force_gain": _NUMBER,
                   "force_setpoint": _PAIR},
    "trajectory": {"kind": _STRING, "start": _PAIR, "end": _PAIR, "duration": _NUMBER,
                   "profile": _STRING, "center": _PAIR, "radius": _NUMBER, "period": _NUMBER,
                   "start_angle": _NUMBER, "direction": _INT},
    "simulation": {"initial_position": _PAIR, "duration": _NUMBER, "control_period": _NUMBER,
                   "torque_limit": _NUMBER, "initial_torques": _STRING, "rk4_substeps": _INT,
                   "integrator": _STRING},
}
TRAJECTORY_KEYS = {"line": ({"start", "end", "duration"}, {"profile"}),
                   "circle": ({"center", "radius", "period"}, {"start_angle", "direction"})}
CHOICES = {("simulation", "initial_torques"): ("equilibrium", "zero"),
           ("simulation", "integrator"): ("rk4", "solve_ivp"),
           ("trajectory", "kind"): tuple(TRAJECTORY_KEYS),
           ("trajectory", "profile"): Line.PROFILES}
POSITIVE = {("controller", "nominal_mass"): "kg", ("controller", "force_gain"): "1/s",
            ("simulation", "duration"): "s", ("simulation", "control_period"): "s",
            ("simulation", "torque_limit"): "N m", ("simulation", "rk4_substeps"): "steps"}


#: Magnitudes a number in a scenario file may have, zero apart (SI units): beyond them a
#: value is a typo (1e308 kg, a 1e-320 s period) and would only overflow or underflow
#: deep inside numpy. 1e-12 s is far below any control period, 1e12 above any gain.
MAGNITUDE = (1e-12, 1e12)
#: Most RK4 steps per control period (the compiled loop unrolls or maps them).
MAX_SUBSTEPS = 1000


def is_number(value) -> bool:
    """True for an int or float a scenario file accepts: finite, 0 or of magnitude
    MAGNITUDE (bools, huge integers and NaN are not numbers here)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        magnitude = abs(float(value))
    except OverflowError:                          # a 400-digit TOML integer
        return False
    return magnitude == 0.0 or MAGNITUDE[0] <= magnitude <= MAGNITUDE[1]


def _check_type(where: str, value, kind: str) -> None:
    expected = {
        _NUMBER: f"a finite number (0, or of magnitude {MAGNITUDE[0]:g} to {MAGNITUDE[1]:g})",
        _PAIR: f"an array of two finite numbers (each 0, or of magnitude {MAGNITUDE[0]:g} to "
               f"{MAGNITUDE[1]:g})",
        _INT: "an integer",
        _STRING: "a string",
        _POLES: "an array of three [re, im] pairs",
        _SIGNS: "an array of two signs (-1 or 1)",
    }[kind]
    ok = {
        _NUMBER: lambda: is_number(value),
        _PAIR: lambda: isinstance(value, list) and len(value) == 2 and all(map(is_number, value)),
        _INT: lambda: isinstance(value, int) and not isinstance(value, bool),
        _STRING: lambda: isinstance(value, str),
        _POLES: lambda: isinstance(value, list) and len(value) == 3 and all(
            isinstance(p, list) and len(p) == 2 and all(map(is_number, p)) for p in value),
        _SIGNS: lambda: isinstance(value, list) and len(value) == 2 and all(
            isinstance(s, int) and not isinstance(s, bool) and s in (-1, 1) for s in value),
    }[kind]()
    if not ok:
        raise ConfigError(f"{where} = {value!r}: expected {expected}")


def parse_scenario(document: dict, *, source: str = "<config>") -> Scenario:
    """Validate a parsed TOML ``document`` and build its :class:`Scenario`."""
    def fail(message: str):
        raise ConfigError(f"{source}: {message}")

    for key in document:
        if key != "name" and key not in SCHEMA:
            fail(f"unknown table or key {key!r}; expected name or one of "
                 f"{', '.join(f'[{t}]' for t in SCHEMA)}")
    if "name" in document and not isinstance(document["name"], str):
        fail(f"name = {document['name']!r}: expected a string")
    tables = {}
    for table, keys in SCHEMA.items():
        values = document.get(table, {})
        if not isinstance(values, dict):
            fail(f"[{table}] must be a table, got {values!r}")
        for key, value in values.items():
            where = f"[{table}] {key}"
            if key not in keys:
                fail(f"{where}: unknown key; expected one of {', '.join(keys)}")
            try:
                _check_type(where, value, keys[key])
            except ConfigError as error:
                fail(str(error))
            if (table, key) in CHOICES and value not in CHOICES[(table, key)]:
                fail(f"{where} = {value!r}: expected one of "
                     f"{', '.join(map(repr, CHOICES[(table, key)]))}")
            if (table, key) in POSITIVE and not value > 0:
                unit = POSITIVE[(table, key)]
                fail(f"{where} = {value!r}: expected a positive number{f' ({unit})' if unit else ''}")
        tables[table] = values
    try:
        return _build(document.get("name", Path(source).stem), tables, fail)
    except ConfigError:
        raise
    except ClosedChainError as error:
        fail(str(error))


def _build(name: str, tables: dict, fail) -> Scenario:
    mechanism_values = tables["mechanism"]
    try:
        mechanism = FiveBar(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in mechanism_values.items()})
    except ClosedChainError as error:
        fail(f"[mechanism] {error}")
    controller = tables["controller"]
    try:
        outer = OuterLoop(**({"position_poles": tuple(complex(re, im) for re, im in
                                                      controller["position_poles"])}
                             if "position_poles" in controller else {}),
                          **({"force_gain": float(controller["force_gain"])}
                             if "force_gain" in controller else {}))
    except ClosedChainError as error:
        fail(f"[controller] {error}")
    trajectory_values = dict(tables["trajectory"])
    if "kind" not in trajectory_values:
        fail("[trajectory] kind: missing; expected 'line' or 'circle'")
    kind = trajectory_values.pop("kind")
    required, optional = TRAJECTORY_KEYS[kind]
    for key in trajectory_values:
        if key not in required | optional:
            fail(f"[trajectory] {key}: not a key of kind = {kind!r}; expected "
                 f"{', '.join(sorted(required | optional))}")
    for key in sorted(required - set(trajectory_values)):
        fail(f"[trajectory] {key}: missing; kind = {kind!r} needs {', '.join(sorted(required))}")
    try:
        trajectory = (Line if kind == "line" else Circle)(**{
            k: tuple(v) if isinstance(v, list) else v for k, v in trajectory_values.items()})
    except ClosedChainError as error:
        fail(f"[trajectory] {error}")
    sim = tables["simulation"]
    default_duration = trajectory.duration if kind == "line" else trajectory.period
    duration = float(sim.get("duration", default_duration))
    period = float(sim.get("control_period", 1e-3))
    if period > duration:
        fail(f"[simulation] control_period = {period!r}: expected at most the duration "
             f"{duration:g} s")
    periods = duration / period
    if abs(periods - round(periods)) > 1e-9 * periods:
        fail(f"[simulation] duration = {duration!r}: expected a whole number of control periods "
             f"({period:g} s), e.g. {round(periods) * period:.12g} s")
    if int(sim.get("rk4_substeps", 4)) > MAX_SUBSTEPS:
        fail(f"[simulation] rk4_substeps = {sim['rk4_substeps']!r}: expected at most "
             f"{MAX_SUBSTEPS}")
    return Scenario(
        name=name,
        trajectory=trajectory,
        initial_position=tuple(sim.get("initial_position", trajectory.sample(0.0).position.tolist())),
        duration=duration,
        mechanism=mechanism,
        nominal_mass=float(controller.get("nominal_mass", mechanism.object_mass)),
        outer_loop=outer,
        force_setpoint=tuple(controller.get("force_setpoint", (1.0, 1.5))),
        control_period=float(sim.get("control_period", 1e-3)),
        torque_limit=float(sim.get("torque_limit", 150.0)),
        initial_torques=sim.get("initial_torques", "equilibrium"),
        rk4_substeps=int(sim.get("rk4_substeps", 4)),
        method=sim.get("integrator", "rk4"),
    )


def read_toml(path, what: str = "scenario file") -> dict:
    """The parsed TOML document at ``path``; :class:`ConfigError` if missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))   # a BOM is not an error
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file; :class:`ConfigError` for a missing or malformed file."""
    return parse_scenario(read_toml(path), source=str(path))
