"""Step time of each plant, side by side in one run (medians over repeats).

    .venv/bin/python benchmarks/bench_plants.py [--periods 200] [--repeats 5]

One control period (1 ms) holding the object at rest at each scenario's start (static
torques, u = 0: the cost of a step does not depend on u): ``step`` alone and ``observe``
alone, for the reduced model (CasADi RK4, 4 steps; and the compiled closed loop's step,
per sample of a rollout), MuJoCo and Pinocchio (each with its own integration settings)
where they build, for the paper's five-bar (``paper_line.toml``) and the two 3-R arms
with a rigid box (``dual_arm_box.toml``). An engine that is missing or fails to build
for a mechanism is reported, not fatal (the engines are optional extras). Ratios are
against the reduced model's step of the same mechanism; times are thread CPU time (see
``common.py``), wall time in the JSON.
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
from closedchain.model.statics import assemble, static_torques  # noqa: E402
from closedchain.simulation.compiled_loop import CompiledClosedLoop  # noqa: E402
from closedchain.simulation.plants import PLANTS, make_plant  # noqa: E402

SCENARIOS = {"five-bar": "paper_line", "box": "dual_arm_box"}


def _start(scenario, plant, controller):
    q, pose = assemble(plant.model, scenario.initial_position, scenario.initial_self_motion)
    force, _ = controller.force_setpoint(0.0)
    tau = static_torques(plant.model, q, pose, force, controller.internal_forces)
    return q, pose, tau


def time_plant(scenario, kind, periods, repeats):
    _, controller = scenario.build()
    plant = make_plant(
        kind, scenario.mechanism, torque_limit=scenario.torque_limit, substeps=scenario.rk4_substeps
    )
    q, pose, tau = _start(scenario, plant, controller)
    u = np.zeros(len(tau))
    data = plant.reset(q, pose, tau)

    def steps():
        for _ in range(periods):
            plant.step(data, u, scenario.control_period)

    def observes():
        for _ in range(periods):
            plant.observe(data)

    return (time_call(steps, repeats), time_call(observes, repeats))


def time_compiled_step(scenario, periods, repeats):
    """The compiled closed loop's step (law + RK4 + outputs), per sample of a rollout."""
    plant, controller = scenario.build()
    loop = CompiledClosedLoop(plant, controller)
    x0 = loop.initial_state(scenario.initial_position, self_motion=scenario.initial_self_motion)
    references = loop.table(periods)[0]
    p = loop.layout.parameters_of(
        plant.model.object.mass,
        scenario.control_period,
        samples=periods,
        gains=controller.gains,
        inertia=getattr(plant.model.object, "inertia", None),
    )
    return time_call(lambda: loop.rollout(x0, references, p), repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info = machine_info()
    results = {}
    for label, name in SCENARIOS.items():
        scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
        rows = {}
        for kind in PLANTS:
            try:
                step, observe = time_plant(scenario, kind, args.periods, args.repeats)
            except Exception as error:  # an engine missing or under construction
                rows[kind] = {"note": f"skipped: {type(error).__name__}: {error}"[:150]}
                continue
            rows[kind] = {
                "step_s": step.cpu / args.periods,
                "observe_s": observe.cpu / args.periods,
                "step_wall_s": step.median / args.periods,
            }
        compiled = time_compiled_step(scenario, args.periods, args.repeats)
        rows["compiled loop (law + RK4 + outputs)"] = {
            "step_s": compiled.cpu / args.periods,
            "step_wall_s": compiled.median / args.periods,
        }
        base = rows["reduced"].get("step_s")
        print_table(
            f"{label} ({name}.toml): one 1 ms control period",
            ("plant", "step us", "x reduced", "observe us"),
            [
                (
                    kind,
                    f"{1e6 * r['step_s']:.1f}" if "step_s" in r else r["note"][:60],
                    f"{r['step_s'] / base:.3g}" if "step_s" in r and base else "-",
                    f"{1e6 * r['observe_s']:.1f}" if "observe_s" in r else "-",
                )
                for kind, r in rows.items()
            ],
            (40, 60, 10, 11),
        )
        results[label] = rows
    info["load_average_after"] = list(__import__("os").getloadavg())
    print(f"\nload average {info['load_average'][0]:.1f} -> {info['load_average_after'][0]:.1f}")
    if args.out is not None:
        write_json(args.out, {"info": info, "periods": args.periods, "results": results})
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
