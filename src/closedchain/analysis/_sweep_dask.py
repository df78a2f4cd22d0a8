"""The sweep's Dask side (:func:`.sweep.run_sweep` with a scheduler): a local cluster or an
existing scheduler, the workers given the compiled rollouts and tables, Ctrl-C stopping a
local cluster's workers at once."""

from __future__ import annotations

from typing import Callable

from ..errors import ConfigError, Interrupted, is_interrupt
from .sweep_engine import install, run_chunk

__all__ = ["LOCAL_CLUSTER_CONFIG", "run_dask"]


#: Dask settings of the local cluster the sweep starts (measured, bench_sweep.py): the
#: statistical profiler samples the worker threads every 10 ms and cost ~40 % of the
#: throughput; the event-loop tick and the system and memory monitors at their default
#: 20 ms / 500 ms / 100 ms intervals cost another ~5 %. The memory limit still applies.
#: The workers are spawned (Dask's default), not forked: a fork of this process, which runs
#: threads by then (Dask's event loop, BLAS, the progress bar), deadlocked a worker on a lock
#: it inherited (a futex, seen once in a CI run of tests/test_sweep_end_to_end.py); spawned,
#: each imports the package and installs the warmed state (:func:`.sweep_engine.install`),
#: ~1-3 s of CPU per worker (the gains come from the disk cache, not python-control).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.multiprocessing-method": "spawn",
}


def _stop_local_workers() -> None:
    """SIGTERM the local cluster's processes (this process's children, whatever state the
    cluster's start reached), SIGKILL what is left after 0.5 s: a Ctrl-C must not wait for
    their chunks (the issue's bound is 2 s). multiprocessing's resource tracker is left to
    leave with this process."""
    import psutil

    processes = []
    for child in psutil.Process().children(recursive=True):
        try:
            if "resource_tracker" in " ".join(child.cmdline()):
                continue
            child.terminate()
            processes.append(child)
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(processes, timeout=0.5)
    for process in alive:
        try:
            process.kill()
        except psutil.Error:
            pass


def run_dask(
    scenario, spec, seed, parts, n, scheduler, workers, progress, warm_state: Callable[[], dict]
) -> list[dict]:
    """The chunks on Dask; Ctrl-C stops a local cluster's workers at once and raises
    :class:`~closedchain.errors.Interrupted` with the rows finished before it.
    ``warm_state()``: the state the workers install (:func:`.sweep.warm_sweep`), made once
    in this process."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "--scheduler: Dask is not installed (pip install 'dask[distributed]'); use --scheduler none"
        ) from None
    import logging
    import os

    import dask
    from distributed.deploy.spec import SpecCluster

    cluster = client = None
    rows: list[dict] = []
    interrupted = False
    existing = set(SpecCluster._instances)  # a Ctrl-C can come while ours is starting

    def beat():
        """progress(0 or done, n) between the set-up steps too: the caller's callback is
        where a Ctrl-C that CasADi swallowed (while it built a graph) is raised again."""
        if progress is not None:
            progress(len(rows), n)

    try:
        if scheduler == "local":
            count = workers or os.cpu_count() or 1
            state = warm_state()  # compiled and tabulated here, once
            beat()
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                cluster = LocalCluster(
                    n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None
                )
            # the in-process scheduler's GC-pause logger is a gc callback: a Ctrl-C landing
            # in it would print an "Exception ignored" traceback
            from distributed.gc import disable_gc_diagnosis

            disable_gc_diagnosis(force=True)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as error:
                raise ConfigError(f"--scheduler {scheduler!r}: cannot connect ({error})") from None
            beat()
            state = warm_state()  # compiled and tabulated here, once
        beat()
        client.run(install, scenario, state)  # every worker loads them, up front
        beat()
        scattered = client.scatter([scenario, spec], broadcast=True)
        futures = [
            client.submit(run_chunk, scattered[0], scattered[1], seed, list(part), pure=False)
            for part in parts
        ]
        for future in as_completed(futures):
            rows.extend(future.result())
            if progress is not None:
                progress(len(rows), n)
    except (KeyboardInterrupt, SystemError, RuntimeError) as error:
        if not is_interrupt(error):
            raise
        interrupted = True
        if scheduler == "local":
            for started in set(SpecCluster._instances) - existing:
                for nanny in getattr(started, "workers", {}).values():
                    nanny.auto_restart = False  # a killed worker is not restarted
            # the shutdown of killed workers is logged as errors with tracebacks: not ours;
            # a Ctrl-C while the cluster starts leaves the nannies' start tasks failed,
            # which asyncio's logger reports at exit ("Task exception was never retrieved")
            for name in [*logging.root.manager.loggerDict, "asyncio"]:
                if name.startswith(("distributed", "tornado", "asyncio")):
                    logging.getLogger(name).disabled = True
            _stop_local_workers()
        raise Interrupted(sorted(rows, key=lambda row: row["run"]), n) from None
    finally:
        if interrupted:
            _abandon([client, *(set(SpecCluster._instances) - existing)])
        else:
            for closable in (client, cluster):
                if closable is not None:
                    closable.close()
    return rows


def _abandon(closables) -> None:
    """After a Ctrl-C: close the client and the cluster(s) this sweep started without
    waiting on workers that are gone (errors of that shutdown are not the user's), and
    take them off distributed's exit-time list (it would close them again, waiting 10 s,
    with a traceback)."""
    from distributed.deploy.spec import SpecCluster

    for closable in closables:
        if closable is None:
            continue
        try:
            closable.close(timeout=1)
        except Exception:  # noqa: BLE001 - its workers were killed
            pass
        SpecCluster._instances.discard(closable)
