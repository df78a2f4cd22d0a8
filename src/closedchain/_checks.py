"""Boundary checks for arguments (shape, finiteness, kind), shared by every layer.

Numbers: Python ints and floats and numpy real scalars are accepted alike; bools,
strings and complex numbers are not. Every check raises a one-line
:class:`ParameterError` (or :class:`ShapeError` for arrays) naming the argument.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError, ShapeError

#: Most control samples of one run (1000 s at 1 ms). A run holds every sample in memory
#: (about 2 kB each while it runs) and writes a CSV row of ~300 bytes for each.
MAX_SAMPLES = 10**6


def as_vector(value, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of shape ``(size,)``.

    Raises :class:`ShapeError` naming ``name``, the expected and the received shape
    (or the values, for entries that are not real numbers: strings, bools, None).
    """
    array = np.asarray(value)
    if array.dtype.kind not in "iuf":
        raise ShapeError(f"{name} = {value!r}: expected {size} real numbers")
    array = array.astype(float, copy=False)
    if array.shape != (size,):
        raise ShapeError(f"{name}: expected shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ShapeError(f"{name}: expected finite values, got {array.tolist()}")
    return array


def is_real(value) -> bool:
    """True for an int, a float or a numpy real scalar (not a bool, a string or complex)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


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


def positive_integer(value, name: str) -> int:
    """Return ``value`` as an int, raising :class:`ParameterError` unless an integer >= 1
    (a Python or numpy integer; not a bool, not a float)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(f"{name} = {value!r}: expected a positive integer")
    return int(value)


def _finite_number(value, name: str, unit: str) -> float:
    if not is_real(value):
        raise ParameterError(f"{name} = {value!r}: expected a number ({unit})")
    number = float(value)
    if not np.isfinite(number):
        raise ParameterError(f"{name} = {value!r}: expected a finite number ({unit})")
    return number


def instance_of(value, kind: type, name: str) -> None:
    """Raise :class:`ParameterError` naming ``name`` unless ``value`` is a ``kind``."""
    if not isinstance(value, kind):
        article = "an" if kind.__name__[0] in "AEIOU" else "a"
        raise ParameterError(f"{name} = {_short(value)}: expected {article} {kind.__name__}")


def has_methods(value, methods: tuple[str, ...], name: str, expected: str) -> None:
    """Raise :class:`ParameterError` naming ``name`` unless ``value`` has every callable
    of ``methods`` (duck typing for protocols: Plant, Controller, Trajectory)."""
    missing = [m for m in methods if not callable(getattr(value, m, None))]
    if missing:
        raise ParameterError(f"{name} = {_short(value)}: expected {expected}; it has no {', '.join(missing)}")


def callable_of_t(value, name: str, example: str) -> None:
    """Raise :class:`ParameterError` naming ``name`` unless ``value`` is callable."""
    if not callable(value):
        raise ParameterError(f"{name} = {_short(value)}: expected a callable of t, e.g. {example}")


def _short(value) -> str:
    """repr of ``value`` for a one-line message: dataclass reprs of models are long."""
    text = repr(value)
    name = type(value).__name__
    return text if len(text) <= 60 else f"{'an' if name[0] in 'AEIOU' else 'a'} {name}"


def sample_count(duration: float, period: float, *, name: str = "duration") -> int:
    """Control periods in ``duration`` s at ``period`` s: the duration must be a whole
    number of periods (to 1e-9 relative) and at most :data:`MAX_SAMPLES` samples long.
    Raises :class:`ParameterError` naming ``name``; both arguments already positive."""
    periods = duration / period
    if abs(periods - round(periods)) > 1e-9 * periods:
        raise ParameterError(
            f"{name} = {duration!r}: expected a whole number of control periods "
            f"({period:g} s), e.g. {round(periods) * period:.12g} s"
        )
    if round(periods) + 1 > MAX_SAMPLES:
        raise ParameterError(
            f"{name} = {duration!r}: {periods + 1:.3g} control samples at "
            f"{period:g} s; expected at most {MAX_SAMPLES:.0e} "
            f"({(MAX_SAMPLES - 1) * period:g} s)"
        )
    return int(round(periods))


def mass_scale_note(
    phi_at, mass: float, limit: float, name: str = "object_mass", *, split: tuple[int, int] = (2, 4)
) -> str | None:
    """Why ``Phi = [A; D]`` is ill-conditioned, when the object's mass is the reason.

    ``phi_at(m)``: Phi at one configuration with object mass ``m``, its motion rows first
    (``split[0]`` of them: ``A``) then its internal-force rows (up to ``split[1]``: ``D``).
    With massless links ``A`` scales as 1/m and ``D`` not at all, so a mass far from the links' scale
    (1e11 kg, 1e-12 kg with 1 m links) pulls the rows apart. Returns a note naming
    ``name`` when cond(Phi) at the mass that balances the two blocks is below ``limit``
    (the configuration is fine, the mass is not); None when the geometry is singular.
    """
    phi = np.asarray(phi_at(mass), float)
    a_norm, d_norm = np.linalg.norm(phi[0 : split[0]]), np.linalg.norm(phi[split[0] : split[1]])
    if not (np.all(np.isfinite(phi)) and a_norm > 0.0 and d_norm > 0.0):
        return None
    balanced = float(mass * a_norm / d_norm)
    if not 0.0 < balanced < np.inf:
        return None
    singular = np.linalg.svd(np.asarray(phi_at(balanced), float), compute_uv=False)
    cond = singular[0] / singular[-1] if singular[-1] > 0.0 else np.inf
    if not cond < limit:
        return None
    return (
        f"{name} = {mass:g} kg makes Phi = [A; D] ill-conditioned (A scales as 1/m, D "
        f"does not; here cond(Phi) would be {cond:.3g} with a {balanced:.3g} kg object)"
    )


def rotation_matrix(value, name: str) -> tuple:
    """``value`` as a rotation matrix (a tuple of 3 rows), raising :class:`ParameterError`
    naming ``name`` unless a finite (3, 3) orthonormal matrix of determinant +1 (1e-9)."""
    array = np.asarray(value, dtype=float) if not isinstance(value, (str, bytes)) else None
    if (
        array is None
        or array.shape != (3, 3)
        or not np.all(np.isfinite(array))
        or not np.allclose(array.T @ array, np.eye(3), atol=1e-9)
        or np.linalg.det(array) <= 0
    ):
        raise ParameterError(
            f"{name} = {np.asarray(value).tolist()!r}: expected a rotation "
            "matrix (3, 3): orthonormal, determinant +1"
        )
    return tuple(map(tuple, array.tolist()))
