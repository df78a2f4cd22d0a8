"""Benchmark: the Monte Carlo sweep of ``sweep_line.toml`` (1 s of the paper's line per rollout).

Run ``python benchmarks/bench_sweep.py [--n 10000] [--workers 2] [--out FILE]``.
Measures, in this one run on this machine:

* ``in_process``: ``run_sweep(..., scheduler="none")`` of ``--n-serial`` rollouts
  (rollouts warm: compiled/loaded before the clock starts), time per rollout;
* ``local_cluster``: ``run_sweep(..., scheduler="local", workers=W)`` of ``--n``
  rollouts, wall time from the call to the sorted rows, cluster start-up,
  compilation/loading on the workers and shut-down included (the target of
  the issue: 10 000 rollouts <= 8 s on 2 cores);
* the same, split: cluster start + warm-up vs the rollouts alone.

The sampled parameters are those of the shipped file (mass U(5, 15) kg, start
N((0.05, 0.05), 0.01) m, set-point U, period 1 or 2 ms, sensor noise). Prints
a table and writes JSON (default ``benchmarks/sweep_results.json``). Other
processes on the machine inflate the numbers; ``load_average`` is recorded.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from importlib import resources
from pathlib import Path

from closedchain.analysis import sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000, help="rollouts on the cluster")
    parser.add_argument("--n-serial", type=int, default=1000, help="rollouts in process")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("sweep_results.json"))
    args = parser.parse_args()
    scenario, spec = sweep.load_sweep(resources.files("closedchain") / "scenarios" /
                                      "sweep_line.toml")
    sweep._warm(scenario, spec)   # compile (or load from the disk cache) before timing
    start = time.perf_counter()
    sweep.run_sweep(scenario, spec, args.n_serial, scheduler="none")
    serial = time.perf_counter() - start

    from distributed import Client, LocalCluster, as_completed
    import dask
    start = time.perf_counter()
    rows = sweep.run_sweep(scenario, spec, args.n, scheduler="local", workers=args.workers)
    total = time.perf_counter() - start
    assert len(rows) == args.n

    start = time.perf_counter()           # the same again, start-up timed apart
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1,
                               dashboard_address=None)
    client = Client(cluster)
    client.run(sweep._warm, scenario, spec)
    startup = time.perf_counter() - start
    start = time.perf_counter()
    futures = [client.submit(sweep.run_chunk, scenario, spec, 0, list(part), pure=False)
               for part in sweep.chunks(args.n)]
    for future in as_completed(futures):
        future.result()
    rollouts = time.perf_counter() - start
    client.close()
    cluster.close()

    results = {
        "n": args.n, "workers": args.workers, "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "in_process_s_per_rollout": serial / args.n_serial,
        "local_cluster_total_s": total,
        "local_cluster_startup_and_warm_s": startup,
        "local_cluster_rollouts_only_s": rollouts,
        "target_s": 8.0,
    }
    for key, value in results.items():
        print(f"{key:36s} {value}")
    args.out.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
