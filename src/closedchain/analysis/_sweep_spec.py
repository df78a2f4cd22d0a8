"""Private helpers of :mod:`closedchain.analysis.sweep_spec` (the public module is the API):
the parsing and checks of one ``[sweep]`` entry (a constant or a distribution table) into a
:class:`~closedchain.analysis.sweep_spec.Distribution`, and of a whole sweep file's
document (the body of :func:`~closedchain.analysis.sweep_spec.parse_sweep`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._checks import MAX_SAMPLES
from ..errors import ConfigError
from ..model.mechanism import RigidObject
from .config import MAGNITUDE, is_number, parse_scenario

if TYPE_CHECKING:
    from .scenario import Scenario
    from .sweep_spec import Distribution, SweepSpec

#: Keys whose every draw must be > 0 (strict) or >= 0, with their units.
_BOUNDED = {
    "object_mass": ("kg", True),
    "control_period": ("s", True),
    "input_delay": ("s", False),
    "angle_std": ("rad", False),
    "rate_std": ("rad/s", False),
    "object_inertia": ("kg m^2", True),
}
_KINDS = ("uniform", "normal", "choice")


def _value(where: str, value, size: int):
    """A float (size 1) or a (size,) tuple; a vector also accepts a number (every entry)."""
    if is_number(value):
        return float(value) if size == 1 else (float(value),) * size
    if size > 1 and isinstance(value, list) and len(value) == size and all(map(is_number, value)):
        return tuple(float(v) for v in value)
    raise ConfigError(
        f"{where} = {value!r}: expected "
        f"{'a finite number' if size == 1 else f'a number or {size} numbers'} "
        f"(0, or of magnitude {MAGNITUDE[0]:g} to {MAGNITUDE[1]:g})"
    )


def _distribution(where: str, key: str, value, size: int) -> Distribution:
    """The :class:`~closedchain.analysis.sweep_spec.Distribution` of the ``[sweep]`` entry
    ``key`` (at ``where``): a constant or a one-key table; :class:`ConfigError` (one line)
    for a malformed one or one that can draw a value out of ``_BOUNDED``."""
    from .sweep_spec import Distribution  # the public module's

    if not isinstance(value, dict):
        if size > 1 and not (isinstance(value, list) and len(value) == size):
            raise ConfigError(
                f"{where} = {value!r}: expected {size} values or a table such as {{uniform = [low, high]}}"
            )
        if size == 1 and not is_number(value):
            raise ConfigError(
                f"{where} = {value!r}: expected a finite number or a table such as {{uniform = [low, high]}}"
            )
        dist = Distribution("constant", (_value(where, value, size),), size)
    else:
        if len(value) != 1 or next(iter(value)) not in _KINDS:
            raise ConfigError(
                f"{where} = {value!r}: expected one key of "
                f"{', '.join(_KINDS)} (e.g. {{uniform = [low, high]}})"
            )
        kind, args = next(iter(value.items()))
        if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or not args:
            raise ConfigError(
                f"{where}.{kind} = {args!r}: expected "
                f"{'a non-empty list of values' if kind == 'choice' else '[a, b]'}"
            )
        parsed = tuple(_value(f"{where}.{kind}[{i}]", a, size) for i, a in enumerate(args))
        if kind == "uniform" and not np.all(np.asarray(parsed[0]) <= np.asarray(parsed[1])):
            raise ConfigError(f"{where}.uniform = {args!r}: expected low <= high")
        if kind == "normal" and not np.all(np.asarray(parsed[1]) >= 0):
            raise ConfigError(f"{where}.normal = {args!r}: expected a non-negative std")
        dist = Distribution(kind, parsed, size)
    if key in _BOUNDED:
        unit, strict = _BOUNDED[key]
        sign = "positive" if strict else "non-negative"
        support = dist.args if dist.kind in ("constant", "choice", "uniform") else None
        if support is None:
            raise ConfigError(
                f"{where} = {value!r}: a normal distribution can draw a "
                f"{'non-positive' if strict else 'negative'} value; use uniform or "
                f"choice ({unit})"
            )
        if not all(np.all(np.asarray(v) > 0 if strict else np.asarray(v) >= 0) for v in support):
            raise ConfigError(f"{where} = {value!r}: expected {sign} values ({unit})")
    return dist


_PAIR_KEYS = ("initial_position", "force_setpoint")
_SCALAR_KEYS = ("object_mass", "control_period", "input_delay")
_NOISE_KEYS = ("angle_std", "rate_std")


def _rigid(scenario: Scenario) -> bool:
    return isinstance(scenario.mechanism.object, RigidObject)


def _parse_sweep(document: dict, source: str) -> tuple[Scenario, SweepSpec]:
    """The body of :func:`~closedchain.analysis.sweep_spec.parse_sweep`."""
    from .sweep_spec import SweepSpec  # the public module's (it imports this one)

    document = dict(document)
    table = document.pop("sweep", None)
    scenario = parse_scenario(document, source=source)
    if table is None:
        raise ConfigError(f"{source}: [sweep] missing; a sweep file needs a [sweep] table")
    if scenario.sensor_noise is not None:
        raise ConfigError(
            f"{source}: [simulation] sensor_noise: a sweep draws its noise per "
            "run; expected it in the [sweep] table (sensor_noise = {angle_std, "
            "rate_std}) instead"
        )
    if scenario.friction is not None and scenario.friction.setpoint == "online":
        raise ConfigError(
            f"{source}: [friction] setpoint = 'online': the sweep draws a "
            "constant force set-point per run and its compiled fold has no "
            "per-sample QP; expected 'constant' (or run simulate)"
        )
    if scenario.actuator_failure is not None:
        raise ConfigError(
            f"{source}: [actuator_failure]: the sweep's summary rollout has "
            "no actuator failure (simulate_compiled runs a declared one); "
            "expected a file without it (run it with `closedchain simulate`)"
        )
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [sweep] must be a table, got {table!r}")
    known = _SCALAR_KEYS + ("object_inertia",) + _PAIR_KEYS + ("sensor_noise",)
    for key in table:
        if key not in known:
            raise ConfigError(f"{source}: [sweep] {key}: unknown key; expected one of {', '.join(known)}")
    if "object_inertia" in table and not _rigid(scenario):
        raise ConfigError(
            f"{source}: [sweep] object_inertia = {table['object_inertia']!r}: "
            "the object is a point mass (no inertia); expected a rigid object "
            '([object] kind = "rigid")'
        )
    defaults = {
        "object_mass": scenario.mechanism.object.mass,
        "control_period": scenario.control_period,
        "input_delay": scenario.input_delay,
        "initial_position": list(scenario.initial_position),
        "force_setpoint": list(scenario.force_setpoint),
    }
    dists = {}
    obj = scenario.mechanism.object
    if isinstance(obj, RigidObject):
        defaults["object_inertia"] = obj.inertia
    for key in _SCALAR_KEYS + _PAIR_KEYS + (("object_inertia",) if _rigid(scenario) else ()):
        try:
            size = {
                "initial_position": len(scenario.initial_position),
                "force_setpoint": len(scenario.force_setpoint),
            }.get(key, 1)
            dists[key] = _distribution(f"[sweep] {key}", key, table.get(key, defaults[key]), size)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    noise = table.get("sensor_noise", {})
    if not isinstance(noise, dict):
        raise ConfigError(
            f"{source}: [sweep] sensor_noise = {noise!r}: expected a table "
            "{angle_std = rad, rate_std = rad/s}"
        )
    for key in noise:
        if key not in _NOISE_KEYS:
            raise ConfigError(
                f"{source}: [sweep] sensor_noise.{key}: unknown key; expected angle_std or rate_std"
            )
    for key in _NOISE_KEYS:
        try:
            dists[key] = _distribution(f"[sweep] sensor_noise.{key}", key, noise.get(key, 0.0), 1)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    spec = SweepSpec(**dists)
    if scenario.method != "rk4":
        raise ConfigError(
            f"{source}: [simulation] integrator = {scenario.method!r}: the sweep "
            "runs the compiled loop, which needs 'rk4'"
        )
    if scenario.initial_torques != "equilibrium":
        raise ConfigError(
            f"{source}: [simulation] initial_torques = "
            f"{scenario.initial_torques!r}: the sweep supports 'equilibrium' only"
        )
    d = spec.control_period
    for period in d.args if d.kind in ("constant", "choice", "uniform") else ():
        if period > scenario.duration:
            raise ConfigError(
                f"{source}: [sweep] control_period = {period!r}: expected at most "
                f"the duration {scenario.duration:g} s"
            )
        samples = scenario.duration / period + 1
        if round(samples) > MAX_SAMPLES:  # a run's rows and noise are held in memory
            raise ConfigError(
                f"{source}: [sweep] control_period = {period!r}: {samples:.3g} "
                f"samples in the {scenario.duration:g} s run; expected at most "
                f"{MAX_SAMPLES:.0e}"
            )
    d = spec.input_delay
    for delay in d.args if d.kind in ("constant", "choice", "uniform") else ():
        if delay >= scenario.duration:
            raise ConfigError(
                f"{source}: [sweep] input_delay = {delay!r}: expected less than "
                f"the duration {scenario.duration:g} s (no command would reach "
                "the plant)"
            )
    return scenario, spec
