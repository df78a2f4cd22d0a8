"""Benchmark: the Monte Carlo sweep of ``sweep_line.toml`` (1 s of the paper's line per rollout).

Run ``python benchmarks/bench_sweep.py [--n 10000] [--workers 2] [--repeat 3] [--out FILE]``.
Measures, side by side in this one run on this machine (medians of ``--repeat``, wall
time; ``common.py``'s machine information and the load average are recorded):

* ``in_process``: rollouts in this process (``run_chunk``: no up-front path check),
  warm (compiled or loaded before the clock starts), time per rollout, for the
  summary rollout the sweep uses and, as the baseline, the full-output rollout with the
  metrics in numpy (``run_one(..., full_outputs=True)``);
* ``local_cluster``: ``run_sweep(..., scheduler="local", workers=W)`` of ``--n``
  rollouts, wall time from the call to the sorted rows: the path check, the compiled
  rollout and the reference tables made in this process, cluster start-up, their
  loading on the workers and shut-down included (the target of the issue: 10 000
  rollouts <= 8 s on 2 cores);
* the same, split once: cluster start + warm-up vs the rollouts alone;
* ``cli``: ``closedchain sweep sweep_line.toml --n N --out DIR --quiet`` as a new
  process, end to end (Python start, imports, the sweep, sweep.csv, summary.json,
  the figures and the report): its wall time, and its CPU time with its children's
  (the workers: steadier than wall time on a shared machine), with the default
  ``--scheduler processes`` and, as the baselines, ``--scheduler threads`` (the default
  before it) and ``--scheduler local`` (the Dask cluster of worker processes, the default
  before that), alternating.

``--only cli`` (a comma list of ``in_process``, ``local_cluster``, ``split``, ``cli``)
runs only those entries (the others are left out of the JSON).

The sampled parameters are those of the shipped file (mass U(5, 15) kg, start
N((0.05, 0.05), 0.01) m, set-point U, period 1 or 2 ms, sensor noise). Prints
a table and writes JSON (default ``benchmarks/sweep_results.json``). Other
processes on the machine inflate the numbers; ``load_average`` is recorded.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine_info, write_json  # noqa: E402

from closedchain.analysis import sweep  # noqa: E402
from closedchain.analysis.sweep_engine import install, run_one  # noqa: E402

SWEEP_FILE = resources.files("closedchain") / "scenarios" / "sweep_line.toml"


def _median_time(function, repeat: int) -> float:
    """Median wall time (s) of ``repeat`` calls (the cluster's workers are other processes,
    so wall time is what a sweep costs; the load average is recorded beside it)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _split(scenario, spec, n: int, workers: int) -> tuple[float, float]:
    """(start-up + warm-up, rollouts) of one local-cluster sweep, timed apart."""
    import dask
    from distributed import Client, LocalCluster, as_completed

    start = time.perf_counter()
    with dask.config.set(sweep.LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None)
    client = Client(cluster)
    client.run(install, scenario, sweep.warm_sweep(scenario, spec))
    startup = time.perf_counter() - start
    start = time.perf_counter()
    scattered = client.scatter([scenario, spec], broadcast=True)
    futures = [
        client.submit(sweep.run_chunk, scattered[0], scattered[1], 0, list(part), pure=False)
        for part in sweep.chunks(n)
    ]
    for future in as_completed(futures):
        future.result()
    rollouts = time.perf_counter() - start
    client.close()
    cluster.close()
    return startup, rollouts


ENTRIES = ("in_process", "local_cluster", "split", "cli")


def _children_cpu() -> float:
    """User + system CPU time (s) of this process's finished children and theirs."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _cli(n: int, workers: int, repeat: int, schedulers: tuple[str, ...]) -> dict[str, tuple]:
    """Per scheduler: (median wall time, median CPU time with the workers', the wall times)
    of the command as a new process, s; the schedulers alternate within each repeat (so a
    change of the machine's load hits them alike)."""
    command = [
        sys.executable,
        "-m",
        "closedchain",
        "sweep",
        str(SWEEP_FILE),
        "--n",
        str(n),
        "--workers",
        str(workers),
        "--quiet",
    ]
    walls: dict[str, list[float]] = {name: [] for name in schedulers}
    cpus: dict[str, list[float]] = {name: [] for name in schedulers}
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(repeat):
            for name in schedulers:
                start, start_cpu = time.perf_counter(), _children_cpu()
                subprocess.run(
                    command + ["--scheduler", name, "--out", str(Path(scratch) / "out"), "--force"],
                    check=True,
                    capture_output=True,
                )
                walls[name].append(time.perf_counter() - start)
                cpus[name].append(_children_cpu() - start_cpu)
    return {
        name: (statistics.median(walls[name]), statistics.median(cpus[name]), walls[name])
        for name in schedulers
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="rollouts on the cluster")
    parser.add_argument("--n-serial", type=int, default=1000, help="rollouts in process")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--repeat", type=int, default=3, help="runs per median")
    parser.add_argument(
        "--only", default=",".join(ENTRIES), help=f"comma list of the entries to run: {', '.join(ENTRIES)}"
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("sweep_results.json"))
    args = parser.parse_args()
    only = [entry.strip() for entry in args.only.split(",") if entry.strip()]
    if not only or any(entry not in ENTRIES for entry in only):
        parser.error(f"--only {args.only!r}: expected a comma list of {', '.join(ENTRIES)}")
    results: dict = {
        "n": args.n,
        "workers": args.workers,
        "cpu_count": os.cpu_count(),
        "repeat": args.repeat,
        "load_average": os.getloadavg(),
        "machine": machine_info(),
    }
    if set(only) - {"cli"}:
        scenario, spec = sweep.load_sweep(SWEEP_FILE)
        sweep.warm_sweep(scenario, spec)  # compile (or load from the disk cache) before timing
        run_one(scenario, spec, 0, 0, full_outputs=True)  # and the full rollouts
        run_one(scenario, spec, 0, 1, full_outputs=True)
        summary = _median_time(lambda: sweep.run_chunk(scenario, spec, 0, range(args.n_serial)), args.repeat)
        results["in_process_summary_rollout_ms"] = 1e3 * summary / args.n_serial
    if "in_process" in only:
        full = _median_time(
            lambda: [run_one(scenario, spec, 0, i, full_outputs=True) for i in range(args.n_serial)],
            args.repeat,
        )
        results["in_process_full_rollout_ms (baseline)"] = 1e3 * full / args.n_serial
        results["summary_speedup_over_full"] = full / summary
    if "local_cluster" in only:
        rows = []
        results["local_cluster_total_s"] = _median_time(
            lambda: rows.append(
                sweep.run_sweep(scenario, spec, args.n, scheduler="local", workers=args.workers)
            ),
            args.repeat,
        )
        assert all(len(r) == args.n for r in rows)
    if "split" in only:
        startup, rollouts = _split(scenario, spec, args.n, args.workers)
        results["local_cluster_startup_and_warm_s"] = startup
        results["local_cluster_rollouts_only_s"] = rollouts
        results["parallel_efficiency"] = (summary / args.n_serial * args.n) / (args.workers * rollouts)
    if "cli" in only:
        # the default (forked processes) against the threads it replaced as the default
        # and the local Dask cluster before them
        timed = _cli(args.n, args.workers, args.repeat, ("processes", "threads", "local"))
        wall, cpu, walls = timed["processes"]
        results["cli_end_to_end_s"] = wall
        results["cli_cpu_s (with the workers')"] = cpu
        results["cli_end_to_end_each_s"] = walls
        for name, label in (("threads", "threads"), ("local", "local_cluster")):
            wall, cpu, walls = timed[name]
            results[f"cli_{label}_end_to_end_s (baseline)"] = wall
            results[f"cli_{label}_cpu_s (baseline)"] = cpu
            results[f"cli_{label}_end_to_end_each_s"] = walls
            results[f"cli_speedup_over_{label}"] = wall / timed["processes"][0]
    results["load_average_after"] = os.getloadavg()
    results["target_s"] = 8.0
    results["before_this_port"] = {
        "run_sweep_s": 6.4,
        "cli_end_to_end_s": 9.0,
        "in_process_summary_rollout_ms": 0.91,
    }
    for key, value in results.items():
        if key == "machine":
            continue
        print(f"{key:40s} {value:.4g}" if isinstance(value, float) else f"{key:40s} {value}")
    write_json(args.out, results)


if __name__ == "__main__":
    main()
