"""The sweep command's figure process (:mod:`closedchain.interfaces._figure_process`): forked
at the command's start, it draws both figures from the rows it is sent; where it fails the
command draws them itself; on an error it is killed and reaped.

The compiled libraries are built as in test_sweep.py (``-O0`` and a fresh cache unless the
environment chooses).
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib import resources
from pathlib import Path

import pytest

from closedchain.errors import ConfigError
from closedchain.interfaces import _figure_process, sweep_plots
from closedchain.interfaces.sweep_cli import add_sweep_parser, run_sweep_command

from _compile_env import compile_settings  # noqa: F401  (autouse: -O0, shared cache)

SWEEP_LINE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="it forks on Linux only")

PNG = b"\x89PNG\r\n\x1a\n"


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_sweep_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep", *map(str, argv)])


@pytest.fixture
def short(tmp_path):
    config = tmp_path / "short.toml"
    config.write_text(SWEEP_LINE.read_text().replace("duration = 1.0\ncontrol", "duration = 0.2\ncontrol"))
    return config


@pytest.fixture
def started(monkeypatch):
    """The figure processes the commands start (forked even where an earlier test left an
    idle thread behind: Dask's offload thread), and the figures this process drew."""
    processes, drawn = [], []
    real_start = _figure_process.FigureProcess.start.__func__

    def start(cls):
        process = real_start(cls)
        processes.append((process, None if process is None else process.pid))
        return process

    def fork(draw, *args, group=False):
        pid = os.fork()
        if pid:
            return pid
        code = 1
        try:
            if group:
                os.setpgid(0, 0)
            draw(*args)
            code = 0
        finally:
            os._exit(code)

    for name in ("sweep_figure", "sensitivity_figure"):
        real = getattr(sweep_plots, name)

        def record(*args, _real=real, _name=name, **kwargs):
            drawn.append((os.getpid(), _name))
            return _real(*args, **kwargs)

        monkeypatch.setattr(sweep_plots, name, record)
    monkeypatch.setattr(_figure_process.FigureProcess, "start", classmethod(start))
    monkeypatch.setattr(sweep_plots, "_fork", fork)
    return processes, drawn


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_the_figure_process_draws_both_figures(short, tmp_path, started):
    """Both PNGs are written, and by the figure process: this process draws neither."""
    processes, drawn = started
    out = tmp_path / "out"
    assert run_sweep_command(_args(short, "--n", 6, "--out", out, "--quiet", "--workers", 2)) == 0
    [(process, pid)] = processes
    assert pid is not None and process.pid is None and _gone(pid)  # finished and reaped
    for name in ("sweep.png", "sensitivity.png"):
        assert (out / "figures" / name).read_bytes()[:8] == PNG
    assert [pid for pid, _ in drawn if pid == os.getpid()] == []


def test_where_the_figure_process_fails_the_command_draws_the_figures(short, tmp_path, started, monkeypatch):
    """A figure process that dies before it reads its job: the command draws both figures
    itself (as :func:`~closedchain.interfaces.sweep_plots.sweep_figures` does), and still
    succeeds."""
    processes, drawn = started

    def broken(read_end, write_end):
        raise RuntimeError("the figure process broke")

    monkeypatch.setattr(_figure_process, "_serve", broken)
    out = tmp_path / "out"
    assert run_sweep_command(_args(short, "--n", 6, "--out", out, "--quiet", "--workers", 2)) == 0
    for name in ("sweep.png", "sensitivity.png"):
        assert (out / "figures" / name).read_bytes()[:8] == PNG
    # drawn here as without a figure process: the first here, the second in a child
    assert [name for pid, name in drawn if pid == os.getpid()] == ["sweep_figure"]


def test_an_error_after_the_fork_kills_and_reaps_the_figure_process(tmp_path, started):
    """A sweep file refused after the figure process was forked: the one-line ConfigError,
    nothing written, and no figure process left (killed and reaped, not a zombie)."""
    processes, _ = started
    bad = tmp_path / "bad.toml"
    bad.write_text(
        SWEEP_LINE.read_text().replace("object_mass = {uniform = [5.0, 15.0]}", "object_mass = {}")
    )
    out = tmp_path / "out"
    with pytest.raises(ConfigError):
        run_sweep_command(_args(bad, "--n", 6, "--out", out, "--quiet"))
    assert not out.exists()
    [(process, pid)] = processes
    assert pid is not None and process.pid is None and _gone(pid)  # killed and reaped


def test_a_figure_process_reaped_by_another_still_counts_as_drawn(short, tmp_path, started, monkeypatch):
    """A library that reaps every child (Dask's local cluster does) takes the figure
    process's exit status: its report comes through the pipe, so the command neither fails
    nor draws the figures again."""
    processes, drawn = started
    real_finish = _figure_process.FigureProcess.finish

    def finish(self):
        os.waitpid(self.pid, 0)  # the other reaper, first (once the process has exited)
        return real_finish(self)

    monkeypatch.setattr(_figure_process.FigureProcess, "finish", finish)
    out = tmp_path / "out"
    assert run_sweep_command(_args(short, "--n", 6, "--out", out, "--quiet", "--workers", 2)) == 0
    for name in ("sweep.png", "sensitivity.png"):
        assert (out / "figures" / name).read_bytes()[:8] == PNG
    assert [pid for pid, _ in drawn if pid == os.getpid()] == []


def test_a_stalled_figure_process_does_not_stall_the_command(monkeypatch):
    """A figure process that stops reading (here SIGSTOP; a first matplotlib import that
    builds its font cache) while the job is bigger than the pipe's buffer: the job's write
    gives up at the deadline and the process is killed and reaped (the command then draws
    the figures itself)."""
    import signal
    import time

    monkeypatch.setattr(sweep_plots, "CHILD_DEADLINE", 0.5)
    # fork even where an earlier test left an idle thread behind (Dask's offload thread)
    monkeypatch.setattr(sweep_plots.threading, "active_count", lambda: 1)
    process = _figure_process.FigureProcess.start()
    assert process is not None
    pid = process.pid
    os.kill(pid, signal.SIGSTOP)
    rows = [{"run": i, "status": "success", "message": "x" * 100} for i in range(5000)]  # ~1 MB
    start = time.monotonic()
    assert process.draw(rows, {}, Path("/nonexistent"), "stalled") is False
    assert time.monotonic() - start < 5.0
    assert process.pid is None and _gone(pid)


def test_stopping_the_figure_process_ends_its_drawing_child_too(tmp_path, monkeypatch):
    """An error while the figures are drawn (a review: the child drawing the second figure
    was left running and drew into the removed staging folder): the figure process's whole
    group is killed."""
    import time

    import psutil

    def slow(*args, **kwargs):
        time.sleep(30)

    monkeypatch.setattr(sweep_plots, "sensitivity_figure", slow)
    monkeypatch.setattr(sweep_plots, "sweep_figure", slow)
    # fork even where an earlier test left an idle thread behind (Dask's offload thread)
    monkeypatch.setattr(sweep_plots.threading, "active_count", lambda: 1)
    process = _figure_process.FigureProcess.start()
    assert process is not None
    pid = process.pid
    assert process.draw([{"run": 0}], {}, tmp_path / "figures", "slow") is True
    deadline = time.monotonic() + 30
    while not psutil.Process(pid).children() and time.monotonic() < deadline:
        time.sleep(0.05)  # the figure process imports matplotlib, then forks its child
    [grandchild] = psutil.Process(pid).children()
    process.stop()
    assert _gone(pid)
    psutil.wait_procs([grandchild], timeout=2.0)
    assert not grandchild.is_running()
