"""The sweep command's faster paths (issue 12) change no row and no file: the local
cluster's workers forked with the engine loaded, the state a worker installs (the gains
with the libraries and tables), the two figures drawn in two processes.

The compiled libraries are built as in test_sweep.py (``-O0`` and a fresh cache unless the
environment chooses).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import threading
import time
import tomllib
from importlib import resources

import pytest

from closedchain.analysis import scenario as scenario_module
from closedchain.analysis.sweep import (
    parse_sweep,
    run_chunk,
    run_sweep,
    scheduler_used,
    summarize,
    warm_sweep,
)
from closedchain.analysis.sweep_engine import _Engine, run_one
from closedchain.interfaces import sweep_plots
from closedchain.interfaces.sweep_cli import add_sweep_parser, run_sweep_command

from _compile_env import compile_settings  # noqa: F401  (autouse: -O0, shared cache)

SWEEP_LINE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"


def _short_document() -> dict:
    """sweep_line.toml with a 0.2 s run (its [sweep] table: two periods, noise)."""
    document = tomllib.loads(SWEEP_LINE.read_text())
    document["simulation"]["duration"] = 0.2
    return document


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep", *map(str, argv)])


def test_processes_threads_and_the_local_cluster_write_the_in_process_files(tmp_path, monkeypatch):
    """The whole command in forked processes, in threads and on the local cluster against
    ``--scheduler none``:
    the same sweep.csv, byte for byte, the same summary.json but for the wall time and the
    scheduler's name, and both figures; in threads and in process the command has no thread
    of its own left when the second figure's child would be forked (the pool's threads
    joined, no tqdm monitor thread: either made it draw both figures itself)."""
    pytest.importorskip("distributed")
    config = tmp_path / "short.toml"
    config.write_text(SWEEP_LINE.read_text().replace("duration = 1.0\ncontrol", "duration = 0.2\ncontrol"))
    threads_at_fork, threads_before = {}, {}
    real_fork = sweep_plots._fork

    def fork(*args, **kwargs):
        threads_at_fork[current] = threading.active_count()
        return real_fork(*args, **kwargs)

    monkeypatch.setattr(sweep_plots, "_fork", fork)
    folders, used = {}, {}
    for scheduler in ("none", "processes", "threads", "local"):
        current = scheduler
        threads_before[scheduler] = threading.active_count()  # other tests' may still run
        used[scheduler] = scheduler_used(scheduler)  # "threads" if another test left one
        folders[scheduler] = tmp_path / scheduler
        assert (
            run_sweep_command(
                _args(
                    config,
                    "--n",
                    12,
                    "--seed",
                    4,
                    "--out",
                    folders[scheduler],
                    "--scheduler",
                    scheduler,
                    "--workers",
                    2,
                    "--quiet",
                )
            )
            == 0
        )
    here = folders["none"]
    assert len((here / "sweep.csv").read_text().splitlines()) == 13

    def summary(folder):
        data = json.loads((folder / "summary.json").read_text())
        assert data.pop("scheduler") == used[folder.name]
        data.pop("wall_time_s")
        return data

    for other in (folders["processes"], folders["threads"], folders["local"]):
        assert (here / "sweep.csv").read_bytes() == (other / "sweep.csv").read_bytes()
        assert summary(here) == summary(other)
        for name in ("sweep.png", "sensitivity.png"):
            assert (other / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for scheduler in ("none", "processes", "threads"):  # the command left no thread of its own
        assert threads_at_fork[scheduler] <= threads_before[scheduler], (threads_at_fork, threads_before)


def test_a_worker_given_the_state_designs_no_gains_and_gives_the_same_rows(monkeypatch):
    """A fresh engine (a worker's) that installs the main process's state runs without
    designing an outer loop (which would import python-control, ~1 s) or building a
    controller, and gives the rows of the engine that built the state."""
    scenario, spec = parse_sweep(_short_document(), source="e2e")
    state = warm_sweep(scenario, spec)
    assert set(state["gains"]) == {(period, 0.0) for period in spec.periods()}
    expected = run_chunk(scenario, spec, 2, range(6))
    worker = _Engine(scenario)
    worker.install(state)

    def refused(*_args, **_kwargs):
        raise AssertionError("a worker with the state designed or built this again")

    monkeypatch.setattr(scenario_module.Scenario, "designed_outer_loop", refused)
    monkeypatch.setattr(scenario_module.Scenario, "controller", refused)
    rows = [run_one(scenario, spec, 2, i, engine=worker) for i in range(6)]
    assert {row["control_period_s"] for row in rows} == set(spec.periods())  # both drawn
    assert all(_same(a, b) for a, b in zip(rows, expected))


@pytest.fixture(scope="module")
def study():
    scenario, spec = parse_sweep(_short_document(), source="e2e")
    rows = run_sweep(scenario, spec, 8, seed=1, scheduler="none")
    return rows, summarize(rows)


def test_the_child_draws_the_figure_this_process_draws_and_leaves_no_orphan(tmp_path, study, monkeypatch):
    """sensitivity.png drawn in the forked child has the bytes of the one this process draws
    when the child dies before drawing (status 1; matplotlib's PNG holds no time stamp).
    An error in this process's figure: the child is killed and reaped before it goes on."""
    rows, summary = study
    # the fork is taken only from a single-threaded process: a thread an earlier test left
    # (Dask's, a progress bar's) must not turn this test's child into an in-process draw
    monkeypatch.setattr(sweep_plots.threading, "active_count", lambda: 1)
    with sweep_plots.sweep_figures(rows, summary, tmp_path / "child", "e2e"):
        pass
    real_fork, children = sweep_plots._fork, []

    def failing_child(draw, *args):
        pid = os.fork()
        if pid == 0:
            os._exit(1)
        children.append(pid)
        return pid

    monkeypatch.setattr(sweep_plots, "_fork", failing_child)
    with sweep_plots.sweep_figures(rows, summary, tmp_path / "here", "e2e"):
        pass
    for name in ("sweep.png", "sensitivity.png"):
        assert (tmp_path / "child" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()

    def counted(draw, *args):
        children.append(real_fork(draw, *args))
        return children[-1]

    def broken(*_args, **_kwargs):
        raise ValueError("broken histogram")

    monkeypatch.setattr(sweep_plots, "_fork", counted)
    monkeypatch.setattr(sweep_plots, "sweep_figure", broken)
    with pytest.raises(ValueError, match="broken histogram"):
        with sweep_plots.sweep_figures(rows, summary, tmp_path / "broken", "e2e"):
            pass
    assert len(children) == 2 and children[-1] is not None
    with pytest.raises(ChildProcessError):  # killed and reaped: no orphan
        os.waitpid(children[-1], os.WNOHANG)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the figure's child is forked (POSIX)")
def test_a_stuck_figure_child_is_killed_at_the_deadline():
    """A child that never finishes (stuck on a lock it inherited at the fork) does not hang
    the command: _wait kills and reaps it at the deadline and says it drew nothing."""
    child = os.fork()
    if child == 0:  # pragma: no cover (the child)
        time.sleep(60)
        os._exit(0)
    start = time.monotonic()
    assert sweep_plots._wait(child, 0.2) is None
    assert time.monotonic() - start < 5.0
    with pytest.raises(ChildProcessError):  # reaped: no zombie left
        os.waitpid(child, os.WNOHANG)


def test_no_figure_child_is_forked_from_a_process_with_other_threads():
    """A fork copies the locks other threads hold; with a second thread alive the figure is
    drawn in this process (_fork gives None and forks nothing)."""
    import threading

    release = threading.Event()
    worker = threading.Thread(target=release.wait, daemon=True)
    worker.start()
    try:
        assert sweep_plots._fork(lambda: None) is None
    finally:
        release.set()
        worker.join()
