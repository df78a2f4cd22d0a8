"""The 3-D chain's linearizing law: graph sizes and build times, side by side with the
constrained dynamics it differentiates, for two Pandas and two UR5s.

    .venv/bin/python benchmarks/bench_control3d.py [--repeats 7] [--number 200] [--compile]
                                                   [--out FILE]

Per chain (the test layout, ``tests/_closed3d_states.py``; Pandas with self-motion outputs
left/right.panda_joint7): wall-clock seconds to build the symbolic f, g, h
(``ExtendedSystem3D.dynamics``), to derive the Lie derivatives (``io_linearize``) and to
make the law's CasADi function (Phi, b, z; common-subexpression elimination), its SX
instruction count, its operations after the compiled path's rewrite ``optimize`` and those
of the constrained dynamics alone (the ratio is the cost of three Lie derivatives), and
the thread CPU median of one evaluation of the law's function from Python (CasADi's
virtual machine through its buffer API: inputs bound once, no conversions) and of the
dynamics' function alike. With
``--compile``: the law compiled to C (seconds to generate and compile, one call from
Python).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))

from common import finish, machine_info, print_table, time_call  # noqa: E402

from closedchain.control.compiled import build_library, operation_count, optimize  # noqa: E402
from closedchain.control.lie import io_linearize  # noqa: E402
from closedchain.control.outputs3d import ExtendedSystem3D  # noqa: E402
from closedchain.model.dynamics3d import dynamics_function  # noqa: E402

SELF_MOTION = {"panda": ("left.panda_joint7", "right.panda_joint7"), "ur5": ()}


def buffered(function, *args):
    """A callable that evaluates ``function`` at ``args`` (numpy) in CasADi's virtual
    machine, the arguments and results bound once (``Function.buffer``)."""
    inputs = [np.ascontiguousarray(a, dtype=float) for a in args]
    outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
    buffer, trigger = function.buffer()
    for i, array in enumerate(inputs):
        buffer.set_arg(i, memoryview(array))
    for i, array in enumerate(outputs):
        buffer.set_res(i, memoryview(array))
    return lambda: (trigger(), buffer, inputs, outputs, function)  # all kept alive


def ops(function) -> int:
    count = operation_count(optimize(function))
    return count["arithmetic"] + count["transcendental"]


def measure(robot, repeats, number, compile_c) -> dict:
    import _closed3d_states as cs

    mechanism = cs.pair(robot, robot)
    state = cs.states(mechanism, (cs.SEEDS[robot],) * 2, 1, np.random.default_rng(0))[0]
    x_value = np.concatenate([state.q, state.q_dot, state.tau])
    start = time.perf_counter()
    system = ExtendedSystem3D(mechanism, SELF_MOTION[robot])
    x = ca.SX.sym("x", system.layout.size)
    f, g, h = system.dynamics(x)
    graph_s = time.perf_counter() - start
    start = time.perf_counter()
    derived = io_linearize(f, g, h, x)
    lie_s = time.perf_counter() - start
    start = time.perf_counter()
    law = ca.Function("law3d", [x], [derived.Phi, derived.drift, derived.normal_coordinates], {"cse": True})
    function_s = time.perf_counter() - start
    dynamics = dynamics_function(mechanism)
    run_law = buffered(law, x_value)
    run_dynamics = buffered(dynamics, state.q, state.q_dot, state.tau)
    row = {
        "degrees": derived.relative_degrees,
        "graph_s": graph_s,
        "lie_s": lie_s,
        "function_s": function_s,
        "instructions": law.n_instructions(),
        "ops": ops(law),
        "dynamics_instructions": dynamics.n_instructions(),
        "dynamics_ops": ops(dynamics),
        "law_vm_s": time_call(run_law, repeats, number).cpu,
        "dynamics_vm_s": time_call(run_dynamics, repeats, number).cpu,
    }
    if compile_c:
        rewritten = optimize(law)
        start = time.perf_counter()
        library = build_library([rewritten], backend="c")
        row["compile_s"] = time.perf_counter() - start
        compiled = library.fast[rewritten.name()]
        row["law_c_s"] = time_call(lambda: compiled(x_value), repeats, 10 * number).cpu
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=200)
    parser.add_argument("--compile", action="store_true", help="also compile the law to C")
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info, results, table = machine_info(), {}, []
    for robot in ("ur5", "panda"):
        try:
            row = measure(robot, args.repeats, args.number, args.compile)
        except ImportError as error:  # example-robot-data missing
            print(f"{robot}: skipped ({error})")
            continue
        results[robot] = row
        table.append(
            (
                f"two {robot}s",
                "".join(map(str, row["degrees"])),
                f"{row['graph_s']:.2f}",
                f"{row['lie_s']:.2f}",
                f"{row['function_s']:.2f}",
                row["instructions"],
                row["ops"],
                row["dynamics_ops"],
                f"{row['ops'] / row['dynamics_ops']:.2f}",
                f"{1e6 * row['law_vm_s']:.0f}",
                f"{1e6 * row['dynamics_vm_s']:.0f}",
                f"{row['compile_s']:.1f}" if "compile_s" in row else "-",
                f"{1e6 * row['law_c_s']:.1f}" if "law_c_s" in row else "-",
            )
        )
    print_table(
        "3-D linearizing law (Phi, b, z) vs the constrained dynamics",
        (
            "chain",
            "rel. degrees",
            "f,g,h s",
            "Lie s",
            "Function s",
            "law SX instr",
            "law ops",
            "dynamics ops",
            "ratio",
            "law VM us",
            "dynamics VM us",
            "compile s",
            "law C us",
        ),
        table,
    )
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
