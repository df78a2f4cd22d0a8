"""The 3-D MuJoCo plant beside the 3-D reduced plant: step time and agreement, one run.

    .venv/bin/python benchmarks/bench_mujoco3d.py [--repeats 7] [--number 50]
                                                  [--duration 0.2] [--out FILE]

* Step time, two UR5s and two Pandas holding the 2 kg box of tests/_closed3d_states.py at
  rest (static torques, u = 0: the cost of a step does not depend on u): one 1 ms control
  period of ``step`` and one ``observe``, for ReducedPlant3D (CasADi RK4, 4 substeps,
  its VM) and MujocoPlant3D (10 RK4 steps of 1e-4 s, Newton), thread CPU medians.
* Engine states: at 2 closed-chain states per chain (two UR5s rigid/rigid, Panda rigid +
  UR5 point), MuJoCo 5 ms (10 equality time constants) after the state against
  ``constrained_dynamics_3d`` at MuJoCo's own state: largest misfit of q_ddot, the object's
  acceleration and the grasp wrenches relative to their largest magnitude; the same at
  the fresh state (the soft equalities' instantaneous deficit).
* Closed loop, two UR5s (the path and squeeze of tests/test_mujoco3d.py, 1 ms samples for
  ``--duration`` s): both plants under the same controller (on the model): largest
  difference of the centre of mass, rotation, internal wrench (at t = 0 and from the
  5th sample) and wrenches, and each plant's largest closure error.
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

from closedchain.control.controller3d import TrajectoryForceController3D  # noqa: E402
from closedchain.control.reference import ConstantForce  # noqa: E402
from closedchain.model.assembly3d import assemble_3d  # noqa: E402
from closedchain.model.closure3d import object_state_3d  # noqa: E402
from closedchain.model.dynamics3d import constrained_dynamics_3d  # noqa: E402
from closedchain.model.statics3d import static_torques_3d  # noqa: E402
from closedchain.simulation.mujoco3d import MujocoPlant3D  # noqa: E402
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d  # noqa: E402
from closedchain.trajectories3d import LineTurn3D  # noqa: E402

import _closed3d_states as cs  # noqa: E402

PERIOD = 1e-3


def step_times(robot, repeats, number) -> dict:
    mechanism = cs.pair(robot, robot)
    q0 = assemble_3d(mechanism, cs.NOMINAL, np.eye(3), [cs.SEEDS[robot]] * 2)
    tau = static_torques_3d(mechanism, q0)
    zero = np.zeros(mechanism.joint_count)
    row = {}
    for name, plant in (("reduced", ReducedPlant3D(mechanism)), ("mujoco", MujocoPlant3D(mechanism))):
        data = plant.reset(q0, tau)
        row[f"{name}_step_s"] = time_call(lambda: plant.step(data, zero, PERIOD), repeats, number).cpu
        row[f"{name}_observe_s"] = time_call(lambda: plant.observe(data), repeats, number).cpu
    return row


def engine_states() -> dict:
    out = {}
    for left, right, kinds in (("ur5", "ur5", ("rigid", "rigid")), ("panda", "ur5", ("rigid", "point"))):
        mechanism = cs.pair(left, right, kinds)
        plant = MujocoPlant3D(mechanism)
        worst = {"fresh_wrench": 0.0, "q_ddot": 0.0, "object_acceleration": 0.0, "wrench": 0.0}
        for state in cs.states(mechanism, (cs.SEEDS[left], cs.SEEDS[right]), 2, np.random.default_rng(21)):
            data = plant.reset(state.q, state.tau, q_dot=state.q_dot)
            start = np.concatenate(
                constrained_dynamics_3d(mechanism, state.q, state.q_dot, state.tau).wrenches
            )
            fresh = plant.observe(data).wrenches
            worst["fresh_wrench"] = max(
                worst["fresh_wrench"], np.abs(fresh - start).max() / np.abs(start).max()
            )
            plant.step(data, np.zeros(mechanism.joint_count), 5e-3)
            seen = plant.observe(data)
            q_ddot, acceleration = plant.accelerations(data)
            model = constrained_dynamics_3d(mechanism, seen.theta, seen.theta_dot, seen.torque)
            wrenches = np.concatenate(model.wrenches)
            for key, ours, theirs in (
                ("q_ddot", q_ddot, model.q_ddot),
                ("object_acceleration", acceleration, model.object_acceleration),
                ("wrench", seen.wrenches, wrenches),
            ):
                worst[key] = max(worst[key], np.abs(ours - theirs).max() / np.abs(theirs).max())
        out[f"{left}+{right} ({'/'.join(kinds)})"] = worst
    return out


def closed_loop(duration) -> dict:
    mechanism = cs.pair("ur5", "ur5")
    q0 = assemble_3d(mechanism, cs.NOMINAL, np.eye(3), [cs.SEEDS["ur5"]] * 2)
    com = np.asarray(object_state_3d(mechanism, q0).com)
    setpoint = np.array([-20.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    delta = np.array([5.0, 0.5, -0.5, 0.3, -0.3, 0.4])
    path = LineTurn3D(com + [0.005, -0.005, 0.005], com + [0.03, 0.0, 0.03], 0.5, (0.0, 0.0, 1.0), 0.1)
    controller = TrajectoryForceController3D(mechanism, path, force_setpoint=ConstantForce(tuple(setpoint)))
    tau0 = static_torques_3d(mechanism, q0, setpoint + delta)
    reduced, engine = (
        simulate_3d(plant, controller, q0=q0, tau0=tau0, duration=duration, control_period=PERIOD)
        for plant in (ReducedPlant3D(mechanism), MujocoPlant3D(mechanism))
    )
    internal = np.abs(engine.internal - reduced.internal).max(axis=1)
    return {
        "com_m": np.abs(engine.com - reduced.com).max(),
        "rotation": np.abs(engine.rotation - reduced.rotation).max(),
        "internal_t0_N": internal[0],
        "internal_after_5_N": internal[5:].max(),
        "wrench_after_5": np.abs(engine.wrenches - reduced.wrenches)[5:].max(),
        "wrench_scale": np.abs(reduced.wrenches).max(),
        "closure_reduced": reduced.closure_error.max(),
        "closure_mujoco": engine.closure_error.max(),
        "tracking_com_m": np.abs(reduced.com - reduced.com_desired)[-1].max(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=50)
    parser.add_argument("--duration", type=float, default=0.2)
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    info, results = machine_info(), {}
    table = []
    for robot in ("ur5", "panda"):
        row = results[f"two {robot}s"] = step_times(robot, args.repeats, args.number)
        table.append(
            (
                f"two {robot}s",
                *(
                    f"{1e3 * row[k]:.3f}"
                    for k in ("reduced_step_s", "mujoco_step_s", "reduced_observe_s", "mujoco_observe_s")
                ),
                f"{row['mujoco_step_s'] / row['reduced_step_s']:.2f}",
            )
        )
    print_table(
        "one 1 ms period (ms, thread CPU)",
        ("chain", "reduced step", "MuJoCo step", "reduced observe", "MuJoCo observe", "MuJoCo / reduced"),
        table,
    )
    results["engine_states"] = engine_states()
    print_table(
        "MuJoCo vs constrained_dynamics_3d (largest misfit / largest magnitude)",
        ("chain", "fresh wrench", "q_ddot", "object acc.", "wrench (5 ms on)"),
        [(k, *(f"{v:.1e}" for v in row.values())) for k, row in results["engine_states"].items()],
    )
    loop = results["closed_loop"] = closed_loop(args.duration)
    print_table(
        f"closed loop, two UR5s, {args.duration} s at 1 ms: MuJoCo vs reduced",
        ("quantity", "value"),
        [(k, f"{v:.2e}") for k, v in loop.items()],
    )
    finish(info, results, args.out)


if __name__ == "__main__":
    main()
