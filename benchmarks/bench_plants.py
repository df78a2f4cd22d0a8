"""Step time of each plant, side by side in one run (medians over repeats).

    .venv/bin/python benchmarks/bench_plants.py [--periods 500] [--repeats 5]

One control period (1 ms) holding the object at rest at the paper's circle start
(static torques, u = 0: the cost of a step does not depend on u): ``step`` alone
and ``observe`` alone,
for the reduced model (CasADi RK4, 4 steps), MuJoCo (RK4, 10 steps of 0.1 ms)
and Pinocchio (RK4, 4 steps of constraint dynamics) where installed.
Ratios are against the reduced model.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from closedchain import FiveBar
from closedchain.simulation.plants import make_plant


def _time_plant(kind, periods, repeats):
    model = FiveBar()
    plant = make_plant(kind, model, torque_limit=150.0)
    theta = model.inverse_kinematics((0.8, 1.55))[0:2]
    tau = model.equilibrium_torques(theta, (1.0, 1.5))
    u = np.zeros(4)
    steps, observes = [], []
    for _ in range(repeats):
        data = plant.reset(theta, tau)
        start = time.perf_counter()
        for _ in range(periods):
            plant.step(data, u, 1e-3)
        steps.append((time.perf_counter() - start) / periods)
        start = time.perf_counter()
        for _ in range(periods):
            plant.observe(data)
        observes.append((time.perf_counter() - start) / periods)
    return statistics.median(steps), statistics.median(observes)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rows = []
    for kind in ("reduced", "mujoco", "pinocchio"):
        try:
            rows.append((kind, *_time_plant(kind, args.periods, args.repeats)))
        except ImportError as error:
            print(f"{kind}: skipped ({error})")
    base = rows[0][1]
    print(f"{'plant':<10} {'step (1 ms period) us':>22} {'ratio':>7} {'observe us':>11}")
    for kind, step, observe in rows:
        print(f"{kind:<10} {1e6 * step:>22.1f} {step / base:>7.2f} {1e6 * observe:>11.1f}")


if __name__ == "__main__":
    main()
