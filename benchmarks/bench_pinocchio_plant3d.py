"""The 3-D Pinocchio plant (``PinocchioPlant3D``) beside the reduced plant
(``ReducedPlant3D``), side by side in one run: time per 1 ms control period and agreement.

    .venv/bin/python benchmarks/bench_pinocchio_plant3d.py [--repeats 5] [--number 50]
        [--closed-loop] [--out FILE]

Chains: two UR5s, two Pandas (rigid grasps) and a Panda (rigid) + UR5 (point) holding
the 2 kg box of ``tests/_closed3d_states.py``. Per chain, at one closure-consistent state:

* thread-CPU medians of one ``step`` of 1 ms (4 RK4 substeps each: 16 accelerations),
  Pinocchio plant (Python loop over ``constraintDynamics``) and reduced plant (one
  compiled CasADi function of the model's equations), and of one ``constraintDynamics``
  call (the Pinocchio plant's floor: 16 of them per step);
* agreement after 100 ms of a held random torque rate (+-100 N m/s) from the state with
  its rates: the largest difference of the joints (rad), centre of mass (m), rotation,
  grasp wrenches (N, N m), and each plant's closure error.

``--closed-loop`` adds the two-UR5 closed loop of ``tests/test_control3d.py`` (80 ms,
0.5 ms period) on both plants: pose, chart, internal wrench and closure differences.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))

from common import finish, machine_info, print_table, time_call  # noqa: E402

from closedchain.simulation.pinocchio_plant3d import PinocchioPlant3D  # noqa: E402
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d  # noqa: E402

CHAINS = {
    "two ur5s": ("ur5", "ur5", ("rigid", "rigid")),
    "two pandas": ("panda", "panda", ("rigid", "rigid")),
    "panda rigid + ur5 point": ("panda", "ur5", ("rigid", "point")),
}
PERIOD = 1e-3


def chain_row(mechanism, state, repeats, number) -> dict:
    n = mechanism.joint_count
    reduced, engine = ReducedPlant3D(mechanism), PinocchioPlant3D(mechanism)
    data_r, data_e = reduced.reset(state.q, state.tau), engine.reset(state.q, state.tau)
    zero = np.zeros(n)
    row = {
        "pinocchio_step_s": time_call(lambda: engine.step(data_e, zero, PERIOD), repeats, number).cpu,
        "reduced_step_s": time_call(lambda: reduced.step(data_r, zero, PERIOD), repeats, number).cpu,
    }
    data_e = engine.reset(state.q, state.tau, q_dot=state.q_dot)
    row["constraint_dynamics_s"] = time_call(
        lambda: engine._acceleration(data_e, data_e.q, data_e.v, state.tau), repeats, 20 * number
    ).cpu
    rate = np.random.default_rng(2).uniform(-100.0, 100.0, n)
    data_r = reduced.reset(state.q, state.tau)
    data_r.state[n:] = state.q_dot
    for _ in range(100):
        reduced.step(data_r, rate, PERIOD)
        engine.step(data_e, rate, PERIOD)
    a, b = reduced.observe(data_r), engine.observe(data_e)
    for key in ("theta", "com", "rotation", "wrenches"):
        row[f"diff_{key}"] = float(np.abs(getattr(a, key) - getattr(b, key)).max())
    row["closure_reduced"], row["closure_pinocchio"] = a.closure_error, b.closure_error
    return row


def closed_loop() -> dict:
    import test_control3d as tc
    from closedchain.control.controller3d import TrajectoryForceController3D
    from closedchain.control.reference import ConstantForce
    from closedchain.model.statics3d import static_torques_3d

    controller = TrajectoryForceController3D(
        tc.MECH, tc.TRAJECTORY, force_setpoint=ConstantForce(tuple(tc.SETPOINT))
    )
    tau0 = static_torques_3d(tc.MECH, tc.Q0, tc.SETPOINT + tc.DELTA)
    reduced, engine = (
        simulate_3d(plant, controller, q0=tc.Q0, tau0=tau0, duration=tc.DURATION, control_period=tc.H)
        for plant in (ReducedPlant3D(tc.MECH), PinocchioPlant3D(tc.MECH))
    )
    out = {
        f"diff_{k}": float(np.abs(getattr(reduced, k) - getattr(engine, k)).max())
        for k in ("com", "chart", "internal", "wrenches")
    }
    out["closure_reduced"] = float(reduced.closure_error.max())
    out["closure_pinocchio"] = float(engine.closure_error.max())
    return out


def main() -> None:
    import _closed3d_states as cs

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--number", type=int, default=50)
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info, results, timing, agreement = machine_info(), {}, [], []
    for name, (left, right, kinds) in CHAINS.items():
        mechanism = cs.pair(left, right, kinds)
        state = cs.states(mechanism, (cs.SEEDS[left], cs.SEEDS[right]), 1, np.random.default_rng(0))[0]
        row = results[name] = chain_row(mechanism, state, args.repeats, args.number)
        timing.append(
            (
                name,
                f"{1e3 * row['pinocchio_step_s']:.3f}",
                f"{1e3 * row['reduced_step_s']:.3f}",
                f"{row['pinocchio_step_s'] / row['reduced_step_s']:.2f}",
                f"{1e6 * row['constraint_dynamics_s']:.1f}",
            )
        )
        agreement.append(
            (
                name,
                *(
                    f"{row[k]:.1e}"
                    for k in (
                        "diff_theta",
                        "diff_com",
                        "diff_rotation",
                        "diff_wrenches",
                        "closure_reduced",
                        "closure_pinocchio",
                    )
                ),
            )
        )
    print_table(
        "one 1 ms step (4 RK4 substeps), thread CPU medians",
        ("chain", "pinocchio ms", "reduced ms", "ratio", "constraintDynamics us"),
        timing,
    )
    print_table(
        "open loop, 100 ms of a held random torque rate: largest differences",
        ("chain", "joints rad", "com m", "rotation", "wrenches", "closure reduced", "closure pinocchio"),
        agreement,
    )
    if args.closed_loop:
        results["closed_loop_ur5"] = loop = closed_loop()
        print_table(
            "closed loop, two UR5s, 80 ms (tests/test_control3d.py)",
            ("quantity", "value"),
            [(k, f"{v:.1e}") for k, v in loop.items()],
        )
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
