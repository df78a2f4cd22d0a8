"""Per-sample cost of the comparison's baselines: ``simulate`` (Python) against the compiled
torque loop (issue 12, "compare is slow").

    .venv/bin/python benchmarks/bench_compare_baselines.py [--duration 0.5] [--repeats 3]
                                                           [--out FILE]

Each baseline of ``closedchain compare`` on its circle (nominal: the reduced plant, 1 ms,
4 RK4 substeps), for ``--duration`` s: ``simulate`` per control sample (the QPs too, which
stay in Python), and for the laws with a graph
(:func:`closedchain.simulation.compiled_torque.compiles_torque_law`) the compiled loop's
whole ``simulate`` (the SimulationResult and its failure checks) and its bare rollout per
sample, and the first build of the loop in a fresh cache folder (graph, C code, compile)
and in a second process (loaded by the model cache). Times are thread CPU time (see
``common.py``; wall time in the JSON) except the builds (wall).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from common import finish, format_time, machine_info, print_table, time_call  # noqa: E402

from closedchain import simulate  # noqa: E402
from closedchain.analysis.comparison.study import build_controller, paths  # noqa: E402
from closedchain.simulation.compiled_torque import (  # noqa: E402
    CompiledTorqueLoop,
    compiles_torque_law,
)
from closedchain.simulation.plants import make_plant  # noqa: E402

BASELINES = (
    "minimum_norm",
    "algebraic_force",
    "leader_follower",
    "optimal_load",
    "optimal_load_minimax",
    "lqr",
)

_BUILD = r"""
import sys, time
from closedchain.analysis.comparison.study import build_controller, paths
from closedchain.simulation.compiled_torque import CompiledTorqueLoop
from closedchain.simulation.plants import make_plant
scenario = paths()["circle"]
plant = make_plant("reduced", scenario.mechanism, torque_limit=scenario.torque_limit)
controller = build_controller(sys.argv[1], scenario)
start = time.perf_counter()
CompiledTorqueLoop(plant, controller)
print(time.perf_counter() - start)
"""


def _build_seconds(name: str, cache: Path) -> float:
    env = {**os.environ, "CLOSEDCHAIN_CACHE_DIR": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", _BUILD, name], capture_output=True, text=True, check=True, env=env
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    info = machine_info()
    scenario = paths()["circle"]
    plant = make_plant("reduced", scenario.mechanism, torque_limit=scenario.torque_limit)
    run = dict(
        initial_position=scenario.initial_position,
        duration=args.duration,
        initial_torques=scenario.initial_torques,
        self_motion=scenario.initial_self_motion,
        limits=scenario.limits,
    )
    samples = int(round(args.duration / 1e-3)) + 1
    results, rows = {}, []
    for name in BASELINES:
        controller = build_controller(name, scenario)
        python = time_call(lambda: simulate(plant, controller, **run), args.repeats)
        entry = {"python": python}
        row = [name, format_time(python.cpu / samples)]
        if compiles_torque_law(controller):
            with tempfile.TemporaryDirectory() as scratch:
                entry["build_cold_s"] = _build_seconds(name, Path(scratch))
                entry["build_cached_s"] = _build_seconds(name, Path(scratch))
            loop = CompiledTorqueLoop(plant, controller)
            compiled = time_call(lambda: loop.simulate(**run), 5 * args.repeats)
            x0 = loop.initial_state(scenario.initial_position)
            references = loop.table(samples)[0]
            p = loop.parameters(samples)
            rollout = time_call(lambda: loop.rollout(x0, references, p), 5 * args.repeats)
            entry.update(compiled=compiled, rollout=rollout)
            row += [
                format_time(compiled.cpu / samples),
                format_time(rollout.cpu / samples),
                f"{python.cpu / compiled.cpu:.0f}x",
                f"{entry['build_cold_s']:.1f} s",
                f"{entry['build_cached_s']:.2f} s",
            ]
        else:
            row += ["(QP: Python)", "-", "-", "-", "-"]
        results[name] = entry
        rows.append(row)
    print_table(
        f"per control sample, circle, {samples} samples (thread CPU time); builds: wall, fresh process",
        ["baseline", "simulate", "compiled", "rollout", "speed-up", "build cold", "build cached"],
        rows,
    )
    info["timestamp"] = time.strftime("%Y-%m-%d %H:%M:%S")
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
