"""Benchmark: the paper's five-bar through the general path against the five-bar-only code
it replaced (git revision 25fe370), measured alternately in the same conditions.

    .venv/bin/python benchmarks/bench_baseline.py [--rounds 4] [--revision 25fe370]

On a shared machine absolute times move by 2-4x with the load; the ratio of two codes
timed alternately, each in a fresh process, does not. ``git archive REVISION`` is unpacked
into a temporary folder and imported from there (with this checkout's virtual
environment); each round runs one measurement process of the old code, then one of the
new, each timing (median thread CPU time after a warm-up): the compiled law inside a
compiled loop (``law.map`` over 10 000 states of the paper's line, per state), the bare
rollout of 1 s at 1 kHz and ``simulate_compiled`` (whole SimulationResult). Prints the
medians over rounds and new / old; the old revision's README gives its numbers on a quiet
machine (0.215 us, 0.99 ms, 1.23 ms), so ratio x those is this code's estimate there.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent
REPOSITORY = ROOT.parent
#: The old revision's README numbers (2-core Xeon, quiet): law in a loop, rollout, simulate.
OLD_README = {"law": 0.215e-6, "rollout": 0.99e-3, "simulate": 1.23e-3}

_TIMER = r"""
import json, statistics, time
import numpy as np
def median(function, n):
    function()
    times = []
    for _ in range(n):
        start = time.thread_time(); function(); times.append(time.thread_time() - start)
    return statistics.median(times)
"""

#: The five-bar-only API of 25fe370: FiveBar, law(x (8), reference (8), force (4)).
_OLD = (
    _TIMER
    + r"""
from closedchain import FiveBar, Line, ReducedPlant, TrajectoryForceController
from closedchain.control.compiled import build_library, law_function
from closedchain.simulation.compiled_loop import CompiledClosedLoop
model = FiveBar()
controller = TrajectoryForceController(model, Line((0.1, 0.1), (0.9, 0.1), 1.0))
loop = CompiledClosedLoop(ReducedPlant(model, torque_limit=150.0), controller)
references, forces = loop.table(1001)
x0 = loop.initial_state((0.05, 0.05))
rollout = loop.library(1001).fast["rollout"]
run = loop.simulate(initial_position=(0.05, 0.05), duration=1.0)
index = np.arange(10000) % 1001
X = np.column_stack([run.theta[:, 0:2], run.theta_dot[:, 0:2], run.torque])[index]
law = build_library([law_function(model).map("law_map", "serial", 10000, [], [])]).fast["law_map"]
R, F = references[index], forces[index]
print(json.dumps({"law": median(lambda: law(X, R, F), 15) / 10000,
                  "rollout": median(lambda: rollout(x0, references, forces), 30),
                  "simulate": median(lambda: loop.simulate(initial_position=(0.05, 0.05),
                                                           duration=1.0), 30)}))
"""
)

_NEW = (
    _TIMER
    + r"""
from importlib import resources
from closedchain.analysis.config import load_scenario
from closedchain.control.compiled import build_library, law_function
from closedchain.simulation.compiled_loop import CompiledClosedLoop
scenario = load_scenario(resources.files("closedchain") / "scenarios" / "paper_line.toml")
plant, controller = scenario.build()
loop = CompiledClosedLoop(plant, controller)
references = loop.table(1001)[0]
x0 = loop.initial_state((0.05, 0.05))
p = loop.layout.parameters_of(10.0, 1e-3, samples=1001, gains=controller.gains)
run = loop.simulate(initial_position=(0.05, 0.05), duration=1.0)
index = np.arange(10000) % 1001
X = np.column_stack([run.theta, run.theta_dot, run.torque])[index]
law = build_library([law_function(controller).map("law_map", "serial", 10000, [],
                                                   [])]).fast["law_map"]
R = references[index]
print(json.dumps({"law": median(lambda: law(X, R), 15) / 10000,
                  "rollout": median(lambda: loop.rollout(x0, references, p), 30),
                  "simulate": median(lambda: loop.simulate(initial_position=(0.05, 0.05),
                                                           duration=1.0), 30)}))
"""
)


def _measure(source: str, src: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "CLOSEDCHAIN_CACHE_DIR": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", source], capture_output=True, text=True, check=True, env=env, cwd=src.parent
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--revision", default="25fe370")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        old = Path(scratch) / "old"
        old.mkdir()
        archive = subprocess.run(
            ["git", "-C", str(REPOSITORY), "archive", args.revision], capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        results = {"old": [], "new": []}
        for _ in range(args.rounds):
            results["old"].append(_measure(_OLD, old / "src", Path(scratch) / "cache-old"))
            results["new"].append(_measure(_NEW, REPOSITORY / "src", Path(scratch) / "cache"))
    print(
        f"{'':12s} {'old (ms/us)':>14s} {'new':>12s} {'new / old':>10s} "
        f"{'est. quiet (old README x ratio)':>32s}   load {os.getloadavg()[0]:.1f}"
    )
    for key in ("law", "rollout", "simulate"):
        old_median = statistics.median(r[key] for r in results["old"])
        new_median = statistics.median(r[key] for r in results["new"])
        scale, unit = (1e6, "us") if key == "law" else (1e3, "ms")
        ratio = new_median / old_median
        print(
            f"{key:12s} {scale * old_median:11.3f} {unit} {scale * new_median:9.3f} {unit} "
            f"{ratio:10.3f} {scale * ratio * OLD_README[key]:29.3f} {unit}"
        )


if __name__ == "__main__":
    main()
