"""Private helpers of :mod:`closedchain.analysis.sweep_spec` (the public module is the API):
the parsing and checks of one ``[sweep]`` entry (a constant or a distribution table) into a
:class:`~closedchain.analysis.sweep_spec.Distribution`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConfigError
from .config import MAGNITUDE, is_number

if TYPE_CHECKING:
    from .sweep_spec import Distribution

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
