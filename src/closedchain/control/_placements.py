"""Pole placements remembered across processes (the outer loop's gains).

``control.place`` needs python-control, whose import (scipy.signal, matplotlib.pyplot)
costs ~1 s of CPU: more than the rest of parsing a scenario, and paid again by every new
process (``closedchain sweep``, a worker). The placement of the same poles by the same
versions of python-control, scipy and numpy gives the same gains, so the gains an outer
loop was built with are kept in ``pole_placements.json`` in the compiled libraries' cache
folder (:func:`~closedchain.control.compiled.cache_dir`) and read back bit for bit (JSON
floats are written with ``repr``, which round-trips). A file of other versions, an
unreadable or malformed file, or a folder that cannot be written: the gains are placed as
before (nothing is raised).
"""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

import numpy as np

from .._files import store_atomic

__all__ = ["recall", "remember"]

_FILE = "pole_placements.json"
#: Most placements kept (the oldest leave first); a scenario has one or a few pole sets.
_MAX_ENTRIES = 256
_memory: dict[str, list[float]] = {}
_versions: dict[str, str] = {}


def _key(poles) -> str:
    return repr(tuple(complex(p) for p in np.asarray(poles, dtype=complex).ravel()))


def _current_versions() -> dict[str, str]:
    if not _versions:
        for name in ("control", "scipy", "numpy"):
            try:
                _versions[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                _versions[name] = "none"
    return _versions


def _path() -> Path:
    from .compiled import cache_dir

    return cache_dir() / _FILE


def _read() -> dict[str, list[float]]:
    try:
        document = json.loads(_path().read_text(encoding="utf-8"))
        if document.get("versions") != _current_versions():
            return {}
        gains = document["gains"]
        return {
            key: value
            for key, value in gains.items()
            if isinstance(value, list) and all(isinstance(v, float) for v in value)
        }
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return {}


def recall(poles) -> np.ndarray | None:
    """The gains remembered for ``poles`` (a copy), or None."""
    key = _key(poles)
    if key not in _memory:
        _memory.update(_read())
    value = _memory.get(key)
    return None if value is None else np.array(value, dtype=float)


def remember(poles, gains) -> None:
    """Keep ``gains`` (the placement of ``poles``) here and in the file (best effort)."""
    key = _key(poles)
    _memory[key] = [float(g) for g in np.asarray(gains, dtype=float).ravel()]
    entries = {**_read(), key: _memory[key]}
    entries = dict(list(entries.items())[-_MAX_ENTRIES:])
    document = {"versions": _current_versions(), "gains": entries}
    store_atomic(_path(), lambda scratch: scratch.write_text(json.dumps(document), encoding="utf-8"))
