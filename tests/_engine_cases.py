"""Shared by the engine plants' tests (test_mujoco_plant.py, test_pinocchio_plant.py): the
open-loop runs of every case of ``_mechanisms.CASES`` on a plant, from rest at the case's
chart point, under a fixed torque rate."""

from __future__ import annotations

import numpy as np

from _mechanisms import CASES

from closedchain.errors import ParameterError
from closedchain.model.closure import Chart
from closedchain.model.internal import check_internal_definition
from closedchain.model.statics import static_torques

#: Torque-rate scale per case for the open-loop runs (1 = a gravity torque per 0.1 s):
#: smaller where the chain is small or the trunk heavy, so 100 ms moves the object by
#: ~1 % of the reach, far from any singular pose.
RATE_FACTOR = {"three_finger_disc": 0.1, "biped_stance": 0.3}
OPEN_LOOP_STEPS = 100  # 1 ms periods
LIMIT = 1e4  # N m: no torque saturates in the open-loop runs


def wrap(angle):
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def definition(mechanism) -> str:
    """'paper' where it applies (grasps of one kind), else 'virtual_linkage'."""
    try:
        check_internal_definition(mechanism, "paper")
        return "paper"
    except ParameterError:
        return "virtual_linkage"


def start_at(mech, name: str):
    """(mechanism, q, pose, tau): at rest at the case's chart point; tau the static torques
    of ``mech`` (the plant's own mechanism, link-mass floor included) with internal
    coordinates 1 N (N m)."""
    q, pose = (np.array(v, dtype=float) for v in Chart(mech).configuration(CASES[name][1]))
    tau = static_torques(mech, q, pose, np.ones(mech.internal_count), definition(mech))
    return mech, q, pose, tau


def torque_rate(name: str, mech) -> np.ndarray:
    """A fixed torque rate u (n_q,) N m/s, seeded per case."""
    length = np.mean([link.length for arm in mech.arms for link in arm.links])
    total = mech.object.mass + sum(link.mass for arm in mech.arms for link in arm.links)
    scale = RATE_FACTOR.get(name, 1.0) * mech.gravity * total * length / mech.joint_count / 0.1
    rng = np.random.default_rng(sorted(CASES).index(name))
    return scale * rng.standard_normal(mech.joint_count)


def run(plant, q, pose, tau, u, steps=OPEN_LOOP_STEPS):
    """The plant's observations over ``steps`` 1 ms periods from reset(q, pose, tau)."""
    data = plant.reset(q, pose, tau)
    seen = [plant.observe(data)]
    for _ in range(steps):
        plant.step(data, u, 1e-3)
        seen.append(plant.observe(data))
    return seen
