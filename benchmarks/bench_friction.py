"""The online squeeze's cost per control sample, beside the controller it feeds (one run).

    .venv/bin/python benchmarks/bench_friction.py [--repeats 7] [--out FILE]

Along every sample of ``dual_arm_box_friction.toml``'s desired path (0.7 s at 1 ms, 701
samples), uncached: the whole set-point (QP data by CasADi's VM, the qpsolvers/quadprog
solve, the rate from the KKT sensitivity, or the forward difference where the active set
is degenerate), and each part alone; beside it, one evaluation of the box's numpy
controller (``TrajectoryForceController.evaluate``) at the start, the per-sample work the
set-point is added to. Medians over repeats of thread CPU time per sample (``common.py``).
"""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))

from common import machine_info, print_table, time_call, write_json  # noqa: E402

from closedchain.analysis.config import load_scenario  # noqa: E402
from closedchain.control.friction import kkt_rate  # noqa: E402
from closedchain.model.statics import assemble, static_torques  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    import qpsolvers

    info = machine_info()
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box_friction.toml")
    controller = scenario.controller()
    setpoint = controller.force_setpoint
    times = np.arange(int(round(scenario.duration / scenario.control_period)) + 1) * scenario.control_period
    data = [setpoint.data(t) for t in times]
    problems = [qpsolvers.Problem(d["P"], d["q"], d["G"], d["h"], d.get("A"), d.get("b")) for d in data]
    solutions = [qpsolvers.solve_problem(p, solver=setpoint.solver) for p in problems]
    degenerate = sum(kkt_rate(d, s.x, s.z, s.y) is None for d, s in zip(data, solutions))
    q, pose = assemble(scenario.mechanism, scenario.initial_position)
    force, _ = setpoint(0.0)
    tau = static_torques(scenario.mechanism, q, pose, force, controller.internal_forces)
    x = np.concatenate([q, np.zeros(len(q)), tau])

    def each(function):
        return lambda: [function(k) for k in range(len(times))]

    timings = {
        "set-point, whole (uncached)": time_call(
            each(lambda k: setpoint.solve(times[k], cached=False)), args.repeats
        ),
        "  QP data (CasADi VM, with d/dt)": time_call(each(lambda k: setpoint.data(times[k])), args.repeats),
        "  QP solve (qpsolvers + quadprog)": time_call(
            each(lambda k: qpsolvers.solve_problem(problems[k], solver=setpoint.solver)), args.repeats
        ),
        "  rate (KKT sensitivity)": time_call(
            each(lambda k: kkt_rate(data[k], solutions[k].x, solutions[k].z, solutions[k].y)), args.repeats
        ),
    }
    per_sample = {name: t.cpu / len(times) for name, t in timings.items()}
    law = time_call(lambda: controller.evaluate(0.0, x), args.repeats, number=50)
    per_sample["controller evaluate (numpy law, baseline)"] = law.cpu
    base = per_sample["controller evaluate (numpy law, baseline)"]
    print_table(
        f"online squeeze, {len(times)} samples of dual_arm_box_friction.toml "
        f"({degenerate} with a degenerate active set)",
        ("per control sample", "median us", "x controller"),
        [(name, f"{1e6 * value:.1f}", f"{value / base:.2f}") for name, value in per_sample.items()],
        (44, 10, 12),
    )
    info["load_average_after"] = list(__import__("os").getloadavg())
    print(f"\nload average {info['load_average'][0]:.1f} -> {info['load_average_after'][0]:.1f}")
    if args.out is not None:
        write_json(
            args.out,
            {
                "info": info,
                "samples": len(times),
                "degenerate": degenerate,
                "per_sample_s": per_sample,
                "wall_per_sample_s": {n: t.median / len(times) for n, t in timings.items()},
            },
        )
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
