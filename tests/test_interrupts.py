"""Ctrl-C (SIGINT) to a real ``closedchain`` process: exit 130, one line, no traceback,
partial results where they make sense, and no worker left running (issue 13).

Each child starts with SIGINT at its default (a test run started in the background
inherits it ignored, as a shell does for ``&``), as under a terminal.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np
import psutil
import pytest

SCENARIOS = resources.files("closedchain") / "scenarios"
#: Seconds the workers of a batch may take to stop after SIGINT (the issue's bound).
STOP_WITHIN = 2.0


def _start(argv: list[str], cwd: Path, *, group: bool = False) -> tuple[subprocess.Popen, list[str]]:
    """``python -m closedchain argv`` in ``cwd`` (in a process group of its own when
    ``group``, as a terminal's foreground job); its stderr collected by a thread."""

    def child():
        if group:
            os.setpgrp()
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    process = subprocess.Popen(
        [sys.executable, "-m", "closedchain", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=child,
    )
    chunks: list[str] = []

    def read():
        while chunk := process.stderr.read(1):
            chunks.append(chunk)

    threading.Thread(target=read, daemon=True).start()
    return process, chunks


def _wait_for(condition, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _finish(process: subprocess.Popen, chunks: list[str]) -> list[str]:
    """Exit status 130 and stderr's lines, the last one the one-line message."""
    process.wait(timeout=60)
    time.sleep(0.1)  # the reader thread's last characters
    text = "".join(chunks)
    assert process.returncode == 130, text
    assert "Traceback" not in text, text
    lines = [line for line in re.split(r"[\r\n]", text) if line.strip()]
    assert lines[-1].startswith("error: interrupted (Ctrl-C)"), text
    return lines


def _circle(tmp_path: Path, duration: float, substeps: int = 4) -> Path:
    path = tmp_path / "circle.toml"
    path.write_text(
        (SCENARIOS / "paper_circle.toml")
        .read_text()
        .replace("duration = 2.0", f"duration = {duration}")
        .replace("rk4_substeps = 4", f"rk4_substeps = {substeps}")
    )
    return path


def test_sigint_during_simulate_writes_the_samples_so_far(tmp_path):
    """Interrupted once the progress bar shows samples done: exit 130, timeseries.csv and
    metrics.json of the samples before it. The paper's 2 s circle, each period integrated
    in 1000 RK4 steps (~1 ms a sample: the run lasts seconds, its path check does not)."""
    process, chunks = _start(
        ["simulate", str(_circle(tmp_path, 2.0, substeps=1000)), "--out", "out"], tmp_path
    )
    _wait_for(lambda: re.search(r"\|\s*[1-9]\d*/2001", "".join(chunks)), "samples done")
    process.send_signal(signal.SIGINT)
    lines = _finish(process, chunks)
    assert "written to out (status: interrupted)" in lines[-1]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and "interrupted (Ctrl-C) at t =" in metrics["message"]
    table = np.loadtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2)
    assert 0 < len(table) == metrics["samples"] < 2001
    assert sorted(p.name for p in tmp_path.iterdir()) == ["circle.toml", "out"]  # no lock left


def test_sigint_during_the_pre_run_check_writes_nothing(tmp_path):
    """900 s of circle: the desired path's 900 001 samples are checked before the run."""
    process, chunks = _start(["simulate", str(_circle(tmp_path, 900.0)), "--out", "out", "--quiet"], tmp_path)
    _wait_for(lambda: (tmp_path / ".out.lock").exists(), "the --out lock (the work begins)")
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    lines = _finish(process, chunks)
    assert lines == ["error: interrupted (Ctrl-C); nothing written"]
    assert [p.name for p in tmp_path.iterdir()] == ["circle.toml"]


def _workers(process: subprocess.Popen, count: int) -> list[psutil.Process]:
    """The ``count`` worker processes below ``process`` (multiprocessing's resource
    tracker, which leaves when its parent does, is not a worker)."""
    parent = psutil.Process(process.pid)

    def found():
        try:
            return [
                child
                for child in parent.children(recursive=True)
                if "resource_tracker" not in " ".join(child.cmdline())
            ]
        except psutil.Error:
            return []

    _wait_for(lambda: len(found()) >= count, f"{count} workers")
    return found()


@pytest.mark.parametrize("group", [False, True], ids=["to the command", "to its group"])
def test_sigint_stops_the_reproduce_workers_at_once(tmp_path, group):
    """Today the process pool finished its runs (~45 s) before exiting. SIGINT to the
    command alone (its workers ignore it) or to the whole process group (a terminal's
    Ctrl-C): every worker gone within 2 s, exit 130, finished runs kept as run folders."""
    process, chunks = _start(["reproduce", "--out", "out", "--quiet", "--jobs", "2"], tmp_path, group=group)
    workers = _workers(process, 2)
    time.sleep(1.0)
    sent = time.monotonic()
    if group:
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGINT)
    _, alive = psutil.wait_procs(workers, timeout=STOP_WITHIN)
    assert not alive, f"workers still running {STOP_WITHIN} s after SIGINT: {alive}"
    assert time.monotonic() - sent < STOP_WITHIN + 0.5
    lines = _finish(process, chunks)
    assert re.match(r"error: interrupted \(Ctrl-C\): \d+ of 39 runs finished, ", lines[-1])
    finished = int(re.search(r"(\d+) of 39", lines[-1]).group(1))
    out = tmp_path / "out"
    assert (not out.exists()) if finished == 0 else len(list(out.iterdir())) == finished


@pytest.mark.parametrize("wait", [0.0, 2.0], ids=["while the cluster starts", "while it runs"])
def test_sigint_stops_the_sweep_cluster_at_once(tmp_path, wait):
    """The local Dask cluster's two worker processes are gone within 2 s of SIGINT, and
    the one line is all stderr says, also when the Ctrl-C comes as the worker processes
    appear (their nannies still starting: asyncio printed "Task exception was never
    retrieved" with two tracebacks at exit, seen twice under load; on a quiet machine the
    start is usually over before the signal lands, so this case cannot force that race)."""
    process, chunks = _start(
        [
            "sweep",
            str(SCENARIOS / "sweep_line.toml"),
            "--n",
            "100000",
            "--out",
            "out",
            "--quiet",
            "--workers",
            "2",
            "--scheduler",
            "local",
        ],
        tmp_path,
    )
    workers = _workers(process, 2)
    time.sleep(wait)
    process.send_signal(signal.SIGINT)
    _, alive = psutil.wait_procs(workers, timeout=STOP_WITHIN)
    assert not alive, f"Dask workers still running {STOP_WITHIN} s after SIGINT: {alive}"
    lines = _finish(process, chunks)
    assert re.match(r"error: interrupted \(Ctrl-C\): \d+ of 100000 runs finished, ", lines[-1])
    if (tmp_path / "out").exists():
        summary = json.loads((tmp_path / "out" / "summary.json").read_text())
        assert summary["interrupted"] is True and summary["runs_planned"] == 100000
        assert summary["runs"] == len((tmp_path / "out" / "sweep.csv").read_text().splitlines()) - 1


@pytest.mark.parametrize(
    "scheduler, group",
    [("processes", False), ("processes", True), ("threads", False)],
    ids=["processes, to the command", "processes, to its group", "threads"],
)
def test_sigint_stops_the_sweep_at_once(tmp_path, scheduler, group):
    """The default scheduler (processes forked from the command) and threads of the
    command: once runs are finishing (the progress bar moved), SIGINT to the command (or,
    as a terminal's Ctrl-C, to its whole group: the workers ignore it) ends it within 2 s,
    one line, exit 130, the finished runs' rows and summary written, no process of its own
    left (the workers, the figure process)."""
    command = ["sweep", str(SCENARIOS / "sweep_line.toml"), "--n", "100000", "--out", "out"]
    process, chunks = _start([*command, "--workers", "2", "--scheduler", scheduler], tmp_path, group=group)
    _wait_for(lambda: re.search(r"\b[1-9]\d*/100000\b", "".join(chunks)), "finished runs on the bar")
    children = psutil.Process(process.pid).children(recursive=True)
    assert len(children) >= (3 if scheduler == "processes" else 1), children  # workers + figures
    sent = time.monotonic()
    if group:
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGINT)
    _, alive = psutil.wait_procs(children, timeout=STOP_WITHIN)
    assert not alive, f"still running {STOP_WITHIN} s after SIGINT: {alive}"
    lines = _finish(process, chunks)
    assert time.monotonic() - sent < STOP_WITHIN + 0.5
    assert re.match(r"error: interrupted \(Ctrl-C\): \d+ of 100000 runs finished, ", lines[-1])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["runs"] > 0
    assert summary["runs"] == len((tmp_path / "out" / "sweep.csv").read_text().splitlines()) - 1


def test_a_ctrl_c_that_casadi_swallows_still_stops_the_run(tmp_path, capsys, monkeypatch):
    """CasADi consumes a KeyboardInterrupt raised while it builds a function graph (here:
    the plant's first step, as a SIGINT 0.05 s into building a 1000-step RK4 period does);
    the command's handler keeps it pending and the next sample raises it again."""
    import closedchain.simulation.reduced_plant as plant
    from closedchain.interfaces.cli import main

    real_step = plant.ReducedPlant.step

    def swallowing_step(self, data, u, period):
        if not getattr(swallowing_step, "done", False):
            swallowing_step.done = True
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)  # the handler runs here, and raises
            except KeyboardInterrupt:
                pass  # ... and the library drops it
        real_step(self, data, u, period)

    monkeypatch.setattr(plant.ReducedPlant, "step", swallowing_step)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        code = main(["simulate", str(_circle(tmp_path, 2.0)), "--out", str(tmp_path / "out"), "--quiet"])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    finally:
        signal.signal(signal.SIGINT, previous)
    assert code == 130
    assert "error: interrupted (Ctrl-C) at t = 0.001 s" in capsys.readouterr().err
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["samples"] == 2


def test_a_ctrl_c_inside_pydantics_schema_build_reads_as_an_interrupt():
    """SIGINT while pydantic-core builds a model's schema (the scenario schema's import, seen
    under load in the pre-run-check test above) comes back as its SchemaError naming the
    KeyboardInterrupt, with no cause: is_interrupt must still see the Ctrl-C, and nothing
    else that mentions no KeyboardInterrupt."""
    from pydantic_core import SchemaError

    from closedchain.errors import is_interrupt

    wrapped = SchemaError(
        "Error building `model` serializer:\n  SchemaError: Field `direction`:\n  KeyboardInterrupt: "
    )
    assert is_interrupt(wrapped)
    assert not is_interrupt(SchemaError("Error building `model` serializer: bad field"))
    assert not is_interrupt(ValueError("KeyboardInterrupt"))


def _sweep_started(tmp_path: Path) -> tuple[subprocess.Popen, list[str], list]:
    """The default sweep (forked workers) in a group of its own, once runs are finishing;
    its processes (two workers, the figure process)."""
    command = ["sweep", str(SCENARIOS / "sweep_line.toml"), "--n", "100000", "--out", "out"]
    process, chunks = _start([*command, "--workers", "2"], tmp_path, group=True)
    _wait_for(lambda: re.search(r"\b[1-9]\d*/100000\b", "".join(chunks)), "finished runs on the bar")
    children = psutil.Process(process.pid).children(recursive=True)
    assert len(children) >= 3, children
    return process, chunks, children


@pytest.mark.parametrize("kill", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_the_sweep_killed_alone_leaves_no_process(tmp_path, kill):
    """A review found the workers and the figure process alive for good after the command
    alone was killed (the OOM killer, ``timeout``), holding its output's lock: each dies
    with it now (PR_SET_PDEATHSIG), and a new sweep may write the same folder."""
    process, _, children = _sweep_started(tmp_path)
    process.send_signal(kill)
    process.wait(timeout=60)
    _, alive = psutil.wait_procs(children, timeout=STOP_WITHIN)
    assert not alive, f"still running {STOP_WITHIN} s after the command died: {alive}"


def test_a_double_ctrl_c_still_ends_the_sweep_with_its_rows(tmp_path):
    """Two Ctrl-Cs 10 ms apart (a review found the command hung after its line, the rows
    lost): the second is held back while the workers stop; exit 130, one line, the rows."""
    process, chunks, children = _sweep_started(tmp_path)
    os.killpg(process.pid, signal.SIGINT)
    time.sleep(0.01)
    os.killpg(process.pid, signal.SIGINT)
    _, alive = psutil.wait_procs(children, timeout=STOP_WITHIN + 2.0)
    assert not alive, alive
    lines = _finish(process, chunks)
    assert re.match(r"error: interrupted \(Ctrl-C\): [1-9]\d* of 100000 runs finished, ", lines[-1])
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["interrupted"] is True


def test_a_worker_killed_mid_sweep_is_one_line(tmp_path):
    """A worker killed (the OOM killer's SIGKILL): one line naming it, exit 2, no traceback,
    no process left."""
    process, chunks, children = _sweep_started(tmp_path)
    workers = [child for child in children if child.ppid() == process.pid]
    os.kill(workers[-1].pid, signal.SIGKILL)
    process.wait(timeout=60)
    time.sleep(0.1)
    text = "".join(chunks)
    assert process.returncode == 2, text
    assert "Traceback" not in text, text
    assert re.split(r"[\r\n]", text.strip())[-1].startswith("error: a sweep worker process died"), text
    _, alive = psutil.wait_procs(children, timeout=STOP_WITHIN)
    assert [child for child in alive if child.pid != workers[-1].pid] == []
