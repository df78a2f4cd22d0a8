"""Running many independent scenarios, one process per core."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable

from .scenario import Scenario, ScenarioRun, run_scenario

__all__ = ["run_many", "run_many_calls"]


def _call(job):
    function, argument = job
    return function(argument)


def _scenario_job(job: tuple[Scenario, dict]) -> ScenarioRun:
    scenario, options = job
    return run_scenario(scenario, **options)


def run_many(jobs: dict[str, tuple[Scenario, dict]], *, workers: int | None = None,
             progress: Callable[[str, int, int], None] | None = None) -> dict[str, ScenarioRun]:
    """Run scenario ``jobs`` (name -> (scenario, run_scenario options)); see :func:`run_many_calls`."""
    return run_many_calls({name: (_scenario_job, job) for name, job in jobs.items()},
                          workers=workers, progress=progress)


def run_many_calls(jobs: dict[str, tuple[Callable, object]], *, workers: int | None = None,
                   progress: Callable[[str, int, int], None] | None = None) -> dict:
    """Evaluate ``jobs`` (name -> (module-level function, argument)); results in the jobs' order.

    workers: processes (default one per CPU core; 1 runs in this process). Runs are
    independent and deterministic, so the results do not depend on it.
    progress: ``progress(name, done, total)`` after each run (and once at the start).
    """
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers = {workers}: expected at least 1")
    runs: dict[str, ScenarioRun] = {}
    if progress is not None:
        progress("starting", 0, len(jobs))
    if workers == 1:
        for name, job in jobs.items():
            runs[name] = _call(job)
            if progress is not None:
                progress(name, len(runs), len(jobs))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_call, job): name for name, job in jobs.items()}
            for future in as_completed(futures):
                runs[futures[future]] = future.result()
                if progress is not None:
                    progress(futures[future], len(runs), len(jobs))
    return {name: runs[name] for name in jobs}
