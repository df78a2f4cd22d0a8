"""Private helpers of :mod:`closedchain.analysis.sweep_engine` (the public module is the API):
the per-process engines (one per scenario) and the warm-up of one, a run's row before its
rollout, and the full rollout's tolerances and numpy metrics."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..simulation.compiled_checks import tolerance_message
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .sweep_spec import METRICS, RunParameters

if TYPE_CHECKING:
    from .scenario import Scenario
    from .sweep_engine import _Engine

_ENGINES: dict = {}


def _engine(scenario: Scenario) -> _Engine:
    """The scenario's engine in this process (made on first use; at most 8 kept)."""
    key = repr(scenario)
    if key not in _ENGINES:
        if len(_ENGINES) >= 8:
            _ENGINES.clear()
        from .sweep_engine import _Engine  # the public module's (it imports this one)

        _ENGINES[key] = _Engine(scenario)
    return _ENGINES[key]


def _row(columns: Sequence[str], params: RunParameters) -> dict:
    inertia = [] if params.object_inertia is None else [params.object_inertia]
    values = [
        params.object_mass,
        *inertia,
        *map(float, params.initial_position),
        *map(float, params.force_setpoint),
        params.control_period,
        params.input_delay,
        params.angle_std,
        params.rate_std,
    ]
    return {
        "run": params.index,
        "status": "success",
        **dict(zip(columns, values)),
        "samples": 0,
        "failure_time_s": math.nan,
        "criterion": "",
        **{name: math.nan for name in METRICS},
        "message": "",
    }


def _judge_tolerances(row, limits, layout, observed, desired, time, tracking, force) -> None:
    """A completed full rollout's tolerances, as :func:`~closedchain.simulation.simulate.judge`
    decides them: ``row`` becomes "out_of_tolerance" where one is missed."""
    pose = observed[:, layout.pose_slice]
    angle = (
        np.abs(np.angle(np.exp(1j * (pose[:, 2] - desired[:, 2]))))
        if layout.pose > 2
        else np.zeros(len(time))
    )
    miss = limits.tolerance_miss(time, tracking, angle, force)
    if miss is not None:
        row.update(status="out_of_tolerance", message=tolerance_message(miss), criterion=miss.criterion.value)


def _numpy_metrics(row, layout, tracking, force, states, time) -> None:
    """The summary's metrics from every sample (the full rollout's path)."""
    after_tracking = time >= TRACKING_AFTER - 1e-12
    after_force = time >= FORCE_AFTER[0] - 1e-12
    if after_tracking.any():
        row["tracking_rms_after_0.5s_m"] = float(np.sqrt(np.mean(tracking[after_tracking] ** 2)))
        row["tracking_max_after_0.5s_m"] = float(np.max(tracking[after_tracking]))
    if after_force.any():
        row["force_error_max_after_0.1s_N"] = float(np.max(force[after_force]))
    if len(time):
        row["peak_torque_Nm"] = float(np.max(np.abs(states[:, layout.tau])))


def _warm(scenario: Scenario, periods: Sequence[float], delays: Sequence[float]) -> dict:
    """The body of :func:`~closedchain.analysis.sweep_engine.warm`."""
    engine = _engine(scenario)
    engine.summary()
    for period in periods:
        for delay in delays:
            engine.summary(engine.layout_for(period, delay))
            engine.gains(period, delay)
    for period in periods:
        engine.table(period, int(round(scenario.duration / period)) + 1)
    return engine.state()
