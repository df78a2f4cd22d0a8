"""The reference loop's rows and held commands (private: :func:`~.simulate.simulate` is the API).

The names of the :class:`~.result.SimulationResult` fields :func:`~.simulate.simulate`
records each control sample (:data:`_FIELDS`), their rows stacked into the result's
arrays (:func:`_stack`: an empty run keeps its column counts) and one held command applied
to the plant (:func:`_apply`: a torque rate u, N m/s, or a torque, N m, that replaces the
torque state, clipped at the limit), so that the loop's module stays small.
"""

from __future__ import annotations

import numpy as np

from .plant import clip_torque

_FIELDS = (
    "time",
    "pose",
    "pose_desired",
    "pose_rate",
    "pose_rate_desired",
    "theta",
    "theta_dot",
    "torque",
    "torque_rate",
    "wrenches",
    "internal",
    "internal_desired",
    "condition_number",
    "closure_error",
    "internal_controlled",
)


def _stack(values, key, n, size, layout):
    """Rows as an array; an empty run keeps its column count."""
    kind = bool if key == "internal_controlled" else float
    if values:
        return np.array(values, dtype=kind)
    width = {
        "time": None,
        "condition_number": None,
        "closure_error": None,
        "pose": size,
        "pose_desired": size,
        "pose_rate": size,
        "pose_rate_desired": size,
        "wrenches": len(layout.wrenches),
        "internal": len(layout.internal),
        "internal_desired": len(layout.internal),
        "internal_controlled": len(layout.internal),
    }.get(key, n)
    return np.zeros(0) if width is None else np.zeros((0, width), dtype=kind)


def _apply(plant, data, command: tuple[str, np.ndarray], duration: float) -> None:
    """Step ``plant`` for ``duration`` s under a torque-rate or a torque command."""
    kind, value = command
    if kind == "torque":
        limit = np.asarray(plant.torque_limit, dtype=float)
        data.tau = clip_torque(np.asarray(value, float), limit)
        value = np.zeros(len(data.tau))
    plant.step(data, value, duration)
