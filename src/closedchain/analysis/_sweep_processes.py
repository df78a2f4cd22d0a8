"""The sweep on one machine in forked processes (:func:`.sweep.run_sweep` with
``scheduler="processes"``, the default).

The workers are forked from this process AFTER the warm-up, so each starts with this
process's compiled libraries, reference tables and gains already in memory: no import, no
compilation, nothing pickled but the run indices going out and the rows coming back. Unlike
threads (:mod:`._sweep_threads`), they share no GIL: the ~0.3 ms of numpy around each
compiled rollout (the draws, the start, the row) no longer waits for the other worker's,
which took two threads to ~0.8 of twice one core's rate and takes two processes to ~0.95.

Fork is used only where it is safe: on Linux, from a process with no other Python thread
(a thread holding a lock at the fork would leave it held in the child forever). Elsewhere,
and in a process that runs threads of its own (a Jupyter kernel, a GUI, a web server),
the sweep runs in threads instead: :func:`fork_safe` decides, :func:`scheduler_used` names
the outcome.

The pool is this module's own, not :class:`concurrent.futures.ProcessPoolExecutor`: a pipe
per worker, pieces of :data:`~._sweep_threads.PIECE` runs handed out as workers finish,
and no thread in this process (the executor's manager and queue-feeder threads could hang
the interpreter's exit after a Ctrl-C: a feeder blocked on a full pipe to dead workers).

Ctrl-C: the workers ignore SIGINT (a terminal sends it to the whole process group); this
process stops handing out runs, lets the pieces being run finish (tens of ms; at most
:data:`STOP_WAIT` s, then the workers are killed; a second Ctrl-C meanwhile is ignored)
and raises :class:`~closedchain.errors.Interrupted` with every row finished before it.
Each worker dies with this process (``PR_SET_PDEATHSIG``: killed alone, by SIGTERM or
SIGKILL, it leaves no worker holding its output's lock). A worker that dies (the OOM
killer) is a one-line :class:`~closedchain.errors.WorkerError`.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections import deque
from multiprocessing.connection import Connection, Pipe, wait
from typing import Callable, Sequence, cast

from .._children import hold_sigint, ignore_sigint
from ..errors import Interrupted, WorkerError, is_interrupt
from ._sweep_threads import _POLL_S, _pieces, run_threads
from .sweep_engine import run_chunk

__all__ = ["fork_safe", "run_processes", "scheduler_used"]

#: s: the most a Ctrl-C waits for the pieces being run to finish (each takes tens of ms)
#: before the workers are killed.
STOP_WAIT = 1.0


def fork_safe() -> bool:
    """Whether this process may fork its sweep workers: on Linux, with no Python thread but
    this one (the native threads of BLAS libraries are fork-aware).

    Returns
    -------
    bool
    """
    return (
        sys.platform.startswith("linux")
        and "fork" in multiprocessing.get_all_start_methods()
        and threading.active_count() == 1
    )


def scheduler_used(scheduler: str | None) -> str | None:
    """The scheduler a sweep asked for ``scheduler`` runs on: "threads" for "processes"
    where :func:`fork_safe` is false, the name itself otherwise.

    Parameters
    ----------
    scheduler : str or None
        :func:`.sweep.run_sweep`'s.

    Returns
    -------
    str or None
    """
    return "threads" if scheduler == "processes" and not fork_safe() else scheduler


def _travelling(error: BaseException, piece: range) -> BaseException:
    """``error`` where it pickles back as itself; otherwise (an attribute that does not
    pickle, an ``__init__`` its arguments cannot rebuild) a :class:`WorkerError` naming it,
    made here and never raised, so with no context (a pickler that sends the context too,
    tblib's, which distributed installs, would fail on it)."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001 - any failure to travel: sent as its text
        return WorkerError(f"runs {piece.start}-{piece.stop - 1}: {type(error).__name__}: {error}")


def _serve(job: tuple, connection: Connection) -> None:
    """A worker's loop: run each piece received, send back ("rows", rows) or ("error",
    error); None (or the pipe's end) ends it."""
    scenario, spec, seed = job
    while True:
        try:
            piece = connection.recv()
        except EOFError:
            return
        if piece is None:
            return
        try:
            outcome: tuple = ("rows", run_chunk(scenario, spec, seed, piece))
        except Exception as error:  # noqa: BLE001 - sent back, raised by the parent
            outcome = ("error", _travelling(error, piece))
        connection.send(outcome)


def _fork_worker(job: tuple, others: list[Connection]) -> tuple[int, Connection]:
    """(pid, this process's end of its pipe) of a new worker running :func:`_serve`; it
    ignores SIGINT, dies with this process and leaves with os._exit (no exit handler of
    this process runs there)."""
    parent = os.getpid()
    ours, theirs = Pipe()
    pid = os.fork()
    if pid == 0:  # the worker
        code = 1
        try:
            ignore_sigint(parent)
            ours.close()
            for other in others:  # the other workers' pipes are this process's business
                other.close()
            _serve(job, theirs)
            code = 0
        finally:
            os._exit(code)
    theirs.close()
    return pid, ours


def _died(pid: int) -> WorkerError:
    """The error of a worker whose pipe ended: how it ended (reaped here)."""
    try:
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        how = (
            f"killed by signal {-code} ({signal.Signals(-code).name})" if code < 0 else f"exit status {code}"
        )
    except (ChildProcessError, ValueError):
        how = "reaped elsewhere"
    return WorkerError(f"a sweep worker process died ({how}; out of memory, or another process's kill?)")


def run_processes(
    scenario,
    spec,
    seed: int,
    parts: Sequence[range],
    n: int,
    workers: int | None,
    progress: Callable[[int, int], None] | None,
    warm_state: Callable[[], object],
) -> list[dict]:
    """Rows of the runs of ``parts`` (unsorted) from ``workers`` forked processes (default
    one per core), forked after ``warm_state()`` compiled or loaded the rollouts here; in
    threads (:func:`~._sweep_threads.run_threads`) where :func:`fork_safe` is false.
    ``progress(done, n)`` in runs, from this thread. A worker that dies raises
    :class:`~closedchain.errors.WorkerError`; each worker dies with this process."""
    if not fork_safe():
        return run_threads(scenario, spec, seed, parts, n, workers, progress, warm_state)
    count = workers or os.cpu_count() or 1
    rows: list[dict] = []
    pids: dict[Connection, int] = {}  # every worker's pipe
    busy: set[Connection] = set()  # those running a piece
    pieces = deque(_pieces(parts))

    def collect(connection: Connection) -> None:
        """One worker's answer: its rows kept, its error raised, its death named."""
        try:
            kind, value = connection.recv()
        except (EOFError, OSError):
            busy.discard(connection)
            pid = pids.pop(connection)
            connection.close()
            raise _died(pid) from None
        busy.discard(connection)
        if kind == "error":
            raise value
        rows.extend(value)

    def hand(connection: Connection) -> None:
        """The next piece to a worker (where one is left); its death named."""
        if not pieces:
            return
        try:
            connection.send(pieces.popleft())
        except OSError:  # BrokenPipeError: it died since its last answer
            pid = pids.pop(connection)
            connection.close()
            raise _died(pid) from None
        busy.add(connection)

    try:
        warm_state()
        job = (scenario, spec, seed)
        for _ in range(min(count, len(pieces))):
            pid, connection = _fork_worker(job, list(pids))
            pids[connection] = pid
        if progress is not None:
            progress(0, n)
        for connection in list(pids):
            hand(connection)
        while busy:
            ready = _ready(busy, _POLL_S)
            for connection in ready:
                collect(connection)
                hand(connection)
            if ready and progress is not None:
                progress(len(rows), n)
    except BaseException as error:
        with hold_sigint():
            deadline = time.monotonic() + STOP_WAIT
            while busy and time.monotonic() < deadline:  # the pieces being run finish
                for connection in _ready(busy, max(0.0, deadline - time.monotonic())):
                    try:
                        collect(connection)
                    except Exception:  # noqa: BLE001 - the first error is the one raised
                        pass
            _stop(pids, kill=True)
        if isinstance(error, (KeyboardInterrupt, SystemError, RuntimeError)) and is_interrupt(error):
            raise Interrupted(sorted(rows, key=lambda row: row["run"]), n) from None
        raise
    _stop(pids, kill=False)
    return rows


def _ready(busy: set[Connection], timeout: float) -> list[Connection]:
    """The pipes of ``busy`` with an answer (or an end) within ``timeout`` s."""
    return cast(list[Connection], wait(list(busy), timeout=timeout))


def _stop(pids: dict[Connection, int], *, kill: bool) -> None:
    """End every worker (told to finish, or killed) and reap it; close the pipes."""
    for connection, pid in pids.items():
        try:
            if kill:
                os.kill(pid, signal.SIGKILL)
            else:
                connection.send(None)
        except (ProcessLookupError, OSError):
            pass
        connection.close()
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:  # reaped already (a library's child watcher)
            pass
    pids.clear()
