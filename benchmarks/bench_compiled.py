"""Benchmark: numpy reference vs compiled control law and closed loop, side by side.

Run ``make bench`` or ``python benchmarks/bench_compiled.py [--quick] [--out FILE]``.
Prints one table (median over repeats, ratio to the numpy reference of the same
block) and writes ``benchmarks/results.json``. Everything is measured in this
one run on this machine; the MuJoCo row is skipped when
``closedchain.simulation.mujoco_plant`` or ``mujoco`` is not importable.

Blocks:

* control law, one evaluation: numpy reference ``TrajectoryForceController.evaluate``;
  compiled called from Python (checked ``CompiledLaw``, unchecked, the
  drop-in ``CompiledController(t, x)`` that samples the trajectory in Python,
  ``casadi.external`` without the CPython wrapper, CasADi VM); compiled inside
  a compiled loop (``law.map`` over 10 000 states, one call, time / 10 000);
* closed loop, 1 s of the paper's line at 1 kHz with RK4 (4 substeps, 150 N m):
  ``closedchain.simulate`` with the ReducedPlant (CasADi-VM RK4, the default;
  and the numpy RK4), the compiled ``simulate_compiled`` (whole
  SimulationResult, start and checks included), the bare compiled rollout
  (one call, reference table given), its VM fallback, and the MuJoCo plant;
* compile times (cold cache) and the law's in-loop time for several flag sets;
* the law's operation count and the lower bound it implies from measured
  throughputs of this CPU (a C micro-benchmark compiled with the same compiler).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent / "src"))

import casadi as ca  # noqa: E402

from closedchain import FiveBar, Line, ReducedPlant, TrajectoryForceController, simulate  # noqa: E402
from closedchain.control import compiled  # noqa: E402
from closedchain.control.compiled import (CompiledController, CompiledLaw, build_library,  # noqa: E402
                                          law_function, operation_count)
from closedchain.simulation.compiled_loop import CompiledClosedLoop, reference_table  # noqa: E402

LINE = Line((0.1, 0.1), (0.9, 0.1), 1.0)
START = (0.05, 0.05)
MAP_SIZE = 10_000


def median_time(function, repeats: int, number: int = 1) -> float:
    """Median over ``repeats`` of the mean time (s) of ``number`` calls (after one warm-up)."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        times.append((time.perf_counter() - start) / number)
    return statistics.median(times)


def law_inputs(model, rng, n):
    """n random (x, reference, force) on and near the paper's line (reachable, well-conditioned)."""
    controller = TrajectoryForceController(model, LINE)
    cases = []
    while len(cases) < n:
        t = rng.uniform(0, 1)
        sample = LINE.sample(t)
        p = sample.position + rng.normal(0, 0.05, 2)
        try:
            theta = model.inverse_kinematics(p)
        except Exception:
            continue
        x = np.concatenate([theta[0:2], rng.normal(0, 1, 2), rng.uniform(-100, 100, 4)])
        reference = np.concatenate([sample.position, sample.velocity, sample.acceleration,
                                    sample.jerk])
        cases.append((t, x, reference, np.array([1.0, 1.5, 0.0, 0.0])))
    return controller, cases


# ------------------------------------------------------------ control law
def bench_law(model, repeats, rows):
    rng = np.random.default_rng(0)
    controller, cases = law_inputs(model, rng, MAP_SIZE)
    t, x, reference, force = cases[0]
    law = CompiledLaw(model)
    twin = CompiledController.from_controller(controller)
    vm_law = CompiledLaw(model, backend="vm")
    plain = build_library([law_function(model)], extension=False)
    mapped_function = law_function(model).map("law_map", "serial", MAP_SIZE, [], [])
    mapped = build_library([mapped_function]).fast["law_map"]
    X = np.array([c[1] for c in cases])
    R = np.array([c[2] for c in cases])
    F = np.array([c[3] for c in cases])
    block = "control law, one evaluation"
    reference_time = median_time(lambda: controller.evaluate(t, x), repeats, 200)
    entries = [
        ("numpy reference: TrajectoryForceController.evaluate(t, x)", reference_time),
        ("compiled, from Python: CompiledLaw(x, ref, force) (checked)",
         median_time(lambda: law(x, reference, force), repeats, 20_000)),
        ("compiled, from Python: CompiledLaw.evaluate (unchecked)",
         median_time(lambda: law.evaluate(x, reference, force), repeats, 20_000)),
        ("compiled, from Python: CompiledController(t, x) (samples path in Python)",
         median_time(lambda: twin(t, x), repeats, 5_000)),
        ("compiled, from Python via casadi.external (no CPython wrapper)",
         median_time(lambda: plain.functions["law"](x, reference, force), repeats, 2_000)),
        ("CasADi virtual machine (fallback), from Python",
         median_time(lambda: vm_law.evaluate(x, reference, force), repeats, 2_000)),
        (f"compiled inside a compiled loop (law.map over {MAP_SIZE} states) / state",
         median_time(lambda: mapped(X, R, F), repeats) / MAP_SIZE),
    ]
    for name, seconds in entries:
        rows.append({"block": block, "name": name, "median_s": seconds,
                     "ratio_vs_reference": reference_time / seconds})
    # the in-loop values agree with the reference (a sanity check; the tests are the proof)
    u_map = mapped(X, R, F)[0]
    worst = max(
        np.linalg.norm(u_map[k] - TrajectoryForceController(
            model, _fixed(R[k]), force_setpoint=_fixed_force(F[k])).evaluate(0.0, X[k]).u)
        / np.linalg.norm(u_map[k]) for k in range(50))
    return {"kind": law.kind, "agreement_in_loop_vs_reference": worst}


def _fixed(reference):
    from closedchain.trajectories import CallableTrajectory
    return CallableTrajectory(lambda t: (reference[0:2], reference[2:4], reference[4:6],
                                         reference[6:8]))


def _fixed_force(force):
    return lambda t: (force[0:2], force[2:4])


# ------------------------------------------------------------ closed loop
def mujoco_plant(model):
    try:
        import mujoco  # noqa: F401

        from closedchain.simulation.mujoco_plant import MujocoPlant
    except ImportError as error:
        return None, f"skipped: {error}"
    try:
        return MujocoPlant(model, torque_limit=150.0), ""
    except Exception as error:   # an engine under construction: report, do not fail
        return None, f"skipped: MujocoPlant failed to build: {error!r}"


def bench_loop(model, repeats, rows):
    controller = TrajectoryForceController(model, LINE)
    plant = ReducedPlant(model, torque_limit=150.0)
    numpy_plant = ReducedPlant(model, torque_limit=150.0, backend="numpy")
    loop = CompiledClosedLoop(plant, controller)
    vm_loop = CompiledClosedLoop(plant, controller, backend="vm")
    kwargs = dict(initial_position=START, duration=1.0)
    samples = 1001
    references, forces = loop.table(samples)
    x0 = loop.initial_state(START)
    block = "closed loop, 1 s of the paper's line at 1 kHz, RK4 x4"
    slow = max(1, repeats // 3)
    reference_time = median_time(lambda: simulate(plant, controller, **kwargs), slow)
    entries = [
        ("numpy reference: simulate(ReducedPlant) (default, CasADi-VM RK4)", reference_time),
        ("numpy reference: simulate(ReducedPlant(backend='numpy'))",
         median_time(lambda: simulate(numpy_plant, controller, **kwargs), slow)),
        ("compiled: simulate_compiled -> SimulationResult (start, checks included)",
         median_time(lambda: loop.simulate(**kwargs), repeats, 20)),
        ("compiled: bare rollout, one call (reference table given)",
         median_time(lambda: loop.rollout(x0, references, forces), repeats, 20)),
        ("reference table: trajectory + set-point sampled in Python (once per path)",
         median_time(lambda: reference_table(controller, np.arange(samples) * 1e-3), repeats)),
        ("CasADi virtual machine (fallback): rollout, one call",
         median_time(lambda: vm_loop.rollout(x0, references, forces), repeats)),
    ]
    engine, note = mujoco_plant(model)
    if engine is not None:
        twin = CompiledController.from_controller(controller)
        entries.append(("MuJoCo plant: simulate(MujocoPlant, numpy controller)",
                        median_time(lambda: simulate(engine, controller, **kwargs), slow)))
        entries.append(("MuJoCo plant: simulate(MujocoPlant, CompiledController)",
                        median_time(lambda: simulate(engine, twin, **kwargs), slow)))
        run = loop.simulate(**kwargs)

        def plant_only():
            state = engine.reset(run.theta[0, 0:2], run.torque[0])
            for u in run.torque_rate[:-1]:
                engine.step(state, u, 1e-3)
        entries.append(("MuJoCo plant alone: 1000 x step with the compiled run's u",
                        median_time(plant_only, slow)))
    for name, seconds in entries:
        rows.append({"block": block, "name": name, "median_s": seconds,
                     "ratio_vs_reference": reference_time / seconds})
    if engine is None:
        rows.append({"block": block, "name": "MuJoCo plant", "median_s": None,
                     "ratio_vs_reference": None, "note": note})
    fast = loop.simulate(**kwargs)
    ref = simulate(plant, controller, **kwargs)
    agreement = float(np.max(np.abs(fast.torque - ref.torque)) / np.max(np.abs(ref.torque)))
    return {"agreement_torque_vs_reference": agreement,
            "mujoco": "measured" if engine is not None else note}


# ------------------------------------------------------------ compile times
def bench_compile(model, rows):
    flag_sets = [("-O1", "-march=native"), ("-O2", "-march=native"), ("-O3", "-march=native"),
                 ("-O2",)]
    rng = np.random.default_rng(1)
    _, cases = law_inputs(model, rng, MAP_SIZE)
    X = np.array([c[1] for c in cases])
    R = np.array([c[2] for c in cases])
    F = np.array([c[3] for c in cases])
    controller = TrajectoryForceController(model, LINE)
    plant = ReducedPlant(model, torque_limit=150.0)
    results = []
    with tempfile.TemporaryDirectory() as folder:
        for flags in flag_sets:
            law = law_function(model)
            start = time.perf_counter()
            library = build_library([law], flags=flags, directory=folder)
            law_seconds = time.perf_counter() - start
            mapped = build_library([law.map("law_map", "serial", MAP_SIZE, [], [])], flags=flags,
                                   directory=folder).fast["law_map"]
            per_state = median_time(lambda: mapped(X, R, F), 7) / MAP_SIZE
            step = CompiledClosedLoop(plant, controller).step
            start = time.perf_counter()
            rollout = build_library([step.mapaccum("rollout", 1001)], flags=flags,
                                    directory=folder)
            loop_seconds = time.perf_counter() - start
            loop = CompiledClosedLoop(plant, controller)
            references, forces = loop.table(1001)
            x0 = loop.initial_state(START)
            fast = rollout.fast["rollout"]
            loop_time = median_time(lambda: fast(x0, references, forces), 7, 5)
            results.append({"flags": " ".join(flags), "law_compile_s": law_seconds,
                            "law_in_loop_s": per_state, "rollout_1001_compile_s": loop_seconds,
                            "rollout_1001_s": loop_time, "kind": library.kind})
    rows.extend({"block": "compile (cold cache) and speed by flags", "name": r["flags"], **r}
                for r in results)
    return results


# ------------------------------------------------------------ operation count
_MICRO = r"""
#include <math.h>
#include <stdio.h>
#include <time.h>
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
#define N 20000000
volatile double sink;
static double xs[1024], ys[1024];
int main(void) {
  double t, acc, c[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  int i, k;
  for (i = 0; i < 1024; i++) { xs[i] = -3.0 + 6.0 * i / 1024; ys[i] = -0.99 + 1.98 * i / 1024; }
  /* arithmetic throughput: 8 independent multiply and 8 independent add chains in registers */
  {
    double m0 = 1, m1 = 2, m2 = 3, m3 = 4, m4 = 5, m5 = 6, m6 = 7, m7 = 8;
    double s0 = 0, s1 = 1, s2 = 2, s3 = 3, s4 = 4, s5 = 5, s6 = 6, s7 = 7;
    const double f = 0.99999999, e = 1e-9;
    t = now();
    for (i = 0; i < N; i++) {
      m0 *= f; m1 *= f; m2 *= f; m3 *= f; m4 *= f; m5 *= f; m6 *= f; m7 *= f;
      s0 += e; s1 += e; s2 += e; s3 += e; s4 += e; s5 += e; s6 += e; s7 += e;
      __asm__ volatile("" : "+x"(m0), "+x"(m1), "+x"(m2), "+x"(m3), "+x"(s0), "+x"(s1), "+x"(s2), "+x"(s3));
    }
    t = now() - t;
    sink = m0 + m1 + m2 + m3 + m4 + m5 + m6 + m7 + s0 + s1 + s2 + s3 + s4 + s5 + s6 + s7 + c[0];
    printf("arith %.6f\n", t / (16.0 * N) * 1e9);
  }
#define TP(label, expr) acc = 0; t = now(); \
  for (i = 0; i < N / 4; i += 4) { double a, b, r0, r1, r2, r3; \
    a = xs[i & 1023]; b = ys[i & 1023]; r0 = expr; a = xs[(i + 1) & 1023]; b = ys[(i + 1) & 1023]; r1 = expr; \
    a = xs[(i + 2) & 1023]; b = ys[(i + 2) & 1023]; r2 = expr; a = xs[(i + 3) & 1023]; b = ys[(i + 3) & 1023]; r3 = expr; \
    acc += (r0 + r1) + (r2 + r3); } \
  t = now() - t; sink = acc; printf("%s %.6f\n", label, t / (N / 4) * 1e9);
  TP("loop", a)
  TP("div", 1.0 / a)
  TP("sqrt", sqrt(a * a))
  TP("sin", sin(a))
  TP("cos", cos(a))
  TP("sincos", sin(a) + cos(a))
  TP("atan2", atan2(b, a))
  TP("acos", acos(b))
  TP("fmod", fmod(a, 6.283185307179586))
  return 0;
}
"""


def cpu_rates(flags) -> dict:
    """ns per operation on this CPU: scalar add/mul throughput and libm functions."""
    compiler = compiled._compiler()
    if compiler is None:
        return {}
    with tempfile.TemporaryDirectory() as folder:
        source, binary = Path(folder) / "micro.c", Path(folder) / "micro"
        source.write_text(_MICRO)
        subprocess.run([compiler, *flags, "-fno-math-errno", "-fno-tree-vectorize",
                        "-fno-tree-slp-vectorize", "-ffp-contract=off", str(source), "-o",
                        str(binary), "-lm"], check=True, capture_output=True)
        raw: dict[str, float] = {}
        for _ in range(3):   # the fastest of three runs: a lower bound wants the best rate
            output = subprocess.run([str(binary)], capture_output=True, text=True,
                                    check=True).stdout
            for line in output.splitlines():
                name, value = line.split()[0], float(line.split()[1])
                raw[name] = min(raw.get(name, value), value)
    loop = raw.pop("loop")
    rates = {"arith": raw.pop("arith")}
    rates.update({name: max(value - loop, 0.0) for name, value in raw.items()})
    return rates


def bench_operations(model) -> dict:
    law = law_function(model)
    count = operation_count(law)
    unsimplified = operation_count(law_function(model, simplify=False))
    rates = cpu_rates(compiled._flags())
    ops = count["by_op"]
    pair = min(rates.get("sincos", 0.0) / 2, rates.get("sin", 0.0), rates.get("cos", 0.0))
    arithmetic = count["arithmetic"] - count["division"]
    bound = {
        "arithmetic_ns": arithmetic * rates.get("arith", 0.0),
        "division_ns": count["division"] * rates.get("div", 0.0),
        "transcendental_ns": (
            (ops.get("SIN", 0) + ops.get("COS", 0)) * pair
            + ops.get("ATAN2", 0) * rates.get("atan2", 0.0)
            + ops.get("ACOS", 0) * rates.get("acos", 0.0)
            + ops.get("SQRT", 0) * rates.get("sqrt", 0.0)
            + ops.get("FMOD", 0) * rates.get("fmod", 0.0)),
    }
    bound["serial_estimate_ns"] = sum(bound.values())        # classes do not overlap
    bound["lower_bound_ns"] = max(bound["arithmetic_ns"], bound["division_ns"],
                                  bound["transcendental_ns"])  # perfect overlap
    return {"law": count, "law_without_trig_rewrite": unsimplified,
            "cpu_ns_per_op": rates, "bound": bound}


# ------------------------------------------------------------ report
def format_time(seconds):
    if seconds is None:
        return "-"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def targets(rows) -> list[dict]:
    """The issue's targets against this run's medians."""
    def find(prefix):
        return next((r for r in rows if r["name"].startswith(prefix) and r["median_s"]), None)

    checks = []
    in_loop = find("compiled inside a compiled loop")
    checks.append(("control law <= 0.4 us per evaluation inside a compiled loop",
                   in_loop["median_s"], in_loop["median_s"] <= 0.4e-6))
    python = find("compiled, from Python: CompiledLaw(x, ref, force)")
    checks.append(("control law <= 1.5 us per call from Python", python["median_s"],
                   python["median_s"] <= 1.5e-6))
    loop = find("compiled: simulate_compiled")
    checks.append(("1 s closed loop at 1 kHz <= 1.5 ms compiled (whole SimulationResult)",
                   loop["median_s"], loop["median_s"] <= 1.5e-3))
    reference = find("numpy reference: simulate(ReducedPlant) (default")
    checks.append(("closed loop >= 100x faster than the numpy reference",
                   reference["median_s"] / loop["median_s"],
                   reference["median_s"] / loop["median_s"] >= 100))
    mujoco = find("MuJoCo plant: simulate(MujocoPlant, CompiledController)")
    if mujoco is not None:
        checks.append(("closed loop >= 20x faster than the MuJoCo plant",
                       mujoco["median_s"] / loop["median_s"],
                       mujoco["median_s"] / loop["median_s"] >= 20))
    return [{"target": name, "measured": (format_time(value) if value < 1 else f"{value:.0f}x"),
             "met": bool(met)} for name, value, met in checks]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--out", default=str(ROOT / "results.json"))
    args = parser.parse_args(argv)
    repeats = 5 if args.quick else 15
    model = FiveBar()
    rows: list[dict] = []
    info = {
        "cpu": (compiled._cpu_identity().splitlines() or [""])[0].split(":")[-1].strip(),
        "cores": os.cpu_count(), "python": sys.version.split()[0],
        "casadi": ca.__version__, "numpy": np.__version__, "platform": platform.platform(),
        "compiler": compiled._compiler_identity(compiled._compiler() or "none"),
        "flags": " ".join(compiled._flags()), "repeats": repeats,
    }
    info["law"] = bench_law(model, repeats, rows)
    info["loop"] = bench_loop(model, repeats, rows)
    info["compile"] = bench_compile(model, rows)
    info["operations"] = bench_operations(model)
    print(f"closedchain compiled benchmark -- {info['cpu']}, {info['cores']} cores, "
          f"{info['compiler']}, flags {info['flags']}")
    block = None
    for row in rows:
        if row["block"].startswith("compile"):
            continue
        if row["block"] != block:
            block = row["block"]
            print(f"\n{block}\n" + "-" * 100)
            print(f"{'':78s} {'median':>10s} {'x faster':>10s}")
        ratio = row["ratio_vs_reference"]
        print(f"{row['name'][:78]:78s} {format_time(row['median_s']):>10s} "
              f"{(f'{ratio:.3g}' if ratio else row.get('note', '-')[:40]):>10s}")
    print("\ncompile (cold cache) and speed by flags\n" + "-" * 100)
    print(f"{'flags':22s} {'law compile':>12s} {'law in loop':>12s} {'loop compile':>13s} "
          f"{'1 s loop':>10s}")
    for r in info["compile"]:
        print(f"{r['flags']:22s} {format_time(r['law_compile_s']):>12s} "
              f"{format_time(r['law_in_loop_s']):>12s} {format_time(r['rollout_1001_compile_s']):>13s} "
              f"{format_time(r['rollout_1001_s']):>10s}")
    ops = info["operations"]
    law_count, bound = ops["law"], ops["bound"]
    print("\ncontrol law operation count (after CSE and the trig rewrite)\n" + "-" * 100)
    print(f"arithmetic {law_count['arithmetic']} (of which {law_count['division']} divisions), "
          f"transcendental {law_count['transcendental']}, logic/select {law_count['logic']}")
    print("by op: " + ", ".join(f"{k} {v}" for k, v in law_count["by_op"].items()
                                if k not in ("INPUT", "OUTPUT", "CONST")))
    print(f"without the trig rewrite: arithmetic {ops['law_without_trig_rewrite']['arithmetic']}, "
          f"transcendental {ops['law_without_trig_rewrite']['transcendental']}")
    print("measured ns/op: " + ", ".join(f"{k} {v:.3g}" for k, v in ops["cpu_ns_per_op"].items()))
    print(f"throughput time: arithmetic {bound['arithmetic_ns']:.0f} ns, division "
          f"{bound['division_ns']:.0f} ns, transcendental {bound['transcendental_ns']:.0f} ns; "
          f"lower bound (perfect overlap) {bound['lower_bound_ns']:.0f} ns, no-overlap estimate "
          f"{bound['serial_estimate_ns']:.0f} ns")
    print(f"agreement: law in loop {info['law']['agreement_in_loop_vs_reference']:.1e}, "
          f"1 s loop torques {info['loop']['agreement_torque_vs_reference']:.1e} (relative)")
    info["targets"] = targets(rows)
    print("\ntargets (issue; 2-core machine)\n" + "-" * 100)
    for target in info["targets"]:
        print(f"{'met   ' if target['met'] else 'MISSED'} {target['target']:62s} {target['measured']}")
    Path(args.out).write_text(json.dumps({"info": info, "rows": rows}, indent=2, default=float))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
