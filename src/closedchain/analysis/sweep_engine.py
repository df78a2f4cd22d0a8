"""The compiled rollouts of a sweep: plant mass and sensor noise as runtime inputs.

See :mod:`.sweep` (Engine) for what it does and how failures are detected.
Two rollouts are compiled per control period and run length, from one step:

* the SUMMARY rollout carries the run's metrics and its first flagged sample
  in the accumulator (:data:`SUMMARY`), so a run returns 13 numbers and the
  metrics cost no Python; every run calls it first;
* the FULL rollout returns every sample (x, u, cond, observed); a run the
  summary flags anywhere (non-finite, conditioning bound, reach band) is run
  again with it and checked sample by sample against the reference plant and
  controller, exactly as :class:`~closedchain.simulation.CompiledClosedLoop` does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Sequence

import casadi as ca
import numpy as np

from ..control import ConstantForce, TrajectoryForceController
from ..control.compiled import build_library, law_expressions, simplify_trigonometry
from ..errors import ClosedChainError, ParameterError
from ..simulation.compiled_loop import (COND_SLACK, EQUILIBRIUM_COND_LIMIT, reach_clearance,
                                        reference_table, suspect_samples,
                                        start_expressions)
from ..simulation.plant import ReducedPlant, ReducedPlantData, rk4_period
from ..simulation.simulate import starting_torques
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .scenario import Scenario
from .sweep_spec import METRICS, RunParameters, SweepSpec, sample_run

__all__ = ["SUMMARY", "run_chunk", "run_one", "sweep_start_function", "sweep_step_function",
           "sweep_summary_step_function"]

#: The summary rollout's accumulator after the state x (8), in order.
SUMMARY = ("tracking_sum_sq_m2",      # sum of |p - p_d|^2 over the tracking window (m^2)
           "tracking_max_m",          # max of |p - p_d| over the tracking window (m)
           "force_error_max_N",       # max of |F_I - F_I,d| over the force window (N)
           "torque_peak_Nm",          # max of |tau| over joints and samples (N m)
           "first_flagged_sample")    # index of the first flagged sample; +inf if none


def _with_mass(plant: ReducedPlant, mass) -> ReducedPlant:
    """``plant`` with object mass ``mass`` (a number or an SX symbol: FiveBar accepts both)."""
    return dataclasses.replace(plant, model=dataclasses.replace(plant.model, object_mass=mass))


def sweep_step_function(plant: ReducedPlant, controller: TrajectoryForceController,
                        period: float) -> ca.Function:
    """``step(x (8), reference (8), force (4), p (5)) -> (x_next, u, cond, observed)``.

    As :func:`closedchain.simulation.compiled_loop.step_function`, with
    ``p = [plant object mass (kg), noise on theta_L (2) rad, on theta_L_dot (2) rad/s]``:
    the law sees ``x + [noise, 0]``, the plant integrates with that mass.
    """
    mass = ca.SX.sym("mass")
    splant = _with_mass(plant, mass)
    measured = ca.SX.sym("measured", 8)
    x, reference = ca.SX.sym("x", 8), ca.SX.sym("reference", 8)
    force, noise = ca.SX.sym("force", 4), ca.SX.sym("noise", 4)
    law = law_expressions(controller.model, controller.outer_loop, measured, reference, force)
    law_function = ca.Function("law", [measured, reference, force],
                               [law["u"], ca.vertcat(law["cond_phi"], law["cond_gamma"])])
    u, cond = law_function(ca.vertcat(x[0:4] + noise, x[4:8]), reference, force)
    tau = x[4:8]
    final = rk4_period(splant.derivative, x[0:4], lambda s: splant.torque_at(tau, u, s),
                       period, splant.substeps)
    x_next = ca.vertcat(final, splant.torque_at(tau, u, period))
    observed = ca.vertcat(*splant.outputs(x[0:4], tau))
    function = ca.Function("step", [x, reference, force, ca.vertcat(mass, noise)],
                           [x_next, u, cond, observed], ["x", "reference", "force", "p"],
                           ["x_next", "u", "cond", "observed"], {"cse": True})
    return simplify_trigonometry(function)


def sweep_start_function(plant: ReducedPlant) -> ca.Function:
    """``start(p (2), F_d (2), mass) -> (x0 (8), cond)``: as compiled_loop.start_function, mass
    a runtime input (the equilibrium torques depend on the plant's object mass)."""
    mass = ca.SX.sym("mass")
    model = _with_mass(plant, mass).model
    p, force = ca.SX.sym("p", 2), ca.SX.sym("force", 2)
    x0, cond = start_expressions(model, p, force)
    function = ca.Function("start", [p, force, mass], [x0, cond], ["p", "force", "mass"],
                           ["x0", "cond"], {"cse": True})
    return simplify_trigonometry(function)


def _inside_reach(arm, point) -> ca.SX:
    """1 where ``point`` (SX 2) is within :func:`reach_clearance` of ``arm``, else 0."""
    low, high = reach_clearance(arm)
    distance = ca.sqrt((point[0] - arm.base[0])**2 + (point[1] - arm.base[1])**2)
    return ca.logic_and(distance > low, distance < high)


def sweep_summary_step_function(plant: ReducedPlant, controller: TrajectoryForceController,
                                period: float) -> ca.Function:
    """``summary_step(acc (13), reference (8), force (4), p (5), window (3)) -> acc_next (13)``.

    ``acc = [x (8), SUMMARY (5)]``; ``window = [k, 1 if t_k >= 0.5 s, 1 if t_k >= 0.1 s]``
    (the metrics' windows of :mod:`.metrics`). One :func:`sweep_step_function` step
    from ``x``, plus the metrics at sample k and the flag of the cheap tests of
    :func:`~closedchain.simulation.compiled_loop.suspect_samples` (a NaN anywhere fails
    every comparison, so it flags).
    """
    step = sweep_step_function(plant, controller, period)
    acc = ca.SX.sym("acc", 8 + len(SUMMARY))
    reference, force = ca.SX.sym("reference", 8), ca.SX.sym("force", 4)
    p, window = ca.SX.sym("p", 5), ca.SX.sym("window", 3)
    x, (sum_sq, track_max, force_max, peak, first) = acc[0:8], ca.vertsplit(acc[8:], 1)
    x_next, u, cond, observed = step(x, reference, force, p)
    tracking = ca.norm_2(observed[4:6] - reference[0:2])
    force_error = ca.norm_2(observed[8:10] - observed[10:12] - force[0:2])
    limit = controller.cond_limit
    clear = ca.logic_and(ca.sum1(ca.fabs(ca.vertcat(x, observed, u, cond))) < ca.inf,
                         ca.logic_and(cond[0] < limit, cond[1] < (1.0 - COND_SLACK) * limit))
    clear = ca.logic_and(clear, ca.logic_and(_inside_reach(plant.model.right_arm, observed[4:6]),
                                             _inside_reach(controller.model.left_arm,
                                                           reference[0:2])))
    acc_next = ca.vertcat(
        x_next,
        sum_sq + ca.if_else(window[1], tracking**2, 0.0),
        ca.if_else(window[1], ca.fmax(track_max, tracking), track_max),
        ca.if_else(window[2], ca.fmax(force_max, force_error), force_max),
        ca.fmax(peak, ca.mmax(ca.fabs(x[4:8]))),
        ca.if_else(clear, first, ca.fmin(first, window[0])))
    return ca.Function("summary_step", [acc, reference, force, p, window], [acc_next],
                       ["acc", "reference", "force", "p", "window"], ["acc_next"], {"cse": True})


@dataclass
class _Engine:
    """Compiled rollouts and reference tables of one scenario (per process)."""

    scenario: Scenario
    plant: ReducedPlant = field(init=False)
    controller: TrajectoryForceController = field(init=False)
    _rollouts: dict = field(default_factory=dict)
    _tables: dict = field(default_factory=dict)
    _models: dict = field(default_factory=dict)

    def __post_init__(self):
        self.plant, self.controller = self.scenario.build()

    def start(self):
        if None not in self._rollouts:
            self._rollouts[None] = build_library(
                [sweep_start_function(self.plant)]).fast["start"]
        return self._rollouts[None]

    def initial_state(self, mass: float, position, force) -> np.ndarray:
        """x0 (8,): at rest at ``position`` held with F_I = ``force`` by the plant of ``mass``;
        raises as simulate() does."""
        plant = self.plant                  # reach and torque limit do not depend on the mass
        plant.model.right_arm.check_reachable(position, what="object position")
        plant.model.left_arm.check_reachable(position)
        x0, cond = self.start()(position, force, mass)
        if not cond < EQUILIBRIUM_COND_LIMIT:          # the reference decides (and raises)
            plant = self.reference_plant(mass)
            theta = plant.model.inverse_kinematics(position)
            x0[4:8] = starting_torques(plant, SimpleNamespace(
                force_setpoint=ConstantForce(tuple(map(float, force)))), theta[0:2])
        worst = int(np.argmax(np.abs(x0[4:8])))
        if not abs(x0[4 + worst]) <= plant.torque_limit:
            raise ParameterError(
                f"initial torque tau{worst + 1} = {x0[4 + worst]:.6g} N m exceeds torque_limit "
                f"{plant.torque_limit:.6g} N m: the actuators cannot hold the object at the start")
        return x0

    def rollout(self, period: float, samples: int):
        """The FULL rollout: (x0, references, forces, p) -> (x_next, u, cond, observed) rows."""
        key = ("full", period, samples)
        if key not in self._rollouts:
            step = sweep_step_function(self.plant, self.controller, period)
            library = build_library([step.mapaccum("rollout", samples)])
            self._rollouts[key] = library.fast["rollout"]
        return self._rollouts[key]

    def summary(self, period: float, samples: int):
        """The SUMMARY rollout: (acc0, references, forces, p, windows) -> final acc (13,)."""
        key = ("summary", period, samples)
        if key not in self._rollouts:
            folded = sweep_summary_step_function(self.plant, self.controller, period).fold(samples)
            self._rollouts[key] = build_library([folded]).fast[folded.name()]
        return self._rollouts[key]

    def table(self, period: float, samples: int):
        """(references (N, 8), windows (N, 3) = [k, tracking window, force window])."""
        key = (period, samples)
        if key not in self._tables:
            time = np.arange(samples) * period
            references, _ = reference_table(self.controller, time)
            windows = np.column_stack([np.arange(samples), time >= TRACKING_AFTER - 1e-12,
                                       time >= FORCE_AFTER[0] - 1e-12]).astype(float)
            self._tables[key] = references, windows
        return self._tables[key]

    def reference_plant(self, mass: float) -> ReducedPlant:
        """The numeric plant with object mass ``mass`` (for the start and the checks)."""
        plant = self._models.get(mass)
        if plant is None:
            if len(self._models) > 64:
                self._models.clear()
            model = dataclasses.replace(self.plant.model, object_mass=mass)
            plant = self._models[mass] = dataclasses.replace(self.plant, model=model)
        return plant

    def reference_controller(self, force) -> TrajectoryForceController:
        """The controller with set-point ``force`` (built only when a sample needs checking)."""
        return dataclasses.replace(self.controller,
                                   force_setpoint=ConstantForce(tuple(map(float, force))))


_ENGINES: dict = {}


def _engine(scenario: Scenario) -> _Engine:
    key = repr(scenario)
    if key not in _ENGINES:
        if len(_ENGINES) >= 8:
            _ENGINES.clear()
        _ENGINES[key] = _Engine(scenario)
    return _ENGINES[key]


def _row(params: RunParameters) -> dict:
    return {"run": params.index, "status": "success", "object_mass_kg": params.object_mass,
            "initial_x_m": float(params.initial_position[0]),
            "initial_y_m": float(params.initial_position[1]),
            "force_setpoint_x_N": float(params.force_setpoint[0]),
            "force_setpoint_y_N": float(params.force_setpoint[1]),
            "control_period_s": params.control_period, "angle_noise_std_rad": params.angle_std,
            "rate_noise_std_rad_s": params.rate_std, "samples": 0, "failure_time_s": math.nan,
            **{name: math.nan for name in METRICS}, "message": ""}


def run_one(scenario: Scenario, spec: SweepSpec, seed: int, index: int, *,
            engine: "_Engine | None" = None, full_outputs: bool = False) -> dict:
    """One rollout's row of :data:`COLUMNS`.

    The summary rollout decides a run nothing flags; ``full_outputs=True`` always
    takes the full rollout and numpy metrics (the reference the summary is tested
    against).
    """
    engine = engine or _engine(scenario)
    params = sample_run(spec, scenario, seed, index)
    row = _row(params)
    period, samples = params.control_period, params.samples
    references, windows = engine.table(period, samples)
    try:                                            # the start: as simulate() checks it
        x0 = engine.initial_state(params.object_mass, params.initial_position, params.force_setpoint)
    except (ClosedChainError, FloatingPointError) as error:
        row.update(status="failed", failure_time_s=0.0, message=f"start: {error}")
        return row
    forces = np.zeros((samples, 4))
    forces[:, 0:2] = params.force_setpoint
    p = np.empty((samples, 5))
    p[:, 0] = params.object_mass
    p[:, 1:5] = params.noise
    if not full_outputs:
        acc0 = np.concatenate([x0, [0.0, 0.0, 0.0, 0.0, math.inf]])
        final = np.ravel(engine.summary(period, samples)(acc0, references, forces, p, windows))
        if final[12] == math.inf:                   # no sample flagged: the summary is the row
            sum_sq, track_max, force_max, peak = final[8:12]
            tracked, forced = windows[:, 1].sum(), windows[:, 2].sum()
            row.update({"samples": samples, "peak_torque_Nm": float(peak),
                        "tracking_rms_after_0.5s_m":
                            float(math.sqrt(sum_sq / tracked)) if tracked else math.nan,
                        "tracking_max_after_0.5s_m": float(track_max) if tracked else math.nan,
                        "force_error_max_after_0.1s_N": float(force_max) if forced else math.nan})
            return row
    after, u, cond, observed = engine.rollout(period, samples)(x0, references, forces, p)
    states = np.empty_like(after)
    states[0], states[1:] = x0, after[:-1]
    end, message = _first_failure(engine, params, states, u, cond, observed, references)
    row["samples"] = int(end)
    if message:
        row.update(status="failed", failure_time_s=end * period, message=message)
    time = np.arange(end) * period
    position_error = np.linalg.norm(observed[:end, 4:6] - references[:end, 0:2], axis=1)
    force_error = np.linalg.norm(observed[:end, 8:10] - observed[:end, 10:12]
                                 - forces[:end, 0:2], axis=1)
    after_tracking = time >= TRACKING_AFTER - 1e-12
    after_force = time >= FORCE_AFTER[0] - 1e-12
    if after_tracking.any():
        row["tracking_rms_after_0.5s_m"] = float(np.sqrt(np.mean(position_error[after_tracking]**2)))
        row["tracking_max_after_0.5s_m"] = float(np.max(position_error[after_tracking]))
    if after_force.any():
        row["force_error_max_after_0.1s_N"] = float(np.max(force_error[after_force]))
    if end:
        row["peak_torque_Nm"] = float(np.max(np.abs(states[:end, 4:8])))
    return row


def _first_failure(engine, params, states, u, cond, observed, references):
    """(good samples, message), as CompiledClosedLoop: cheap flags, then the reference checks."""
    suspects = suspect_samples(engine.plant, engine.controller, states, u, cond, observed,
                               references)
    controller = None
    plant = engine.reference_plant(params.object_mass) if len(suspects) else None
    for k in suspects:
        t = k * params.control_period
        data = ReducedPlantData(states[k, 0:4].copy(), states[k, 4:8].copy())
        try:
            seen = plant.observe(data)
        except (ClosedChainError, FloatingPointError) as error:
            return int(k), f"t = {t:.6g} s: {error}"
        measured = np.array(seen.controller_state, float)
        measured[0:4] += params.noise[k]
        if controller is None:
            controller = engine.reference_controller(params.force_setpoint)
        try:
            controller.evaluate(t, measured)
        except ClosedChainError as error:
            return int(k), str(error)
        except FloatingPointError as error:
            return int(k), f"t = {t:.6g} s: {error}"
    return len(states), ""


def run_chunk(scenario: Scenario, spec: SweepSpec, seed: int, indices: Sequence[int]) -> list[dict]:
    """Rows of the runs ``indices`` (the unit of work sent to a worker)."""
    engine = _engine(scenario)
    return [run_one(scenario, spec, seed, int(i), engine=engine) for i in indices]
