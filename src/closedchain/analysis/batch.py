"""Running many independent scenarios, one process per core.

Ctrl-C (SIGINT) stops the batch at once: the worker processes ignore SIGINT (a
terminal sends it to the whole process group) and are terminated by this process,
which raises :class:`~closedchain.errors.Interrupted` carrying the runs finished
before it.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Mapping

from .._children import ignore_sigint
from ..errors import Interrupted, is_interrupt
from .scenario import Scenario, ScenarioRun, run_scenario

__all__ = ["run_many", "run_many_calls", "stop_workers"]

#: Seconds a terminated worker gets to exit before it is killed.
STOP_GRACE = 0.5


def _call(job):
    function, argument = job
    return function(argument)


def _scenario_job(job: tuple[Scenario, dict]) -> ScenarioRun:
    scenario, options = job
    return run_scenario(scenario, **options)


def run_many(
    jobs: dict[str, tuple[Scenario, dict]],
    *,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, ScenarioRun]:
    """Run scenario ``jobs`` (name -> (scenario, run_scenario options)); see :func:`run_many_calls`.

    Parameters
    ----------
    jobs : dict of str to (Scenario, dict)
        Name -> (scenario, keyword options of :func:`~.scenario.run_scenario`).
    workers : int, optional
        Processes (default one per CPU core).
    progress : callable, optional
        ``progress(name, done, total)``.

    Returns
    -------
    dict of str to ScenarioRun
        In the jobs' order.

    Raises
    ------
    Interrupted
        Ctrl-C (``finished``: the runs so far).
    """
    return run_many_calls(
        {name: (_scenario_job, job) for name, job in jobs.items()}, workers=workers, progress=progress
    )


def stop_workers(processes) -> None:
    """Terminate ``processes`` (multiprocessing.Process objects), kill what is left after
    :data:`STOP_GRACE` s, and reap them.

    Parameters
    ----------
    processes : iterable of multiprocessing.Process
        The workers (those no longer alive are left alone).
    """
    processes = [p for p in processes if p.is_alive()]
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(STOP_GRACE)
        if process.is_alive():
            process.kill()
            process.join(STOP_GRACE)


def run_many_calls(
    jobs: Mapping[str, tuple[Callable[..., Any], object]],
    *,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """Evaluate ``jobs`` (name -> (module-level function, argument)); results in the jobs' order.

    workers: processes (default one per CPU core; 1 runs in this process). Runs are
    independent and deterministic, so the results do not depend on it.
    progress: ``progress(name, done, total)`` after each run (and once at the start).
    Ctrl-C raises :class:`~closedchain.errors.Interrupted` (``finished``: the results so
    far, by name) once the workers are stopped.

    Parameters
    ----------
    jobs : mapping of str to (callable, object)
        Name -> (a module-level function, so that it pickles; its one argument).
    workers : int, optional
        Processes (>= 1).
    progress : callable, optional
        ``progress(name, done, total)``.

    Returns
    -------
    dict
        Name -> the function's result, in the jobs' order.

    Raises
    ------
    ValueError
        ``workers`` < 1.
    Interrupted
        Ctrl-C, once the workers are stopped.
    """
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers = {workers}: expected at least 1")
    runs: dict[str, ScenarioRun] = {}
    if progress is not None:
        progress("starting", 0, len(jobs))
    if workers == 1:
        try:
            for name, job in jobs.items():
                runs[name] = _call(job)
                if progress is not None:
                    progress(name, len(runs), len(jobs))
        except (KeyboardInterrupt, SystemError, RuntimeError) as error:
            if not is_interrupt(error):
                raise
            raise Interrupted(runs, len(jobs)) from None
    else:
        # the workers ignore SIGINT and die with this process (killed alone, it leaves none)
        pool = ProcessPoolExecutor(max_workers=workers, initializer=ignore_sigint, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(_call, job): name for name, job in jobs.items()}
            for future in as_completed(futures):
                runs[futures[future]] = future.result()
                if progress is not None:
                    progress(futures[future], len(runs), len(jobs))
        except KeyboardInterrupt:
            processes = list((getattr(pool, "_processes", None) or {}).values())
            # shutdown(wait=False) forgets its manager thread, so the finally's shutdown
            # cannot join it; left running, it closes its wake-up pipe while the
            # interpreter's exit hook writes to it ("Exception ignored ... Bad file
            # descriptor" after the one-line message, 1 run in ~30). Join it here, once
            # the workers are gone and it has seen the pool break.
            manager = getattr(pool, "_executor_manager_thread", None)
            pool.shutdown(wait=False, cancel_futures=True)
            stop_workers(processes)
            if manager is not None:
                manager.join(STOP_GRACE)
            raise Interrupted(runs, len(jobs)) from None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return {name: runs[name] for name in jobs}
