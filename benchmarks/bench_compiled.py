"""Benchmark: numpy reference vs compiled control law and closed loop, side by side.

Run ``make bench`` or ``python benchmarks/bench_compiled.py [--quick] [--out FILE]``. Two
mechanisms, each through the general path: the paper's five-bar (``paper_line.toml``) and
two 3-R arms holding a rigid box (``dual_arm_box.toml``). For each, in this one run on this
machine (medians over repeats of wall and thread-CPU time, see ``common.py``):

* control law, one evaluation: numpy ``TrajectoryForceController.evaluate(t, x)``; compiled
  from Python (checked ``CompiledLaw``, unchecked ``evaluate``, the drop-in
  ``CompiledController(t, x)`` that samples the task in Python, the CasADi VM); compiled
  inside a compiled loop (``law.map`` over 10 000 states of a run: one call, / 10 000);
* closed loop, 1 s at 1 kHz, RK4 x4: ``closedchain.simulate`` with the ReducedPlant, the
  compiled ``simulate_compiled`` (whole SimulationResult, start and checks included), the
  bare rollout (one call, reference table given), the table itself, the VM rollout;
* the engines on the same mechanism, where they build: one MuJoCo ``mj_step`` and one
  Pinocchio ``constraintDynamics`` call (the ratios of the issue); the five-bar's otherwise;
* graph building and compilation (cold cache, the default flags);
* operation counts (CSE only, each rewrite rule, the compiled step) and the lower bound
  they imply from this CPU's measured throughputs (``micro_ops.c``, same compiler).
Prints the tables and the issue's targets and writes ``benchmarks/results.json``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "src"))

from common import format_time, machine_info, print_table, time_call, write_json  # noqa: E402

from closedchain import simulate  # noqa: E402
from closedchain.analysis.config import load_scenario  # noqa: E402
from closedchain.control.compiled import (  # noqa: E402
    CompiledController,
    CompiledLaw,
    Scan,
    build_library,
    compiler_info,
    law_function,
    operation_count,
    optimize,
)
from closedchain.simulation.compiled_loop import CompiledClosedLoop, reference_table  # noqa: E402
from closedchain.simulation.compiled_step import step_function  # noqa: E402

MECHANISMS = {"five-bar": "paper_line", "box": "dual_arm_box"}
MAP_SIZE = 10_000
SAMPLES = 1001  # 1 s at 1 kHz
#: The issue's targets: (law in a compiled loop, 1 s closed loop) per mechanism.
TARGETS = {"five-bar": (0.25e-6, 1.4e-3), "box": (2e-6, 5e-3)}
#: Before this port (README, 2-core Xeon): the five-bar's law in a loop and 1 s loop.
OLD_FIVE_BAR = (0.215e-6, 1.23e-3)


class Case:
    """One mechanism's scenario, plant, controller, compiled loop and inputs."""

    def __init__(self, label: str, name: str):
        self.label = label
        self.scenario = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
        self.plant, self.controller = self.scenario.build()
        self.kwargs = dict(
            initial_position=self.scenario.initial_position,
            duration=1.0,
            self_motion=self.scenario.initial_self_motion,
        )
        self.loop = CompiledClosedLoop(self.plant, self.controller)
        self.x0 = self.loop.initial_state(
            self.scenario.initial_position, self_motion=self.scenario.initial_self_motion
        )
        self.references = self.loop.table(SAMPLES)[0]
        self.parameters = self.loop.layout.parameters_of(
            self.plant.model.object.mass,
            1e-3,
            samples=SAMPLES,
            gains=self.controller.gains,
            inertia=getattr(self.plant.model.object, "inertia", None),
        )
        run = self.loop.simulate(**self.kwargs)
        states = np.column_stack([run.theta, run.theta_dot, run.torque])
        index = np.arange(MAP_SIZE) % len(states)
        self.states, self.vectors = states[index], self.references[index]


def _row(block, name, timing, reference=None) -> dict:
    return {
        "block": block,
        "name": name,
        "median_s": timing.median,
        "cpu_s": timing.cpu,
        "min_s": timing["wall"]["min"],
        "x_faster": (reference.cpu / timing.cpu) if reference is not None else None,
    }


def bench_law(case: Case, repeats: int) -> list[dict]:
    block = f"{case.label}: control law, one evaluation"
    controller, law = case.controller, CompiledLaw(case.controller)
    twin = CompiledController.from_controller(controller)
    vm = CompiledLaw(controller, backend="vm")
    mapped = build_library([law_function(controller).map("law_map", "serial", MAP_SIZE, [], [])]).fast[
        "law_map"
    ]
    x, vector, t = case.states[100], case.vectors[100], 0.1
    reference = time_call(lambda: controller.evaluate(t, x), repeats, 50)
    rows = [_row(block, "numpy reference: TrajectoryForceController.evaluate(t, x)", reference, reference)]
    for name, function, number in (
        ("compiled, from Python: CompiledLaw(x, reference) (checked)", lambda: law(x, vector), 5000),
        ("compiled, from Python: CompiledLaw.evaluate (unchecked)", lambda: law.evaluate(x, vector), 5000),
        ("compiled, from Python: CompiledController(t, x) (task sampled in Python)", lambda: twin(t, x), 500),
        ("CasADi virtual machine (fallback), from Python", lambda: vm.evaluate(x, vector), 200),
    ):
        rows.append(_row(block, name, time_call(function, repeats, number), reference))
    in_loop = time_call(lambda: mapped(case.states, case.vectors), repeats)
    for key in ("wall", "cpu"):
        in_loop[key] = {k: v / MAP_SIZE if k not in ("n",) else v for k, v in in_loop[key].items()}
    rows.append(
        _row(
            block, f"compiled inside a compiled loop (law.map, {MAP_SIZE} states) / state", in_loop, reference
        )
    )
    u = mapped(case.states[:MAP_SIZE], case.vectors[:MAP_SIZE])[0]
    worst = max(
        np.linalg.norm(u[k] - _numpy_u(controller, case.states[k], case.vectors[k])) / np.linalg.norm(u[k])
        for k in range(0, MAP_SIZE, 500)
    )
    rows[-1]["agreement_vs_numpy"] = float(worst)
    return rows


def _numpy_u(controller, x, vector):
    from closedchain.control.reference import ChannelReference

    n3, ni = len(controller.system.third_order), len(controller.system.internal)
    reference = ChannelReference(vector[: 4 * n3].reshape(4, n3), vector[4 * n3 :].reshape(2, ni), None)
    return controller.law(x, reference, *controller.linearization.evaluate(x))[0]


def bench_loop(case: Case, repeats: int) -> list[dict]:
    block = f"{case.label}: closed loop, 1 s at 1 kHz, RK4 x4"
    plant, controller, loop, kwargs = case.plant, case.controller, case.loop, case.kwargs
    vm_loop = CompiledClosedLoop(plant, controller, backend="vm")
    slow = max(2, repeats // 5)
    reference = time_call(lambda: simulate(plant, controller, **kwargs), slow)
    rows = [_row(block, "numpy reference: simulate(ReducedPlant)", reference, reference)]
    for name, function, number in (
        (
            "compiled: simulate_compiled -> SimulationResult (start, checks included)",
            lambda: loop.simulate(**kwargs),
            5,
        ),
        (
            "compiled: bare rollout, one call (reference table given)",
            lambda: loop.rollout(case.x0, case.references, case.parameters),
            5,
        ),
        (
            "reference table: the task sampled in Python (once per path, cached)",
            lambda: reference_table(controller, np.arange(SAMPLES) * 1e-3),
            1,
        ),
        (
            "CasADi virtual machine (fallback): rollout, one call",
            lambda: vm_loop.rollout(case.x0, case.references, case.parameters),
            1,
        ),
    ):
        rows.append(
            _row(block, name, time_call(function, repeats if number > 1 else slow, number), reference)
        )
    fast, slow_run = loop.simulate(**kwargs), simulate(plant, controller, **kwargs)
    rows[1]["agreement_torque_vs_numpy"] = float(
        np.max(np.abs(fast.torque - slow_run.torque)) / np.max(np.abs(slow_run.torque))
    )
    return rows


def _engine_calls(case: Case):
    """(one mj_step, one constraintDynamics) callables of ``case``'s mechanism, or notes."""
    out = {}
    q, pose = _configuration(case)
    tau = case.x0[case.loop.layout.tau]
    try:
        import mujoco

        from closedchain.simulation.mujoco_plant import MujocoPlant

        mj = MujocoPlant(case.plant.model, torque_limit=case.plant.torque_limit)
        data = mj.reset(q, pose, tau)
        out["mujoco"] = lambda: mujoco.mj_step(mj.mj_model, data.mjdata)
    except Exception as error:  # an engine under construction: report, do not fail
        out["mujoco"] = f"skipped: {type(error).__name__}: {error}"[:160]
    try:
        import pinocchio as pin

        from closedchain.simulation.pinocchio_plant import PinocchioPlant

        pino = PinocchioPlant(case.plant.model, torque_limit=case.plant.torque_limit)
        robot, constraints = pino.pinocchio_model, pino.constraint_models
        pin_data, datas, settings = pino.new_workspace()
        q_full, v, torque = np.concatenate([q, pose]), np.zeros(robot.nv), np.zeros(robot.nv)
        torque[: len(tau)] = tau  # the arms' joints come first
        pin.constraintDynamics(robot, pin_data, q_full, v, torque, constraints, datas, settings)
        out["pinocchio"] = lambda: pin.constraintDynamics(
            robot, pin_data, q_full, v, torque, constraints, datas, settings
        )
    except Exception as error:
        out["pinocchio"] = f"skipped: {type(error).__name__}: {error}"[:160]
    return out


def _configuration(case: Case):
    from closedchain.model.statics import assemble

    return assemble(case.plant.model, case.scenario.initial_position, case.scenario.initial_self_motion)


def bench_engines(cases: dict, rows: list[dict], repeats: int) -> dict:
    """One MuJoCo step and one Pinocchio constraintDynamics call per mechanism, and the
    issue's ratios: the compiled law in a loop / one constraintDynamics call, 1 s of the
    compiled loop / one mj_step."""
    ratios = {}
    for label, case in cases.items():
        block = f"{label}: the engines on the same mechanism"
        for engine, call in _engine_calls(case).items():
            name = {
                "mujoco": "MuJoCo: one mj_step (0.1 ms of simulated time)",
                "pinocchio": "Pinocchio: one constraintDynamics call",
            }[engine]
            if isinstance(call, str):
                rows.append({"block": block, "name": name, "median_s": None, "cpu_s": None, "note": call})
                continue
            rows.append(_row(block, name, time_call(call, repeats, 200)))
        law = _find(rows, f"{label}: control law", "compiled inside a compiled loop")
        loop = _find(rows, f"{label}: closed loop", "compiled: simulate_compiled")
        engine_rows = {
            k: _find(rows, block, v) for k, v in (("mujoco", "MuJoCo"), ("pinocchio", "Pinocchio"))
        }
        ratios[label] = {
            "law_in_loop / one constraintDynamics": _ratio(law, engine_rows["pinocchio"]),
            "1 s compiled loop / one mj_step": _ratio(loop, engine_rows["mujoco"]),
            "1 s compiled loop / 1000 constraintDynamics calls": _ratio(loop, engine_rows["pinocchio"], 1000),
        }
    return ratios


def _find(rows, block_prefix, name_prefix):
    return next(
        (
            r
            for r in rows
            if r["block"].startswith(block_prefix) and r["name"].startswith(name_prefix) and r.get("cpu_s")
        ),
        None,
    )


def _ratio(a, b, count=1):
    return None if a is None or b is None else a["cpu_s"] / (count * b["cpu_s"])


def bench_build(case: Case) -> dict:
    """Graph building (Python) and compilation (cold cache, default flags) of the law and
    of the step with its rollout."""
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        law = law_function(case.controller, name="law_cold")  # not the cached graph
        out["law_graph_s"] = time.perf_counter() - start
        start = time.perf_counter()
        build_library([law], directory=folder)
        out["law_compile_s"] = time.perf_counter() - start
        start = time.perf_counter()
        step = step_function(case.plant, case.controller)
        out["step_graph_s"] = time.perf_counter() - start
        start = time.perf_counter()
        build_library([step], directory=folder, scans=[Scan("rollout", "step")])
        out["step_compile_s"] = time.perf_counter() - start
    return out


def _counts(function) -> dict:
    count = operation_count(function)
    return {k: count[k] for k in ("arithmetic", "division", "transcendental", "logic")}


def bench_operations(case: Case, rates: dict) -> dict:
    plain = law_function(case.controller, simplify=False)
    law = {
        "CSE only": _counts(plain),
        "+ trig": _counts(optimize(plain, ("trig",))),
        "+ trig, reciprocals": _counts(optimize(plain, ("trig", "reciprocals"))),
        "all rules (compiled)": _counts(law_function(case.controller)),
    }
    step = {
        "CSE only": _counts(step_function(case.plant, case.controller, simplify=False)),
        "compiled": _counts(step_function(case.plant, case.controller)),
    }
    by_op = operation_count(law_function(case.controller))["by_op"]
    bound = {}
    if rates:
        # the generated code's sin/cos are inline (_inline_math), libm's beyond 2^20 rad
        pair = rates.get("sincos_inline", rates.get("sincos", 0.0)) / 2
        final = law["all rules (compiled)"]
        bound = {
            "arithmetic_ns": (final["arithmetic"] - final["division"]) * rates["arith"],
            "division_ns": final["division"] * rates["div"],
            "transcendental_ns": (by_op.get("SIN", 0) + by_op.get("COS", 0)) * pair
            + by_op.get("SQRT", 0) * rates["sqrt"]
            + by_op.get("FMOD", 0) * rates["fmod"]
            + by_op.get("ATAN2", 0) * rates["atan2"]
            + by_op.get("ACOS", 0) * rates["acos"],
        }
        bound["lower_bound_ns"] = max(bound.values())  # perfect overlap
        bound["no_overlap_ns"] = sum(v for k, v in bound.items() if k != "lower_bound_ns")
    return {"law": law, "step": step, "law_bound": bound}


def _inline_trig_source(folder: str) -> str:
    """The generated code's inline sin/cos (cc_sin, cc_cos), cut from a library's C source."""
    import casadi as ca

    x = ca.SX.sym("x")
    library = build_library([ca.Function("trig", [x], [ca.sin(x)])], backend="c", directory=folder)
    source = library.path.with_suffix(".c").read_text()
    start = source.index("/* ---- inline sin/cos")
    end = source.index("/* ---- end of inline sin/cos ---- */")
    return source[start:end]


def cpu_rates() -> dict:
    """ns per operation on this CPU (micro_ops.c, the generated code's compiler): the best
    of three runs, the loop's own cost subtracted."""
    info = compiler_info()
    if not info["compiler"]:
        return {}
    with tempfile.TemporaryDirectory() as folder:
        binary = Path(folder) / "micro_ops"
        trig = Path(folder) / "cc_trig.h"
        trig.write_text(_inline_trig_source(folder))
        subprocess.run(
            [
                info["compiler"],
                *info["flags"],
                f'-DCC_TRIG_HEADER="{trig}"',
                "-fno-math-errno",
                "-fno-tree-vectorize",
                "-fno-tree-slp-vectorize",
                "-ffp-contract=off",
                str(ROOT / "micro_ops.c"),
                "-o",
                str(binary),
                "-lm",
            ],
            check=True,
            capture_output=True,
        )
        raw: dict[str, float] = {}
        for _ in range(3):
            output = subprocess.run([str(binary)], capture_output=True, text=True, check=True).stdout
            for line in output.splitlines():
                name, value = line.split()[0], float(line.split()[1])
                raw[name] = min(raw.get(name, value), value)
    loop = raw.pop("loop")
    return {"arith": raw.pop("arith"), **{k: max(v - loop, 0.0) for k, v in raw.items()}}


def targets(rows: list[dict], ratios: dict) -> list[dict]:
    checks = []
    for label, (law_target, loop_target) in TARGETS.items():
        law = _find(rows, f"{label}: control law", "compiled inside a compiled loop")
        loop = _find(rows, f"{label}: closed loop", "compiled: simulate_compiled")
        for what, row, target in (
            ("control law inside a compiled loop", law, law_target),
            ("1 s closed loop at 1 kHz (whole SimulationResult)", loop, loop_target),
        ):
            if row is not None:
                checks.append(
                    {
                        "target": f"{label}: {what} <= {format_time(target)}",
                        "wall": format_time(row["median_s"]),
                        "cpu": format_time(row["cpu_s"]),
                        "met": bool(row["cpu_s"] <= target),
                    }
                )
    return checks


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no cold compile")
    parser.add_argument("--out", default=str(ROOT / "results.json"))
    args = parser.parse_args(argv)
    repeats = 5 if args.quick else 15
    info = machine_info()
    cases = {label: Case(label, name) for label, name in MECHANISMS.items()}
    rows: list[dict] = []
    for case in cases.values():
        rows += bench_law(case, repeats)
        rows += bench_loop(case, repeats)
    ratios = bench_engines(cases, rows, repeats)
    rates = cpu_rates()
    operations = {label: bench_operations(case, rates) for label, case in cases.items()}
    builds = {} if args.quick else {label: bench_build(case) for label, case in cases.items()}
    info["load_average_after"] = list(__import__("os").getloadavg())
    compiler = info["compiler"]
    print(
        f"closedchain compiled benchmark -- {compiler['cpu']}, {info['cores']} cores, "
        f"{compiler['version']}, flags {' '.join(compiler['flags'])}; load average "
        f"{info['load_average'][0]:.1f} -> {info['load_average_after'][0]:.1f}"
    )
    block = None
    for row in rows:
        if row["block"] != block:
            block = row["block"]
            table = [r for r in rows if r["block"] == block]
            print_table(
                block,
                ("", "wall", "cpu", "x faster (cpu)"),
                [
                    (
                        r["name"],
                        format_time(r["median_s"]),
                        format_time(r.get("cpu_s")),
                        f"{r['x_faster']:.3g}" if r.get("x_faster") else r.get("note", "-")[:60],
                    )
                    for r in table
                ],
                (84, 9, 9, 14),
            )
    print_table(
        "ratios (thread CPU time)",
        ("", "ratio"),
        [
            (f"{label}: {k}", "-" if v is None else f"{v:.3g}")
            for label, values in ratios.items()
            for k, v in values.items()
        ],
        (84, 9),
    )
    for label, ops in operations.items():
        print_table(
            f"{label}: operation counts (arithmetic / divisions / transcendental / logic)",
            ("", "ops"),
            [
                (
                    f"{what}: {k}",
                    " / ".join(str(c[x]) for x in ("arithmetic", "division", "transcendental", "logic")),
                )
                for what in ("law", "step")
                for k, c in ops[what].items()
            ],
            (60, 30),
        )
        if ops["law_bound"]:
            b = ops["law_bound"]
            print(
                f"law lower bound from this CPU's throughputs: {b['lower_bound_ns']:.0f} ns "
                f"(perfect overlap), {b['no_overlap_ns']:.0f} ns (none)"
            )
    if rates:
        print("measured ns/op: " + ", ".join(f"{k} {v:.3g}" for k, v in rates.items()))
    for label, values in builds.items():
        print(f"{label}: build (cold cache): " + ", ".join(f"{k} {v:.2f}" for k, v in values.items()))
    checks = targets(rows, ratios)
    print_table(
        "targets (issue 9; thread CPU time decides on this shared machine)",
        ("", "wall", "cpu", ""),
        [(c["target"], c["wall"], c["cpu"], "met" if c["met"] else "MISSED") for c in checks],
        (70, 9, 9, 7),
    )
    print(
        f"before this port (README): five-bar law in a loop {format_time(OLD_FIVE_BAR[0])}, "
        f"1 s loop {format_time(OLD_FIVE_BAR[1])}"
    )
    write_json(
        args.out,
        {
            "info": info,
            "rows": rows,
            "ratios": ratios,
            "cpu_ns_per_op": rates,
            "operations": operations,
            "build": builds,
            "targets": checks,
        },
    )
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
