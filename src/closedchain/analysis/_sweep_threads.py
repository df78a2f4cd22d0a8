"""The sweep on one machine in threads (:func:`.sweep.run_sweep` with ``scheduler="threads"``).

A row's work is the compiled summary rollout (generated C whose CPython entry releases the
GIL for the whole loop: :mod:`closedchain.control.compiled._wrapper`) and ~0.3 ms of numpy
around it (the draws, the start, the row), so threads of this one process run the rollouts
in parallel. Against Dask's local cluster of processes they start nothing: no worker
imports the package again, nothing is pickled, the compiled libraries and tables are this
process's own. Dask stays the way beyond one machine (``scheduler = ADDRESS``).

Ctrl-C: the main thread waits on the chunks with a timeout (so the signal is seen at
once), then tells the threads to stop after the row each is on (a few ms) and raises
:class:`~closedchain.errors.Interrupted` with the rows finished before it.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Callable, Sequence

from ..errors import Interrupted, is_interrupt
from .sweep_engine import run_chunk

__all__ = ["run_serial", "run_threads"]


def run_serial(
    scenario,
    spec,
    seed: int,
    parts: Sequence[range],
    n: int,
    progress: Callable[[int, int], None] | None,
    warm_state: Callable[[], object],
) -> list[dict]:
    """Rows of the runs of ``parts`` in this thread, after ``warm_state()``;
    ``progress(done, n)`` after each part; Ctrl-C raises
    :class:`~closedchain.errors.Interrupted` with the rows finished before it."""
    rows: list[dict] = []
    try:
        warm_state()
        if progress is not None:
            progress(0, n)
        for part in parts:
            rows.extend(run_chunk(scenario, spec, seed, part))
            if progress is not None:
                progress(len(rows), n)
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        if not is_interrupt(error):
            raise
        raise Interrupted(sorted(rows, key=lambda row: row["run"]), n) from None
    return rows


#: Seconds the main thread waits on the chunks between looks (progress, Ctrl-C).
_POLL_S = 0.1


def run_threads(
    scenario,
    spec,
    seed: int,
    parts: Sequence[range],
    n: int,
    workers: int | None,
    progress: Callable[[int, int], None] | None,
    warm_state: Callable[[], object],
) -> list[dict]:
    """Rows of the runs of ``parts`` (unsorted) from ``workers`` threads (default one per
    core), after ``warm_state()`` compiled or loaded the rollouts in this thread (the
    threads then only read them). ``progress(done, n)`` in runs, from this thread."""
    count = workers or os.cpu_count() or 1
    stop = threading.Event()
    rows: list[dict] = []
    collected: set[Future] = set()
    futures: list[Future] = []
    pool = ThreadPoolExecutor(max_workers=count, thread_name_prefix="closedchain-sweep")
    try:
        warm_state()
        if progress is not None:
            progress(0, n)
        futures = [pool.submit(run_chunk, scenario, spec, seed, piece, stop=stop) for piece in _pieces(parts)]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            for future in done:
                finished = future.result()
                rows.extend(finished)  # then marked: a Ctrl-C between the two keeps the rows
                collected.add(future)
            if done and progress is not None:
                progress(len(rows), n)
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        if not is_interrupt(error):
            raise
        # the rows the running pieces finished before they saw ``stop`` are kept too
        for future in futures:
            if future not in collected and future.done() and not future.cancelled():
                if future.exception() is None:
                    rows.extend(future.result())
        raise Interrupted(sorted(rows, key=lambda row: row["run"]), n) from None
    except BaseException:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return rows


#: Most runs a thread takes at once: the progress moves every ~50 ms of a thread's work
#: (the sweep's chunks, 250 runs, are sized for a Dask task's overhead, not a thread's).
PIECE = 50


def _pieces(parts: Sequence[range]) -> list[range]:
    """``parts`` cut into consecutive ranges of at most :data:`PIECE` runs."""
    return [
        range(start, min(start + PIECE, part.stop))
        for part in parts
        for start in range(part.start, part.stop, PIECE)
    ]
