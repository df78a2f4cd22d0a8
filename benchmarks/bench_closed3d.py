"""3-D closed-chain dynamics, side by side in one run: closedchain's constrained dynamics
(``constrained_dynamics_3d``: arm-by-arm elimination of the KKT system, generated C) vs
Pinocchio's ``constraintDynamics`` on the same chain.

    .venv/bin/python benchmarks/bench_closed3d.py [--repeats 7] [--number 2000] [--out FILE]

For two Pandas and for two UR5s holding a 2 kg box with rigid grasps (the test layout,
``tests/_closed3d_states.py``), at one closure-consistent state: the graph's size (CasADi
SX instructions; arithmetic + transcendental operations after the compiled path's rewrite
``optimize``), the generated C's bytes, the compile time, and per evaluation (medians of
thread CPU time over ``--repeats``) the compiled C in a C loop over 256 states (CasADi
``map``: the cost inside a compiled law), the same C called from Python, and Pinocchio's
``constraintDynamics`` from Python (its C++ behind the binding; data, constraint data and
settings made once; no proximal regularisation) on the one tree of
``closedchain.simulation.pinocchio3d``. The ratio is own C loop / Pinocchio.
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
from closedchain.model import constrained_dynamics_3d  # noqa: E402
from closedchain.simulation import pinocchio3d  # noqa: E402

#: States per call of the mapped function (a C loop over evaluations).
BATCH = 256


def own(mechanism, state, repeats, number) -> dict:
    n = mechanism.joint_count
    q, q_dot, tau = (ca.SX.sym(k, n) for k in ("q", "q_dot", "tau"))
    motion = constrained_dynamics_3d(mechanism, q, q_dot, tau)
    function = ca.Function(
        "closed3d", [q, q_dot, tau], [motion.q_ddot, motion.object_acceleration, *motion.wrenches]
    )
    rewritten = optimize(function)
    mapped = rewritten.map("closed3d_map", "serial", BATCH, [], [])
    library = build_library([rewritten, mapped])
    generator = ca.CodeGenerator("bench", {"with_header": False})
    generator.add(rewritten)
    count = operation_count(rewritten)
    args = (state.q, state.q_dot, state.tau)
    batch = [np.tile(a, (BATCH, 1)) for a in args]
    fast, loop = library.fast[rewritten.name()], library.fast[mapped.name()]
    return {
        "instructions": function.n_instructions(),
        "ops": count["arithmetic"] + count["transcendental"],
        "code_bytes": len(generator.dump()),
        "compile_s": library.compile_seconds,
        "c_loop_s": time_call(lambda: loop(*batch), repeats, max(number // BATCH, 4)).cpu / BATCH,
        "compiled_s": time_call(lambda: fast(*args), repeats, number).cpu,
    }


def pinocchio(mechanism, state, repeats, number) -> float:
    import pinocchio as pin

    robot = pinocchio3d.pinocchio_model_3d(mechanism)
    constraints = pinocchio3d.grasp_constraints_3d(robot, mechanism)
    data = robot.createData()
    datas = pin.StdVec_RigidConstraintData()
    for constraint in constraints:
        datas.append(constraint.createData())
    pin.initConstraintDynamics(robot, data, constraints, datas)
    settings = pin.ProximalSettings(1e-14, 0.0, 1)
    q, v = pinocchio3d.pinocchio_state_3d(mechanism, state.q, state.q_dot)
    tau = np.concatenate([state.tau, np.zeros(6)])
    return time_call(
        lambda: pin.constraintDynamics(robot, data, q, v, tau, constraints, datas, settings), repeats, number
    ).cpu


def main() -> None:
    import _closed3d_states as cs

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=2000)
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info, results, table = machine_info(), {}, []
    for robot in ("panda", "ur5"):
        try:
            mechanism = cs.pair(robot, robot)
        except Exception as error:  # example-robot-data missing
            print(f"{robot}: skipped ({type(error).__name__}: {error})")
            continue
        state = cs.states(mechanism, (cs.SEEDS[robot],) * 2, 1, np.random.default_rng(0))[0]
        row = own(mechanism, state, args.repeats, args.number)
        try:
            row["pinocchio_s"] = pinocchio(mechanism, state, args.repeats, args.number)
        except ImportError as error:
            print(f"{robot}: pinocchio skipped ({error})")
        results[robot] = row
        base = row.get("pinocchio_s")
        table.append(
            (
                f"two {robot}s",
                row["instructions"],
                row["ops"],
                row["code_bytes"],
                f"{row['compile_s']:.1f}",
                f"{1e6 * row['c_loop_s']:.2f}",
                f"{1e6 * row['compiled_s']:.2f}",
                f"{1e6 * base:.2f}" if base else "-",
                f"{row['c_loop_s'] / base:.2f}" if base else "-",
            )
        )
    print_table(
        "constrained dynamics of the 3-D chain: thread CPU medians per evaluation",
        (
            "chain",
            "SX instr",
            "ops (rewritten)",
            "C bytes",
            "compile s",
            "C loop us",
            "from Python us",
            "pinocchio us",
            "C loop / pinocchio",
        ),
        table,
    )
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
