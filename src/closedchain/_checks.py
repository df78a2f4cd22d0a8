"""Boundary checks for numeric arguments (shape and finiteness)."""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, ShapeError


def as_vector(value, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of shape ``(size,)``.

    Raises :class:`ShapeError` naming ``name``, the expected and the received shape.
    """
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ShapeError(f"{name}: expected shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ShapeError(f"{name}: expected finite values, got {array.tolist()}")
    return array


def positive(value, name: str, unit: str) -> float:
    """Return ``value`` as a float, raising :class:`ParameterError` unless finite and > 0."""
    number = _finite_number(value, name, unit)
    if number <= 0.0:
        raise ParameterError(f"{name} = {value!r}: expected a positive number ({unit})")
    return number


def non_negative(value, name: str, unit: str) -> float:
    """Return ``value`` as a float, raising :class:`ParameterError` unless finite and >= 0."""
    number = _finite_number(value, name, unit)
    if number < 0.0:
        raise ParameterError(f"{name} = {value!r}: expected a non-negative number ({unit})")
    return number


def _finite_number(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} = {value!r}: expected a number ({unit})")
    number = float(value)
    if not np.isfinite(number):
        raise ParameterError(f"{name} = {value!r}: expected a finite number ({unit})")
    return number
