"""The compiled rollouts of a sweep: plant mass and sensor noise as runtime inputs.

See :mod:`.sweep` for what it does and how failures are detected. Both rollouts are made
from the one step of :func:`closedchain.simulation.compiled_step.step_function` (the
compiled closed loop's own; the plant mass, the control period and the noise are its
runtime inputs), each compiled ONCE per scenario for every period and run length
(runtime-length scans, :class:`~closedchain.control.compiled.Scan`):

* the SUMMARY rollout (a fold) carries the run's metrics and its first flagged sample in
  the accumulator (:data:`SUMMARY`), so a run returns a handful of numbers and the
  metrics cost no Python; every run calls it first;
* the FULL rollout (the compiled loop's own library,
  :func:`~closedchain.simulation.compiled_step.step_library`) returns every sample (x, u,
  cond, observed); a run the summary flags anywhere (non-finite, conditioning bound) is
  run again with it and checked sample by sample against the reference plant and
  controller by the compiled loop's own
  :func:`~closedchain.simulation.compiled_step.first_failure`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..control import ConstantForce, TrajectoryForceController
from ..control.compiled import Scan, build_library, optimize
from ..errors import ClosedChainError
from ..simulation.compiled_loop import reference_table
from ..simulation.compiled_step import (COND_SLACK, StepLayout, compiled_start, first_failure,
                                        start_function, step_function, step_library,
                                        suspect_samples, with_object_mass)
from ..simulation.reduced_plant import ReducedPlant
from ..simulation.result import force_error, tracking_error
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .scenario import Scenario
from .sweep_spec import METRICS, RunParameters, SweepSpec, parameter_columns, sample_run

__all__ = ["SUMMARY", "run_chunk", "run_one", "summary_step_function"]

#: The summary rollout's accumulator after the state x, in order.
SUMMARY = ("tracking_sum_sq_m2",      # sum of |p - p_d|^2 over the tracking window (m^2)
           "tracking_max_m",          # max of |p - p_d| over the tracking window (m)
           "force_error_max_N",       # max of |t - t_d| over the force window (N)
           "torque_peak_Nm",          # max of |tau| over joints and samples (N m)
           "first_flagged_sample")    # index of the first flagged sample; +inf if none


def summary_step_function(plant: ReducedPlant, controller: TrajectoryForceController,
                          *, step: ca.Function | None = None) -> ca.Function:
    """``summary_step(acc, reference, desired (2), p, window (3)) -> acc_next``.

    ``acc = [x, SUMMARY]``; ``desired`` the desired object position (m) for the tracking
    metric; ``p`` the step's (mass, period, noise); ``window = [k, 1 if t_k >= 0.5 s, 1 if
    t_k >= 0.1 s]`` (the metrics' windows of :mod:`.metrics`). One step of the compiled
    loop's step function from ``x`` (``step``, default :func:`step_function`), plus the
    metrics at sample k (:func:`~closedchain.simulation.result.tracking_error`,
    :func:`~closedchain.simulation.result.force_error` of the step's observed internal
    coordinates) and the flag of :func:`~closedchain.simulation.compiled_step.suspect_samples`
    (a NaN anywhere fails every comparison, so it flags).
    """
    layout = StepLayout.of(plant)
    step = step if step is not None else step_function(plant, controller)
    acc = ca.SX.sym("acc", layout.state + len(SUMMARY))
    reference = ca.SX.sym("reference", step.size1_in(1))
    desired, p, window = ca.SX.sym("desired", 2), ca.SX.sym("p", layout.parameters), \
        ca.SX.sym("window", 3)
    x, (sum_sq, track_max, force_max, peak, first) = acc[0:layout.state], \
        ca.vertsplit(acc[layout.state:], 1)
    x_next, u, cond, observed = step(x, reference, p)
    tracking = tracking_error(observed[layout.pose_slice][0:2], desired)
    start = 4 * len(controller.system.third_order)
    force = force_error(observed[layout.internal_slice],
                        reference[start:start + layout.internal])
    values = ca.vertcat(x, observed, u, cond)
    clear = ca.logic_and(ca.sum1(ca.fabs(values)) < ca.inf,
                         cond < (1.0 - COND_SLACK) * controller.cond_limit)
    acc_next = ca.vertcat(
        x_next,
        sum_sq + ca.if_else(window[1], tracking**2, 0.0),
        ca.if_else(window[1], ca.fmax(track_max, tracking), track_max),
        ca.if_else(window[2], ca.fmax(force_max, force), force_max),
        ca.fmax(peak, ca.mmax(ca.fabs(x[layout.tau]))),
        ca.if_else(clear, first, ca.fmin(first, window[0])))
    # built without CSE and then rewritten: inlining the step rebuilds its nodes, and
    # CasADi folds its reciprocal products back into divisions on the way
    function = ca.Function("summary_step", [acc, reference, desired, p, window], [acc_next],
                           ["acc", "reference", "desired", "p", "window"], ["acc_next"])
    return optimize(function)


@dataclass
class _Engine:
    """Compiled rollouts and reference tables of one scenario (per process)."""

    scenario: Scenario
    plant: ReducedPlant = field(init=False)
    controller: TrajectoryForceController = field(init=False)
    layout: StepLayout = field(init=False)
    _rollouts: dict = field(default_factory=dict)
    _tables: dict = field(default_factory=dict)
    _plants: dict = field(default_factory=dict)

    def __post_init__(self):
        self.plant, self.controller = self.scenario.build()
        self.layout = StepLayout.of(self.plant)

    def summary_library(self):
        """The SUMMARY rollout ``summary(acc0, references, desired, p, windows) -> acc``
        and ``start``, compiled once for every period and run length."""
        if "summary" not in self._rollouts:
            step = step_function(self.plant, self.controller)
            self._rollouts["summary"] = build_library(
                [summary_step_function(self.plant, self.controller, step=step),
                 start_function(self.plant, self.controller)],
                scans=[Scan("summary", "summary_step", keep=False)])
        return self._rollouts["summary"]

    def start(self):
        return self.summary_library().fast["start"]

    def initial_state(self, mass: float, pose, force) -> np.ndarray:
        """x0: at rest at ``pose`` held with internal coordinates ``force`` by the plant of
        ``mass``; raises as simulate() does."""
        return compiled_start(self.start(), self.reference_plant(mass),
                              lambda: self.reference_controller(force), pose,
                              self.scenario.initial_self_motion, force)

    def rollout(self):
        """The FULL rollout: (x0, references, p) -> (x after each step, u, cond, observed)
        (the compiled loop's library, built on first use)."""
        if "full" not in self._rollouts:
            self._rollouts["full"] = step_library(self.plant, self.controller)
        return self._rollouts["full"].fast["rollout"]

    def summary(self):
        """The SUMMARY rollout: (acc0, references, desired, p, windows) -> the final acc."""
        return self.summary_library().fast["summary"]

    def table(self, period: float, samples: int):
        """(references (N, size), desired positions (N, 2), windows (N, 3))."""
        key = (period, samples)
        if key not in self._tables:
            time = np.arange(samples) * period
            references, poses, _, refused = reference_table(self.controller, time)
            if refused is not None:          # run_sweep checks the path before any run
                raise refused
            windows = np.column_stack([np.arange(samples), time >= TRACKING_AFTER - 1e-12,
                                       time >= FORCE_AFTER[0] - 1e-12]).astype(float)
            self._tables[key] = references, np.ascontiguousarray(poses[:, 0, 0:2]), windows
        return self._tables[key]

    def references(self, period: float, samples: int, force) -> np.ndarray:
        """The reference table with the run's constant internal set-point ``force``."""
        references = self.table(period, samples)[0].copy()
        start = 4 * len(self.controller.system.third_order)
        references[:, start:start + len(force)] = force
        references[:, start + len(force):start + 2 * len(force)] = 0.0
        return references

    def reference_plant(self, mass: float) -> ReducedPlant:
        """The numeric plant with object mass ``mass`` (for the start and the checks)."""
        plant = self._plants.get(mass)
        if plant is None:
            if len(self._plants) > 64:
                self._plants.clear()
            plant = self._plants[mass] = with_object_mass(self.plant, mass)
        return plant

    def reference_controller(self, force) -> TrajectoryForceController:
        """The controller with set-point ``force`` (built only when needed)."""
        force = tuple(map(float, force))
        if tuple(self.controller.force_setpoint.value) == force:
            return self.controller
        return dataclasses.replace(self.controller, force_setpoint=ConstantForce(force))


_ENGINES: dict = {}


def _engine(scenario: Scenario) -> _Engine:
    key = repr(scenario)
    if key not in _ENGINES:
        if len(_ENGINES) >= 8:
            _ENGINES.clear()
        _ENGINES[key] = _Engine(scenario)
    return _ENGINES[key]


def _row(scenario: Scenario, params: RunParameters) -> dict:
    values = [params.object_mass, *map(float, params.initial_position),
              *map(float, params.force_setpoint), params.control_period, params.angle_std,
              params.rate_std]
    return {"run": params.index, "status": "success",
            **dict(zip(parameter_columns(scenario), values)), "samples": 0,
            "failure_time_s": math.nan, **{name: math.nan for name in METRICS}, "message": ""}


def run_one(scenario: Scenario, spec: SweepSpec, seed: int, index: int, *,
            engine: "_Engine | None" = None, full_outputs: bool = False) -> dict:
    """One rollout's row (see :func:`.sweep_spec.columns`).

    The summary rollout decides a run nothing flags; ``full_outputs=True`` always takes
    the full rollout and numpy metrics (the reference the summary is tested against).
    """
    engine = engine or _engine(scenario)
    params = sample_run(spec, scenario, seed, index)
    row = _row(scenario, params)
    period, samples = params.control_period, params.samples
    _, desired, windows = engine.table(period, samples)
    references = engine.references(period, samples, params.force_setpoint)
    try:                                            # the start: as simulate() checks it
        x0 = engine.initial_state(params.object_mass, params.initial_position,
                                  params.force_setpoint)
    except (ClosedChainError, FloatingPointError) as error:
        row.update(status="failed", failure_time_s=0.0, message=f"start: {error}")
        return row
    p = engine.layout.parameters_of(params.object_mass, period, params.noise, samples)
    if not full_outputs:
        acc0 = np.concatenate([x0, [0.0, 0.0, 0.0, 0.0, math.inf]])
        final = engine.summary()(acc0, references, desired, p, windows)
        sum_sq, track_max, force_max, peak, first = final[engine.layout.state:]
        if first == math.inf:                       # no sample flagged: the summary is the row
            tracked, forced = windows[:, 1].sum(), windows[:, 2].sum()
            row.update({"samples": samples, "peak_torque_Nm": float(peak),
                        "tracking_rms_after_0.5s_m":
                            float(math.sqrt(sum_sq / tracked)) if tracked else math.nan,
                        "tracking_max_after_0.5s_m": float(track_max) if tracked else math.nan,
                        "force_error_max_after_0.1s_N": float(force_max) if forced else math.nan})
            return row
    after, u, cond, observed = engine.rollout()(x0, references, p)
    states = np.empty_like(after)
    states[0], states[1:] = x0, after[:-1]
    cond = np.ravel(cond)
    suspects = suspect_samples(engine.controller, u, cond, states, observed)
    end, message = first_failure(engine.reference_plant(params.object_mass),
                                 engine.reference_controller(params.force_setpoint), states,
                                 suspects, period, params.noise)
    row["samples"] = int(end)
    if message:
        row.update(status="failed", failure_time_s=end * period, message=message)
    _numpy_metrics(row, engine, observed[:end], states[:end], desired[:end],
                   references[:end], np.arange(end) * period)
    return row


def _numpy_metrics(row, engine, observed, states, desired, references, time) -> None:
    """The summary's metrics from every sample (the full rollout's path)."""
    layout, controller = engine.layout, engine.controller
    start = 4 * len(controller.system.third_order)
    tracking = tracking_error(observed[:, layout.pose_slice][:, 0:2], desired)
    force = force_error(observed[:, layout.internal_slice],
                        references[:, start:start + layout.internal])
    after_tracking = time >= TRACKING_AFTER - 1e-12
    after_force = time >= FORCE_AFTER[0] - 1e-12
    if after_tracking.any():
        row["tracking_rms_after_0.5s_m"] = float(np.sqrt(np.mean(tracking[after_tracking]**2)))
        row["tracking_max_after_0.5s_m"] = float(np.max(tracking[after_tracking]))
    if after_force.any():
        row["force_error_max_after_0.1s_N"] = float(np.max(force[after_force]))
    if len(time):
        row["peak_torque_Nm"] = float(np.max(np.abs(states[:, layout.tau])))


def run_chunk(scenario: Scenario, spec: SweepSpec, seed: int, indices: Sequence[int]) -> list[dict]:
    """Rows of the runs ``indices`` (the unit of work sent to a worker)."""
    engine = _engine(scenario)
    return [run_one(scenario, spec, seed, int(i), engine=engine) for i in indices]
