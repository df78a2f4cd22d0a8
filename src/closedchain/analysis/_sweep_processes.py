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

Ctrl-C: the workers ignore SIGINT (a terminal sends it to the whole process group); this
process stops handing out runs, lets the pieces being run finish (tens of ms) and raises
:class:`~closedchain.errors.Interrupted` with every row finished before it.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Callable, Sequence

from ..errors import Interrupted, is_interrupt
from ._sweep_threads import _POLL_S, _pieces, run_threads
from .batch import _ignore_sigint
from .sweep_engine import run_chunk

__all__ = ["fork_safe", "run_processes", "scheduler_used"]

#: (scenario, spec, seed) of the sweep being run: set before the workers are forked, so
#: that they inherit it (a task then carries only its run indices).
_JOB: tuple | None = None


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


def _run_piece(piece: range) -> list[dict]:
    """A worker's task: the rows of the runs ``piece`` of the inherited :data:`_JOB`."""
    assert _JOB is not None, "a sweep worker was started without its job"
    scenario, spec, seed = _JOB
    return run_chunk(scenario, spec, seed, piece)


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
    ``progress(done, n)`` in runs, from this thread."""
    global _JOB
    if not fork_safe():
        return run_threads(scenario, spec, seed, parts, n, workers, progress, warm_state)
    count = workers or os.cpu_count() or 1
    warm_state()
    rows: list[dict] = []
    collected: set[Future] = set()
    futures: list[Future] = []
    _JOB = (scenario, spec, seed)
    pool = ProcessPoolExecutor(
        max_workers=count, mp_context=multiprocessing.get_context("fork"), initializer=_ignore_sigint
    )
    try:
        if progress is not None:
            progress(0, n)
        futures = [pool.submit(_run_piece, piece) for piece in _pieces(parts)]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                rows.extend(future.result())  # then marked: a Ctrl-C between the two keeps them
                collected.add(future)
            if done and progress is not None:
                progress(len(rows), n)
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        pool.shutdown(wait=True, cancel_futures=True)  # the pieces being run finish
        if not is_interrupt(error):
            raise
        for future in futures:
            if future not in collected and future.done() and not future.cancelled():
                if future.exception() is None:
                    rows.extend(future.result())
        raise Interrupted(sorted(rows, key=lambda row: row["run"]), n) from None
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        _JOB = None
    pool.shutdown(wait=True)
    return rows
