"""The sweep engine's disk cache (:mod:`closedchain.analysis._sweep_cache`): a new process
(here a new engine with the in-process caches emptied) finds the summary library and the
reference tables by the scenario's description and derives neither, with the same rows; a
changed scenario value derives again; a refused table is not stored.

The compiled libraries are built as in test_sweep.py (``-O0`` unless the environment
chooses), in a cache folder of this test's own.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import pytest

from closedchain.analysis import _sweep_engine
from closedchain.analysis.sweep import parse_sweep, run_chunk
from closedchain.control.compiled import _model_cache

from _compile_env import compile_settings  # noqa: F401  (autouse: -O0)

SWEEP_LINE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"


def _scenario(mass: float, end=(0.9, 0.1)):
    document = tomllib.loads(SWEEP_LINE.read_text())
    document["simulation"]["duration"] = 0.2
    document["mechanism"]["object_mass"] = mass  # a scenario of its own: its own keys
    document["trajectory"]["end"] = list(end)
    return parse_sweep(document, source="cache")


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


@pytest.fixture
def counted(monkeypatch, tmp_path):
    """A cache folder of this test's own, and the derivations each engine makes: the step's
    graph and the reference tables."""
    monkeypatch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path / "cache"))
    calls = {"graph": 0, "table": 0}
    for module, name, what in (
        (_sweep_engine, "step_function", "graph"),
        (_sweep_engine, "reference_table", "table"),
    ):
        real = getattr(module, name)

        def counting(*args, _real=real, _what=what, **kwargs):
            calls[_what] += 1
            return _real(*args, **kwargs)

        monkeypatch.setattr(module, name, counting)

    def new_process():
        """As a new process: no engine, no library kept in memory."""
        monkeypatch.setattr(_sweep_engine, "_ENGINES", {})
        monkeypatch.setattr(_model_cache, "_BY_KEY", {})

    return calls, new_process


def test_a_new_process_derives_nothing_and_gives_the_same_rows(counted):
    calls, new_process = counted
    scenario, spec = _scenario(10.125)
    first = run_chunk(scenario, spec, 3, range(6))
    assert calls["graph"] == 1 and calls["table"] == len(spec.periods())  # derived once
    new_process()
    again = run_chunk(scenario, spec, 3, range(6))
    assert calls == {"graph": 1, "table": len(spec.periods())}  # found on disk
    assert _sweep_engine._engine(scenario).summary_library().model_cache == "library"
    assert all(_same(a, b) for a, b in zip(first, again))
    # another value of the scenario is another key: derived again
    new_process()
    other, other_spec = _scenario(10.25)
    run_chunk(other, other_spec, 3, range(2))
    assert calls["graph"] == 2


def test_a_refused_table_is_not_stored(counted, tmp_path):
    """The line leaves the workspace: the generator refuses a sample; that table is made
    again by the next process (its error is the run's), the others come from disk."""
    calls, new_process = counted
    scenario, spec = _scenario(10.375, end=(2.5, 0.1))
    engine = _sweep_engine._engine(scenario)
    refused = engine.table(0.001, 1001)[3]
    assert refused is not None and len(engine.table(0.001, 1001)[0]) < 1001
    stored = list((tmp_path / "cache" / "models").glob("*.npz"))
    new_process()
    _sweep_engine._engine(scenario).table(0.001, 1001)
    assert calls["table"] == 2 and list((tmp_path / "cache" / "models").glob("*.npz")) == stored


def test_an_unreadable_table_file_is_made_again(counted, tmp_path):
    """A damaged table file (a disk error, a killed writer): made again, not raised."""
    calls, new_process = counted
    scenario, _ = _scenario(10.5)
    expected = _sweep_engine._engine(scenario).table(0.002, 101)[0]
    [path] = (tmp_path / "cache" / "models").glob("*.npz")
    path.write_bytes(b"not an npz file")
    new_process()
    assert (_sweep_engine._engine(scenario).table(0.002, 101)[0] == expected).all()
    assert calls["table"] == 2
