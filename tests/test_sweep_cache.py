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


def _truncated(data: bytes) -> bytes:
    return data[:1000]


def _flipped(data: bytes) -> bytes:
    """One byte of the array data flipped (the zip's CRC no longer matches)."""
    middle = len(data) // 2
    return data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1 :]


@pytest.mark.parametrize(
    "damage",
    [lambda data: b"not an npz file", _truncated, lambda data: b"", _flipped],
    ids=["garbage", "truncated", "empty", "flipped-byte"],
)
def test_an_unreadable_table_file_is_made_again(counted, tmp_path, damage):
    """A damaged table file (a disk error, a killed writer): made again and replaced, not
    raised (a review: a truncated, empty or CRC-failing file raised BadZipFile or EOFError
    from numpy on every later sweep)."""
    calls, new_process = counted
    new_process()  # no engine of an earlier case: the table is made and stored here
    scenario, _ = _scenario(10.5)
    expected = _sweep_engine._engine(scenario).table(0.002, 101)[0]
    [path] = (tmp_path / "cache" / "models").glob("*.npz")
    path.write_bytes(damage(path.read_bytes()))
    new_process()
    assert (_sweep_engine._engine(scenario).table(0.002, 101)[0] == expected).all()
    assert calls["table"] == 2
    new_process()  # the file was replaced by a whole one
    assert (_sweep_engine._engine(scenario).table(0.002, 101)[0] == expected).all()
    assert calls["table"] == 2


class _ByAddress:
    """A part printed by its memory address, as a callable trajectory is."""


def test_a_part_printed_by_its_address_is_never_cached(tmp_path, monkeypatch):
    """A review: a callable trajectory entered the key as its address, which another
    process's object can share (the sweep then loaded another scenario's table and library:
    wrong rows). Such a part has no key; its table and library are made every time, and
    nothing is stored."""
    import casadi as ca

    from closedchain.analysis._sweep_cache import cached_reference_table

    assert _model_cache.model_key("x", _ByAddress()) is None
    assert _model_cache.model_key("x", lambda t: t) is None
    assert _model_cache.model_key("x", (1.0, "at 0x")) is not None  # a value that reads so
    monkeypatch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path))
    made = []

    def make():
        made.append(1)
        return [[1.0]], [[2.0]], None

    for _ in range(2):
        assert cached_reference_table(_ByAddress(), 0.001, 3, make)[0] == [[1.0]]
    built = []

    def build():
        x = ca.SX.sym("x", 2)
        built.append(1)
        return [ca.Function("twice", [x], [2 * x])]

    for _ in range(2):
        library = _model_cache.model_library(None, build, directory=tmp_path)
        assert library.model_cache == "miss"
    assert len(made) == 2 and len(built) == 2
    assert not (tmp_path / "models").exists()


def test_a_cache_that_cannot_be_written_still_gives_the_library_and_table(tmp_path, monkeypatch):
    """A review: a read-only cache folder raised OSError from the model cache's mkdir and
    writes (the sweep's path since the disk cache). Here ``models`` is a file, so nothing
    can be stored (as root, permissions would not stop a write): both are made and used."""
    import casadi as ca

    from closedchain.analysis._sweep_cache import cached_reference_table

    (tmp_path / "models").write_text("not a folder")
    monkeypatch.setenv("CLOSEDCHAIN_CACHE_DIR", str(tmp_path))

    def build():
        x = ca.SX.sym("x", 2)
        return [ca.Function("twice", [x], [2 * x])]

    library = _model_cache.model_library("read-only", build, directory=tmp_path)
    assert library.model_cache == "miss" and library.fast["twice"]([1.0, 2.0]).tolist() == [2.0, 4.0]
    table = cached_reference_table("read-only", 0.001, 3, lambda: ([[1.0]], [[2.0]], None))
    assert table == ([[1.0]], [[2.0]], None)
    assert (tmp_path / "models").read_text() == "not a folder"


def test_another_python_numpy_or_casadi_is_another_entry(tmp_path, monkeypatch):
    """A review: the model cache's entry named the compiled extension without the Python and
    numpy versions that build_library's own key holds, so two environments sharing a cache
    could load each other's extension. Each version is part of the entry's key now."""
    import casadi as ca
    import numpy as np

    built = []

    def build():
        x = ca.SX.sym("x", 2)
        built.append(1)
        return [ca.Function("twice", [x], [2 * x])]

    assert _model_cache.model_library("versions", build, directory=tmp_path).model_cache == "miss"
    for module, name, value in (
        (_model_cache.sys, "version", "3.99.0 (other)"),
        (np, "__version__", "9.9.9"),
        (ca.CasadiMeta, "version", lambda: "9.9.9"),
    ):
        monkeypatch.setattr(_model_cache, "_BY_KEY", {})
        with monkeypatch.context() as patch:
            patch.setattr(module, name, value)
            assert _model_cache.model_library("versions", build, directory=tmp_path).model_cache != "library"
    monkeypatch.setattr(_model_cache, "_BY_KEY", {})
    assert _model_cache.model_library("versions", build, directory=tmp_path).model_cache == "library"


def test_store_atomic_leaves_nothing_where_the_write_fails(tmp_path):
    """A full disk (the write raises OSError): False, no partial or scratch file left; a
    write that succeeds replaces the file whole."""
    from closedchain._files import store_atomic

    def full(path):
        path.write_bytes(b"part")
        raise OSError(28, "No space left on device")

    target = tmp_path / "entry.bin"
    assert store_atomic(target, full) is False
    assert list(tmp_path.iterdir()) == []
    assert store_atomic(target, lambda path: path.write_bytes(b"whole")) is True
    assert target.read_bytes() == b"whole" and list(tmp_path.iterdir()) == [target]
