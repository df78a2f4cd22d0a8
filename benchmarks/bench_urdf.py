"""URDF arm dynamics, side by side in one run: closedchain's own spatial algebra
(``closedchain.model.urdf``: Featherstone RNEA/CRBA) vs adam-robotics vs Pinocchio.

    .venv/bin/python benchmarks/bench_urdf.py [--repeats 7] [--number 2000] [--out FILE]

For the Franka Panda (panda_link0 -> panda_hand, fingers locked) and the UR5 (base_link ->
tool0) of example-robot-data, per quantity (M(q), h(q, v), the tip's world-aligned
Jacobian J(q), the drift J_dot(q, v) v, and all four in one function): the graph's size
(CasADi SX instructions as built; arithmetic + transcendental operations after the
compiled path's rewrite ``optimize``), the generated C (bytes of CasADi's code generator
for the rewritten function), and the time per evaluation, medians of thread CPU time
over ``--repeats``: the compiled C (``build_library``, -O2 -march=native) in a C loop over
256 states (CasADi ``map``, no Python in between: the cost inside a compiled law), the
same C called from Python one state at a time (the generated CPython extension,
``--number`` calls), and CasADi's VM from Python; Pinocchio's ``crba``,
``nle``, ``computeJointJacobians`` + ``getFrameJacobian`` and ``forwardKinematics`` +
``getFrameClassicalAcceleration`` (LOCAL_WORLD_ALIGNED) on the same file. Ratios are
against Pinocchio's call of the same quantity from Python (its C++ behind the Python
binding: each call pays the binding's overhead, as the compiled extension's column does),
measured in the same run, and between adam and own in the C loop (timed alternately,
``--rounds`` times, median of the ratios: the comparison to trust on a loaded machine).
adam is built as in the tests (``tests/_adam_reference.py``: the fixed-base block of its
floating-base functions). A library that is missing is reported, not fatal.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))

from common import finish, machine_info, print_table, time_call  # noqa: E402

from closedchain.control.compiled import build_library, operation_count, optimize  # noqa: E402
from closedchain.model import urdf  # noqa: E402

QUANTITIES = ("M", "h", "J", "Jdot_v", "all")


def own_functions(arm) -> dict:
    q, v = ca.SX.sym("q", arm.n_joints), ca.SX.sym("v", arm.n_joints)
    outputs = {
        "M": urdf.mass_matrix(arm, q),
        "h": urdf.bias_forces(arm, q, v),
        "J": urdf.tip_jacobian(arm, q),
        "Jdot_v": urdf.tip_drift(arm, q, v),
    }
    return _functions("own", q, v, outputs)


def adam_functions(arm) -> dict:
    from _adam_reference import AdamArm

    adam = AdamArm(arm)
    q, v = ca.SX.sym("q", arm.n_joints), ca.SX.sym("v", arm.n_joints)
    outputs = {
        "M": adam.mass_matrix(q),
        "h": adam.bias(q, v),
        "J": adam.jacobian(q),
        "Jdot_v": adam.drift(q, v),
    }
    return _functions("adam", q, v, outputs)


def _functions(prefix, q, v, outputs) -> dict:
    inputs = {"M": [q], "h": [q, v], "J": [q], "Jdot_v": [q, v]}
    functions = {name: ca.Function(f"{prefix}_{name}", inputs[name], [outputs[name]]) for name in outputs}
    functions["all"] = ca.Function(f"{prefix}_all", [q, v], list(outputs.values()))
    return functions


#: States per call of the mapped functions (C loop over evaluations: no Python overhead).
BATCH = 256


def measure(functions: dict, q, v, repeats, number) -> dict:
    """Size and speed of each function (see the module docstring)."""
    rewritten = {name: optimize(f) for name, f in functions.items()}
    mapped = {name: f.map(f"{f.name()}_map", "serial", BATCH, [], []) for name, f in rewritten.items()}
    library = build_library([*rewritten.values(), *mapped.values()])
    rng = np.random.default_rng(1)
    batch = [rng.uniform(-1.0, 1.0, (BATCH, len(q))) for _ in range(2)]
    rows = {}
    for name, function in functions.items():
        fast = library.fast[rewritten[name].name()]
        loop = library.fast[mapped[name].name()]
        args = (q,) if function.n_in() == 1 else (q, v)
        batch_args = batch[: function.n_in()]
        generator = ca.CodeGenerator("bench", {"with_header": False})
        generator.add(rewritten[name])
        count = operation_count(rewritten[name])
        rows[name] = {
            "instructions": function.n_instructions(),
            "ops": count["arithmetic"] + count["transcendental"],
            "code_bytes": len(generator.dump()),
            "compiled_s": time_call(lambda: fast(*args), repeats, number).cpu,
            "c_loop_s": time_call(lambda: loop(*batch_args), repeats, max(number // BATCH, 4)).cpu / BATCH,
            "vm_s": time_call(lambda: function(*args), repeats, max(number // 20, 10)).cpu,
            "loop": lambda loop=loop, batch_args=batch_args: loop(*batch_args),
        }
    rows["compile_s"] = library.compile_seconds
    return rows


def alternate(rows, rounds) -> None:
    """adam / own in the C loop, timed alternately ``rounds`` times (each 3 x 8 batches):
    the median of the per-round ratios survives a loaded machine (``ratio_to_own``)."""
    for quantity in QUANTITIES:
        ratios = []
        for _ in range(rounds):
            own = time_call(rows["own"][quantity]["loop"], 3, 8).cpu
            adam = time_call(rows["adam"][quantity]["loop"], 3, 8).cpu
            ratios.append(adam / own)
        rows["adam"][quantity]["ratio_to_own"] = float(np.median(ratios))
        rows["adam"][quantity]["ratio_p10_p90"] = [
            float(np.percentile(ratios, 10)),
            float(np.percentile(ratios, 90)),
        ]


def pinocchio_times(arm, q, v, repeats, number) -> dict:
    import pinocchio as pin

    from closedchain.simulation.pinocchio3d import reduced_arm_model

    model = reduced_arm_model(arm)
    data, frame, zero = model.createData(), model.getFrameId(arm.tip_link), np.zeros_like(v)
    world = pin.LOCAL_WORLD_ALIGNED

    def jacobian():
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, frame)
        return pin.getFrameJacobian(model, data, frame, world)

    def drift():
        pin.forwardKinematics(model, data, q, v, zero)
        pin.updateFramePlacement(model, data, frame)
        return pin.getFrameClassicalAcceleration(model, data, frame, world)

    def all_four():
        pin.crba(model, data, q)
        pin.nle(model, data, q, v)
        jacobian()
        drift()

    calls = {
        "M": lambda: pin.crba(model, data, q),
        "h": lambda: pin.nle(model, data, q, v),
        "J": jacobian,
        "Jdot_v": drift,
        "all": all_four,
    }
    return {name: time_call(call, repeats, number).cpu for name, call in calls.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=2000)
    parser.add_argument(
        "--rounds", type=int, default=15, help="alternating own / adam C-loop timings per quantity"
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info = machine_info()
    results = {}
    for label, make in (("panda", urdf.panda_arm), ("ur5", urdf.ur5_arm)):
        try:
            arm = make()
        except Exception as error:  # example-robot-data missing
            print(f"{label}: skipped ({type(error).__name__}: {error})")
            continue
        rng = np.random.default_rng(0)
        q, v = rng.uniform(-1.0, 1.0, arm.n_joints), rng.uniform(-1.0, 1.0, arm.n_joints)
        rows = {"own": measure(own_functions(arm), q, v, args.repeats, args.number)}
        for name, run in (
            ("adam", lambda: measure(adam_functions(arm), q, v, args.repeats, args.number)),
            ("pinocchio", lambda: pinocchio_times(arm, q, v, args.repeats, args.number)),
        ):
            try:
                rows[name] = run()
            except ImportError as error:
                print(f"{label}: {name} skipped ({error})")
        if "adam" in rows:
            alternate(rows, args.rounds)
        results[label] = {
            impl: {
                name: {k: x for k, x in r.items() if k != "loop"} if isinstance(r, dict) else r
                for name, r in row.items()
            }
            for impl, row in rows.items()
        }
        pin = rows.get("pinocchio", {})
        table = []
        for quantity in QUANTITIES:
            for impl in ("own", "adam"):
                if impl not in rows:
                    continue
                r = rows[impl][quantity]
                base = pin.get(quantity)
                table.append(
                    (
                        f"{quantity} {impl}",
                        r["instructions"],
                        r["ops"],
                        r["code_bytes"],
                        f"{1e6 * r['c_loop_s']:.3f}",
                        f"{r.get('ratio_to_own', 1.0):.2f}",
                        f"{1e6 * r['compiled_s']:.2f}",
                        f"{r['compiled_s'] / base:.2f}" if base else "-",
                        f"{1e6 * r['vm_s']:.1f}",
                    )
                )
            if quantity in pin:
                table.append(
                    (f"{quantity} pinocchio", "-", "-", "-", "-", "-", f"{1e6 * pin[quantity]:.2f}", "1", "-")
                )
        print_table(
            f"{label} ({arm.n_joints} joints): thread CPU medians per evaluation",
            (
                "quantity / implementation",
                "SX instr",
                "ops (rewritten)",
                "C bytes",
                "C loop us",
                "x own (alt.)",
                "from Python us",
                "x pinocchio",
                "VM us",
            ),
            table,
        )
        print(
            "compile s: "
            + ", ".join(f"{impl} {rows[impl]['compile_s']:.1f}" for impl in ("own", "adam") if impl in rows)
        )
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
