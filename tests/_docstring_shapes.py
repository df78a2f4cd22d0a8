"""The free-form shape notation of the docstrings not yet in numpydoc sections
(``names (k, n) unit; ...``, e.g. :class:`~closedchain.simulation.plant3d.
SimulationResult3D`): ``documented_shapes(doc) -> {name: (symbol, ...)}``. The numpydoc
sections are read by ``test_documented_shapes.py``."""

from __future__ import annotations

import re

_ENTRY = re.compile(r"((?:\w+, )*\w+) \(([^()]*)\)")


def documented_shapes(doc: str) -> dict[str, tuple[str, ...]]:
    """{name: (symbol, ...)} of every ``names (n, symbol)`` entry of a docstring."""
    shapes = {}
    for names, shape in _ENTRY.findall(" ".join(doc.split())):
        parts = tuple(p.strip() for p in shape.split(",") if p.strip())
        if not parts or parts[0] != "n" and not all(re.fullmatch(r"[\w ]+", p) for p in parts):
            continue
        for name in names.split(", "):
            shapes[name] = parts
    return shapes
