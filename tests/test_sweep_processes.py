"""The sweep in forked processes (``scheduler="processes"``, the default): the rows of the
in-process sweep, errors and Ctrl-C as in threads, and threads where forking is unsafe.

The compiled libraries are built as in test_sweep.py (``-O0`` and a fresh cache unless the
environment chooses).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
import tomllib
from importlib import resources

import pytest

from closedchain.analysis import _sweep_processes
from closedchain.analysis._sweep_threads import PIECE
from closedchain.analysis.sweep import parse_sweep, run_chunk, run_sweep, scheduler_used
from closedchain.errors import Interrupted

from _compile_env import compile_settings  # noqa: F401  (autouse: -O0, shared cache)

SWEEP_LINE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="processes fork on Linux only")


@pytest.fixture
def forking(monkeypatch):
    """Fork even where an earlier test left an idle thread behind (Dask's offload thread
    lives as long as the process once distributed has run): the sweep's own code starts
    none, and the rows are what is tested here."""
    monkeypatch.setattr(_sweep_processes, "fork_safe", lambda: True)


def _scenario(duration: float = 0.2, *, sweep: dict | None = None, end=None):
    """sweep_line.toml with a shorter run, another [sweep] table and another line end."""
    document = tomllib.loads(SWEEP_LINE.read_text())
    document["simulation"]["duration"] = duration
    if sweep is not None:
        document["sweep"] = sweep
    if end is not None:
        document["trajectory"]["end"] = end
    return parse_sweep(document, source="processes")


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def _children() -> set[int]:
    """This process's child processes (alive or not yet reaped)."""
    import psutil

    return {child.pid for child in psutil.Process().children()}


def _tag_pid(monkeypatch):
    """run_chunk as the workers (and threads) call it, each row tagged with the pid that made it (the
    forked workers inherit the patched module)."""
    from closedchain.analysis import _sweep_threads

    real = _sweep_processes.run_chunk

    def chunk(*args, **kwargs):
        return [{**row, "pid": os.getpid()} for row in real(*args, **kwargs)]

    for module in (_sweep_processes, _sweep_threads):
        monkeypatch.setattr(module, "run_chunk", chunk)


def test_processes_give_the_in_process_rows(monkeypatch, forking):
    """Two forked workers give the rows of the in-process sweep, in order, none of them made
    in this process; also where every run is flagged and re-run in full (the line leaves
    the workspace), which builds the full rollout and the controller in each worker."""
    scenario, spec = _scenario()
    here = run_sweep(scenario, spec, 12, seed=11, scheduler="none", chunk_size=5)
    _tag_pid(monkeypatch)
    forked = run_sweep(scenario, spec, 12, seed=11, scheduler="processes", workers=2, chunk_size=3)
    assert [row["run"] for row in forked] == list(range(12))
    assert os.getpid() not in {row.pop("pid") for row in forked}
    assert all(_same(a, b) for a, b in zip(here, forked))

    # the line leaves the workspace (run_sweep would refuse the path up front: the private
    # entry); the test_sweep.py threads test's failing sweep, 791 samples to the failure
    failing, failing_spec = _scenario(
        1.0, sweep={"object_mass": 10.0, "control_period": 0.001}, end=[2.5, 0.1]
    )
    parts = [range(i, i + 1) for i in range(4)]
    rows = sorted(
        _sweep_processes.run_processes(failing, failing_spec, 0, parts, 4, 2, None, lambda: None),
        key=lambda row: row["run"],
    )
    assert os.getpid() not in {row.pop("pid") for row in rows}
    expected = run_chunk(failing, failing_spec, 0, range(4))
    assert all(row["status"] == "failed" and row["samples"] == 791 for row in rows), rows
    assert all(_same(a, b) for a, b in zip(expected, rows))


def test_an_error_in_a_worker_is_raised_in_the_caller(monkeypatch, forking):
    """An error in one worker's piece is raised here (pickled back), not turned into rows,
    and the pool is gone afterwards (no worker process left)."""
    scenario, spec = _scenario()
    before = _children()
    real = _sweep_processes.run_chunk

    def chunk(scenario, spec, seed, part):
        if part.start == 3:
            raise ValueError("boom in piece 3")
        return real(scenario, spec, seed, part)

    monkeypatch.setattr(_sweep_processes, "run_chunk", chunk)
    with pytest.raises(ValueError, match="boom in piece 3"):
        run_sweep(scenario, spec, 12, seed=1, scheduler="processes", workers=2, chunk_size=3)
    assert _children() <= before  # every worker stopped and reaped


def test_a_ctrl_c_keeps_every_finished_row_and_stops_the_workers(monkeypatch, forking):
    """A Ctrl-C (here raised by the progress callback once a piece is in) stops handing out
    pieces, lets the running ones finish and keeps every row they finished; no worker is
    left (a stub stands for the runs: 2 ms each)."""
    before = _children()

    def chunk(scenario, spec, seed, piece):
        rows = []
        for i in piece:
            time.sleep(0.002)
            rows.append({"run": i})
        return rows

    def progress(done, total):
        if done:
            raise KeyboardInterrupt

    monkeypatch.setattr(_sweep_processes, "run_chunk", chunk)
    with pytest.raises(Interrupted) as interrupted:
        _sweep_processes.run_processes(None, None, 0, [range(0, 2000)], 2000, 2, progress, lambda: None)
    kept = [row["run"] for row in interrupted.value.finished]
    assert kept == sorted(kept) and len(kept) >= PIECE and len(kept) % PIECE == 0  # whole pieces
    assert len(kept) < 2000 and interrupted.value.total == 2000
    assert _children() <= before


def test_with_another_thread_running_the_sweep_runs_in_threads(monkeypatch):
    """A process with a thread of its own (a Jupyter kernel's, a server's) is not forked:
    the rows are made in this process, by threads, and :func:`scheduler_used` says so."""
    scenario, spec = _scenario()
    here = run_sweep(scenario, spec, 6, seed=2, scheduler="none")
    release = threading.Event()
    other = threading.Thread(target=release.wait, daemon=True)
    other.start()
    try:
        assert scheduler_used("processes") == "threads"
        assert scheduler_used("local") == "local" and scheduler_used(None) is None
        _tag_pid(monkeypatch)
        rows = run_sweep(scenario, spec, 6, seed=2, scheduler="processes", workers=2, chunk_size=3)
    finally:
        release.set()
        other.join()
    assert {row.pop("pid") for row in rows} == {os.getpid()}
    assert all(_same(a, b) for a, b in zip(here, rows))
    if threading.active_count() == 1:  # no other test's thread left in this process
        assert scheduler_used("processes") == "processes"


def test_an_error_that_does_not_pickle_comes_back_as_one_named_error(monkeypatch, forking):
    """An error a worker cannot send back as itself (a review: an attribute that does not
    pickle arrived as a pickling error, an ``__init__`` of two arguments as a broken pool)
    comes back as a WorkerError naming its type and message."""
    from closedchain.errors import WorkerError

    class TwoArguments(Exception):
        def __init__(self, a, b):
            super().__init__(f"{a} and {b}")

    scenario, spec = _scenario()

    def chunk(scenario, spec, seed, part):
        raise TwoArguments("left", "right")

    monkeypatch.setattr(_sweep_processes, "run_chunk", chunk)
    with pytest.raises(WorkerError, match=r"runs 0-2: TwoArguments: left and right"):
        run_sweep(scenario, spec, 6, seed=1, scheduler="processes", workers=2, chunk_size=3)


def test_a_ctrl_c_during_the_warm_up_is_an_interrupt_with_no_rows(forking):
    """As in threads: Ctrl-C before any worker is forked raises Interrupted (0 rows)."""

    def warm():
        raise KeyboardInterrupt

    with pytest.raises(Interrupted) as interrupted:
        _sweep_processes.run_processes(None, None, 0, [range(0, 10)], 10, 2, None, warm)
    assert interrupted.value.finished == [] and interrupted.value.total == 10


def test_a_worker_that_dies_after_its_answer_is_one_named_error(monkeypatch, forking):
    """A review: a worker that died between its answer and its next piece (the OOM killer)
    made the next piece's send raise a bare BrokenPipeError. It is a WorkerError naming how
    the worker ended, and no worker is left (here each worker exits after one piece, and the
    pool looks 0.3 s late, so the send always finds the pipe closed)."""
    from closedchain.errors import WorkerError

    before = _children()

    def serve(job, connection):
        piece = connection.recv()
        connection.send(("rows", [{"run": i} for i in piece]))
        os._exit(3)

    real_ready = _sweep_processes._ready

    def late(busy, timeout):
        time.sleep(0.3)
        return real_ready(busy, timeout)

    monkeypatch.setattr(_sweep_processes, "_serve", serve)
    monkeypatch.setattr(_sweep_processes, "_ready", late)
    with pytest.raises(WorkerError, match=r"a sweep worker process died \(exit status 3"):
        _sweep_processes.run_processes(None, None, 0, [range(0, 4 * PIECE)], 4 * PIECE, 2, None, lambda: None)
    assert _children() <= before
