"""Two Pandas and a box, the compiled 3-D law inside a compiled loop (issue 10, Numbers):
per control period side by side with one Pinocchio ``constraintDynamics`` call on the same
chain, the Python loop, and 1 s at 1 kHz against the MuJoCo plant doing the same second.

    .venv/bin/python benchmarks/bench_compiled3d.py [--robot panda|ur5] [--substeps 4]
                                                    [--repeats 5] [--cache DIR] [--out FILE]

The chain is the tests' layout (``tests/_closed3d_states.py``: 2 kg box, rigid grasps;
Pandas with self-motion outputs left/right.panda_joint7 held at their start angles), the
task a 2-3 cm move with a 0.1 rad turn in 0.5 s, then a hold; the plant
:class:`ReducedPlant3D` (``--substeps`` RK4 steps per period, default 4, its default;
Baumgarte closure), h = 1 ms.

* build (a fresh cache folder, ``--cache`` to reuse one): seconds to derive the step's
  graph (the controller's linearization, the law, the plant's period), to generate C and
  compile it (``Library.compile_seconds``, wall; and the compiler's CPU seconds), the C
  file's bytes, and the load in a NEW
  process of the same description (``model_cache`` "library": no graph is built);
* per period (thread CPU medians over ``--repeats``): the compiled rollout of 1 s (1001
  periods in one C call) divided by 1001, and the functions the step calls (the law; the
  plant's right-hand side, called 4 x substeps times; the observation), each called once
  from Python (~1 us of call overhead); one ``pin.constraintDynamics`` on the same chain
  (``bench_closed3d.pinocchio``: data made once, no proximal regularisation); the Python
  loop ``simulate_3d`` (controller and plant evaluated by CasADi's VM per sample);
* 1 s at 1 kHz: the compiled closed loop (``CompiledClosedLoop3D.simulate``, reference
  table cached) vs ``MujocoPlant3D`` (``closedchain.simulation.mujoco3d``, where present:
  1000 periods of held u = 0 at its default 0.1 ms RK4 step, plant only, no controller).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT.parent / "tests"))

from common import finish, machine_info, print_table, time_call  # noqa: E402

H, DURATION, PYTHON_SECONDS = 1e-3, 1.0, 0.05
SETPOINT = (-20.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def case(robot: str, substeps: int = 4):
    """(plant, controller, q0, tau0) of the benchmark's chain (module docstring)."""
    import _closed3d_states as cs
    from closedchain.control.controller3d import TrajectoryForceController3D
    from closedchain.control.reference import ConstantForce
    from closedchain.model import object_state_3d
    from closedchain.model.assembly3d import assemble_3d
    from closedchain.model.statics3d import static_torques_3d
    from closedchain.simulation.plant3d import ReducedPlant3D
    from closedchain.trajectories3d import LineTurn3D

    mech = cs.pair(robot, robot)
    q0 = assemble_3d(mech, cs.NOMINAL, np.eye(3), [cs.SEEDS[robot]] * 2)
    com0 = np.asarray(object_state_3d(mech, q0).com)
    path = LineTurn3D(com0, com0 + [0.02, 0.0, 0.03], 0.5, (0.0, 0.0, 1.0), 0.1)
    joints = tuple(f"{side}.panda_joint7" for side in ("left", "right")) if robot == "panda" else ()
    motion = [q0[mech.joint_names.index(j)] for j in joints] if joints else None
    controller = TrajectoryForceController3D(
        mech, path, force_setpoint=ConstantForce(SETPOINT), self_motion=joints, self_motion_setpoint=motion
    )
    return (
        ReducedPlant3D(mech, substeps=substeps),
        controller,
        q0,
        static_torques_3d(mech, q0, np.array(SETPOINT)),
    )


def load_only(robot: str, substeps: int) -> None:
    """The second process: build the description, find the compiled loop by its key."""
    from closedchain.simulation.compiled_loop3d import CompiledClosedLoop3D

    start = time.perf_counter()
    plant, controller, _, _ = case(robot, substeps)
    described = time.perf_counter()
    loop = CompiledClosedLoop3D(plant, controller, H)
    print(
        json.dumps(
            {
                "describe_s": described - start,
                "load_s": time.perf_counter() - described,
                "model_cache": loop.library.model_cache,
                "kind": loop.library.kind,
            }
        )
    )


def second_process(robot: str, substeps: int, cache: str) -> dict:
    env = dict(os.environ, CLOSEDCHAIN_CACHE_DIR=cache)
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, __file__, "--robot", robot, "--substeps", str(substeps), "--load-only"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    row = json.loads(out.strip().splitlines()[-1])
    row["process_s"] = time.perf_counter() - start
    return row


def mujoco_second(plant, q0, tau0) -> float | None:
    try:
        from closedchain.simulation.mujoco3d import MujocoPlant3D
    except ImportError as error:
        print(f"MuJoCo plant skipped: closedchain.simulation.mujoco3d not here ({error})")
        return None
    engine = MujocoPlant3D(plant.model)
    u = np.zeros(plant.model.joint_count)

    def second():
        data = engine.reset(q0, tau0)
        for _ in range(int(round(DURATION / H))):
            engine.step(data, u, H)

    return time_call(second, 1, 1).cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=("panda", "ur5"), default="panda")
    parser.add_argument("--substeps", type=int, default=4, help="RK4 steps per period")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cache", default=None, help="cache folder (default: a fresh one)")
    parser.add_argument("--load-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, default=None, help="also write the numbers (JSON)")
    args = parser.parse_args()
    if args.load_only:
        load_only(args.robot, args.substeps)
        return
    cache = args.cache or tempfile.mkdtemp(prefix="closedchain-bench3d-")
    os.environ["CLOSEDCHAIN_CACHE_DIR"] = cache
    from bench_closed3d import pinocchio
    from closedchain.simulation.compiled_loop3d import CompiledClosedLoop3D
    from closedchain.simulation.plant3d import simulate_3d

    info = machine_info()
    start, children = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    plant, controller, q0, tau0 = case(args.robot, args.substeps)
    loop = CompiledClosedLoop3D(plant, controller, H)
    build_s = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    library = loop.library
    row = {
        "robot": args.robot,
        "kind": library.kind,
        "model_cache": library.model_cache,
        "flags": list(library.flags),
        "build_s": build_s,
        "compile_s": library.compile_seconds,
        "compiler_cpu_s": after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime,
        "derive_s": build_s - library.compile_seconds,
        "c_bytes": library.path.with_suffix(".c").stat().st_size if library.path else 0,
    }
    row.update({f"second_{k}": v for k, v in second_process(args.robot, args.substeps, cache).items()})
    samples = int(round(DURATION / H)) + 1
    references = loop.table(samples).vector
    x0 = np.concatenate([q0, np.zeros(q0.size), tau0])
    rollout = time_call(lambda: loop.rollout(x0, references), args.repeats)
    row["step_s"] = rollout.cpu / samples
    fast, n, reference = library.fast, q0.size, references[0]
    for name, call in (
        ("law", lambda: fast["law"](x0, reference)),
        ("derivative", lambda: fast["derivative"](x0[: 2 * n], x0[2 * n :])),
        ("observe", lambda: fast["observe"](x0)),
    ):
        row[f"{name}_s"] = time_call(call, args.repeats, 2000).cpu
    row["second_compiled_s"] = time_call(
        lambda: loop.simulate(q0=q0, tau0=tau0, duration=DURATION), args.repeats
    ).cpu
    import _closed3d_states as cs

    state = cs.states(plant.model, (cs.SEEDS[args.robot],) * 2, 1, np.random.default_rng(0))[0]
    row["pinocchio_s"] = pinocchio(plant.model, state, args.repeats, 2000)
    python = time_call(
        lambda: simulate_3d(plant, controller, q0=q0, tau0=tau0, duration=PYTHON_SECONDS, control_period=H), 1
    )
    row["python_step_s"] = python.cpu / (int(round(PYTHON_SECONDS / H)) + 1)
    row["second_mujoco_s"] = mujoco_second(plant, q0, tau0)
    us = lambda s: f"{1e6 * s:.1f}"  # noqa: E731
    print_table(
        f"two {args.robot}s: one control period (thread CPU medians)",
        ("loop", "us / period", "/ pinocchio", "/ 100 us budget"),
        [
            (
                f"compiled (law + {args.substeps} RK4 substeps, in C)",
                us(row["step_s"]),
                f"{row['step_s'] / row['pinocchio_s']:.2f}",
                f"{row['step_s'] / 1e-4:.2f}",
            ),
            *[
                (
                    f"  its {name}, one call from Python",
                    us(row[f"{name}_s"]),
                    f"{row[f'{name}_s'] / row['pinocchio_s']:.2f}",
                    "-",
                )
                for name in ("law", "derivative", "observe")
            ],
            ("pin.constraintDynamics, one call", us(row["pinocchio_s"]), "1.00", "-"),
            (
                "Python: controller + ReducedPlant3D",
                us(row["python_step_s"]),
                f"{row['python_step_s'] / row['pinocchio_s']:.0f}",
                f"{row['python_step_s'] / 1e-4:.0f}",
            ),
        ],
    )
    mj = row["second_mujoco_s"]
    print_table(
        "1 s at 1 kHz",
        ("run", "s", "/ compiled"),
        [
            ("compiled closed loop", f"{row['second_compiled_s']:.4f}", "1.00"),
            (
                "MuJoCo plant alone",
                f"{mj:.4f}" if mj else "-",
                f"{mj / row['second_compiled_s']:.1f}" if mj else "-",
            ),
        ],
    )
    print_table(
        "build",
        ("step", "value"),
        [
            ("derive the graphs (s)", f"{row['derive_s']:.1f}"),
            ("generate C + compile (s)", f"{row['compile_s']:.1f}"),
            ("  the compiler's CPU (s)", f"{row['compiler_cpu_s']:.1f}"),
            ("flags", " ".join(row["flags"])),
            ("C bytes", row["c_bytes"]),
            ("new process: describe (s)", f"{row['second_describe_s']:.2f}"),
            ("new process: load by model key (s)", f"{row['second_load_s']:.3f}"),
            ("new process: model_cache", row["second_model_cache"]),
        ],
    )
    finish(info, row, args.out)


if __name__ == "__main__":
    main()
