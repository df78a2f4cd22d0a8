"""The compiled rollouts of a sweep: plant mass, inertia and sensor noise as runtime inputs.

See :mod:`.sweep` for what it does and how failures are detected. Both rollouts are made
from the one step of :func:`closedchain.simulation.compiled_step.step_function` (the
compiled closed loop's own; the plant mass and inertia, the control period and the
noise are its runtime inputs), each compiled ONCE per scenario for every period and run length
(runtime-length scans, :class:`~closedchain.control.compiled.Scan`):

* the SUMMARY rollout (a fold, :mod:`.sweep_summary`) carries the run's metrics, its
  worst errors against the scenario's run limits and its first flagged sample in the
  accumulator, so a run returns a handful of numbers and the metrics cost no Python;
  every run calls it first;
* the FULL rollout (the compiled loop's own library,
  :func:`~closedchain.simulation.compiled_step.step_library`) returns every sample (x, u,
  cond, observed); a run the summary flags anywhere is run again with it and checked
  against the reference plant and controller and the run limits by the compiled loop's
  own :func:`~closedchain.simulation.compiled_checks.check_rollout`.

A row's status is the compiled loop's: "failed", "out_of_tolerance" (completed, a
tolerance missed, as :func:`~closedchain.simulation.simulate.judge` decides) or "success".
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from ..control import ConstantForce, TrajectoryForceController
from ..control.compiled import Scan, build_library, load_library
from ..control.outputs import ChannelKind, ExtendedSystem
from ..errors import ClosedChainError
from ..simulation.compiled_loop import reference_table
from ..simulation.compiled_checks import check_rollout
from ..control.augmented import integral_channel_gains
from ..control.inertial import FIRST_MOMENT_PARAMETERS, INERTIAL_PARAMETERS
from ..simulation.compiled_step import (
    StepLayout,
    compiled_start,
    gain_vector,
    start_function,
    step_function,
    step_library,
    with_object_mass,
)
from ..simulation.limits import Criterion
from ..simulation.plants import make_plant
from ..simulation.reduced_plant import ReducedPlant
from ..simulation.result import force_error, tracking_error
from ..simulation.simulate import delay_periods
from ._sweep_engine import _engine, _judge_tolerances, _numpy_metrics, _row, _warm
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .scenario import Scenario
from .sweep_spec import SweepSpec, parameter_columns, sample_run
from .sweep_summary import (
    SUMMARY,
    initial_accumulator,
    summary_row,
    summary_step_function,
    windows as window_table,
)

__all__ = ["SUMMARY", "install", "run_chunk", "run_one", "summary_step_function", "warm"]


@dataclass
class _Engine:
    """Compiled rollouts and reference tables of one scenario (per process).

    A worker of a distributed sweep gets the libraries and the tables that the main
    process built (:meth:`state`, :meth:`install`), so it builds no graph and no
    controller; the controller (whose gains need python-control, ~1 s to import) is built
    only where a flagged run is checked against it.
    """

    scenario: Scenario
    plant: ReducedPlant = field(init=False)
    system: ExtendedSystem = field(init=False)
    layout: StepLayout = field(init=False)
    columns: tuple[str, ...] = field(init=False)  # parameter_columns, made once
    _controller: TrajectoryForceController | None = None
    _rollouts: dict = field(default_factory=dict)
    #: held while a controller or a rollout is built on first use (the threaded sweep's
    #: threads share this engine: one build, not one per thread)
    _build_lock: threading.RLock = field(default_factory=threading.RLock, repr=False)
    _tables: dict = field(default_factory=dict)
    _plants: dict = field(default_factory=dict)
    _gains: dict = field(default_factory=dict)

    def __post_init__(self):
        scenario = self.scenario
        plant = make_plant(
            "reduced",
            scenario.mechanism,
            torque_limit=scenario.torque_limit,
            substeps=scenario.rk4_substeps,
            method=scenario.method,
        )
        assert isinstance(plant, ReducedPlant)  # what make_plant("reduced") makes (narrows for mypy)
        self.plant = plant
        self.columns = parameter_columns(scenario)
        # (motion None: ExtendedSystem's default; its field is typed as the value set at init)
        self.system = ExtendedSystem(scenario.controller_model(), scenario.motion, scenario.internal_forces)  # type: ignore[arg-type]
        self.layout = StepLayout.of(
            self.plant,
            integral=self.system.count(ChannelKind.MOTION) if scenario.integral is not None else 0,
            adaptation=len(self.system.third_order)
            if scenario.adaptation is not None and not scenario.adaptation.inertial
            else 0,
            inertial=(
                len(FIRST_MOMENT_PARAMETERS) if scenario.adaptation.first_moment else len(INERTIAL_PARAMETERS)
            )
            if scenario.adaptation is not None and scenario.adaptation.inertial
            else 0,
        )

    @property
    def controller(self) -> TrajectoryForceController:
        if self._controller is None:
            with self._build_lock:
                if self._controller is None:
                    self._controller = self.scenario.controller()
        return self._controller

    def layout_for(self, period: float, delay: float) -> StepLayout:
        """The step's layout of a run at ``period`` with input ``delay`` (s): the scenario's,
        with a queue of m + 1 pending commands for a delay of m whole periods and a
        remainder (:func:`~closedchain.simulation.simulate.delay_periods`; one library per
        m the sweep draws)."""
        if not delay:
            return self.layout
        return dataclasses.replace(self.layout, slots=delay_periods(delay, period)[0] + 1)

    def gains(self, period: float, delay: float = 0.0):
        """The law's runtime gains (:func:`~closedchain.simulation.compiled_step.
        gain_vector`) at control ``period`` (s): the scenario's designed outer loop
        (:meth:`~.scenario.Scenario.designed_outer_loop`; ``gain_design = "sampled"``
        designs it for each drawn period and input ``delay``, s), per channel of the
        controller's system, and the integral action's gains from its poles."""
        if (period, delay) not in self._gains:
            loop = dataclasses.replace(
                self.scenario, control_period=period, input_delay=delay
            ).designed_outer_loop()
            system, integral = self.system, self.scenario.integral
            motion = system.count(ChannelKind.MOTION)
            self._gains[period, delay] = gain_vector(
                loop.channel_gains(motion, len(system.internal), system.count(ChannelKind.SELF_MOTION)),
                None if integral is None else integral_channel_gains(integral, loop, motion),
            )
        return self._gains[period, delay]

    def state(self) -> dict:
        """What a worker needs (picklable): the compiled libraries' handles, the tables and
        the gains of the periods (and delays) designed so far."""
        return {
            "libraries": {k: v.handle() for k, v in self._rollouts.items()},
            "tables": dict(self._tables),
            "gains": dict(self._gains),
        }

    def install(self, state: dict) -> None:
        """Take the libraries (where their files are on this machine), the tables and the
        gains (a worker then needs neither a controller nor python-control, ~1 s to import,
        for the outer loop's design)."""
        for key, handle in state["libraries"].items():
            library = load_library(handle)
            if library is not None:
                self._rollouts.setdefault(key, library)
        for key, table in state["tables"].items():
            self._tables.setdefault(key, table)
        for key, gains in state.get("gains", {}).items():
            self._gains.setdefault(key, gains)

    def summary_library(self, layout: StepLayout | None = None):
        """The SUMMARY rollout ``summary(acc0, references, desired, p, windows) -> acc``
        and ``start``, compiled once for every period and run length (and per ``layout``:
        default the scenario's, :meth:`layout_for`)."""
        layout = layout or self.layout
        key = "summary" if not layout.slots else f"summary_{layout.slots}"
        if key not in self._rollouts:
            with self._build_lock:
                if key not in self._rollouts:
                    step = step_function(self.plant, self.controller, layout=layout)
                    self._rollouts[key] = build_library(
                        [
                            summary_step_function(self.plant, self.controller, step=step, layout=layout),
                            start_function(self.plant, self.controller),
                        ],
                        scans=[Scan("summary", "summary_step", keep=False)],
                    )
        return self._rollouts[key]

    def start(self, layout: StepLayout | None = None):
        return self.summary_library(layout).fast["start"]

    def initial_state(
        self, mass: float, pose, force, layout: StepLayout | None = None, inertia: float | None = None
    ) -> np.ndarray:
        """x0 (of ``layout``, default the scenario's): at rest at ``pose`` held with
        internal coordinates ``force`` by the plant of ``mass`` (and ``inertia``, which the
        statics do not see); raises as simulate() does."""
        layout = layout or self.layout
        # the controller only where the layout's estimator starts from its memory (a worker
        # given the state builds none otherwise)
        memory = self.controller if layout.adaptation or layout.inertial else None
        return layout.start_of(
            memory,
            compiled_start(
                self.start(layout),
                self.plant,
                lambda: self._start_controller(force),
                pose,
                self.scenario.initial_self_motion,
                force,
                mass=mass,
                reference_plant=lambda: self.reference_plant(mass, inertia),
            ),
        )

    def rollout(self, layout: StepLayout | None = None):
        """The FULL rollout: (x0, references, p) -> (x after each step, u, cond, observed)
        (the compiled loop's library of ``layout``, built on first use)."""
        layout = layout or self.layout
        key = "full" if not layout.slots else f"full_{layout.slots}"
        if key not in self._rollouts:
            with self._build_lock:
                if key not in self._rollouts:
                    self._rollouts[key] = step_library(self.plant, self.controller, layout=layout)
        return self._rollouts[key].fast["rollout"]

    def summary(self, layout: StepLayout | None = None):
        """The SUMMARY rollout: (acc0, references, desired, p, windows) -> the final acc."""
        return self.summary_library(layout).fast["summary"]

    def table(self, period: float, samples: int):
        """(references (k, size), desired poses (k, pose size), windows (k, 7:
        :data:`~.sweep_summary.WINDOW`), refused): k = samples, or the first sample the
        reference generator refused and its error
        (:func:`~closedchain.simulation.compiled_loop.reference_table`; run_sweep checks
        the path first, so only a direct run_one meets one)."""
        key = (period, samples)
        if key not in self._tables:
            references, poses, _, refused = reference_table(self.controller, np.arange(samples) * period)
            time = np.arange(len(references)) * period
            self._tables[key] = (
                references,
                np.ascontiguousarray(poses[:, 0, :]),
                window_table(time, (TRACKING_AFTER, FORCE_AFTER[0]), self.scenario.limits),
                refused,
            )
        return self._tables[key]

    def references(self, period: float, samples: int, force) -> np.ndarray:
        """The reference table with the run's constant internal set-point ``force``."""
        references = self.table(period, samples)[0].copy()
        start = 4 * len(self.system.third_order)
        references[:, start : start + len(force)] = force
        references[:, start + len(force) : start + 2 * len(force)] = 0.0
        return references

    def reference_plant(self, mass: float, inertia: float | None = None) -> ReducedPlant:
        """The numeric plant with object mass ``mass`` (kg) and, where given, inertia
        (kg m^2) (for the start and the checks)."""
        plant = self._plants.get((mass, inertia))
        if plant is None:
            if len(self._plants) > 64:
                self._plants.clear()
            plant = self._plants[mass, inertia] = with_object_mass(self.plant, mass, inertia)
        return plant

    def _start_controller(self, force):
        """What the reference start reads of a controller: its set-point ``force`` and its
        internal-force definition (a whole controller per drawn set-point would derive its
        linearization again, seconds, for the same static torques)."""
        return SimpleNamespace(
            force_setpoint=ConstantForce(tuple(map(float, force))),
            internal_forces=self.system.internal_forces,
        )


def run_one(
    scenario: Scenario,
    spec: SweepSpec,
    seed: int,
    index: int,
    *,
    engine: "_Engine | None" = None,
    full_outputs: bool = False,
) -> dict:
    """One rollout's row (see :func:`.sweep_spec.columns`).

    The summary rollout decides a run nothing flags; ``full_outputs=True`` always takes
    the full rollout and numpy metrics (the reference the summary is tested against).
    """
    engine = engine or _engine(scenario)
    params = sample_run(spec, scenario, seed, index)
    row = _row(engine.columns, params)
    period, delay = params.control_period, params.input_delay
    layout = engine.layout_for(period, delay)
    _, desired, windows, refused = engine.table(period, params.samples)
    references = engine.references(period, params.samples, params.force_setpoint)
    samples = len(references)
    try:  # the start: as simulate() checks it
        x0 = engine.initial_state(
            params.object_mass, params.initial_position, params.force_setpoint, layout, params.object_inertia
        )
    except (ClosedChainError, FloatingPointError) as error:
        row.update(
            status="failed",
            failure_time_s=0.0,
            message=f"start: {error}",
            criterion=Criterion.of_error(error).value,
        )
        return row
    p = layout.parameters_of(
        params.object_mass,
        period,
        params.noise[:samples],
        samples,
        gains=engine.gains(period, delay),
        remainder=delay_periods(delay, period)[1] if delay else 0.0,
        inertia=params.object_inertia,
    )
    limits = scenario.limits
    if not (full_outputs or refused is not None):
        final = engine.summary(layout)(initial_accumulator(x0), references, desired, p, windows)
        decided = summary_row(final, layout.state, windows, period, limits)
        if decided is not None:  # no sample flagged: the summary is the row
            row.update(decided)
            return row
    after, u, cond, observed = engine.rollout(layout)(x0, references, p)
    states = np.vstack([x0[None, :], after[:-1]])
    time = np.arange(samples) * period
    tracking = tracking_error(observed[:, layout.pose_slice][:, 0:2], desired[:, 0:2])
    start = 4 * len(engine.system.third_order)
    force = force_error(observed[:, layout.internal_slice], references[:, start : start + layout.internal])
    # the checks' outcome does not depend on the set-point (it only shifts u): the
    # scenario's own controller decides
    end, message, failure = check_rollout(
        engine.reference_plant(params.object_mass, params.object_inertia),
        engine.controller,
        states,
        after[-1] if len(after) else x0,
        u,
        cond,
        observed,
        period,
        refused=refused,
        noise=params.noise,
        limits=limits,
        errors=(observed[:, layout.q], tracking, force),
    )
    row["samples"] = int(end)
    if message:
        row.update(
            status="failed",
            failure_time_s=end * period,
            message=message,
            criterion=failure.criterion.value if failure is not None else "",
        )
    else:  # completed: its tolerances, as judge()
        _judge_tolerances(row, limits, layout, observed, desired, time, tracking, force)
    _numpy_metrics(row, layout, tracking[:end], force[:end], states[:end], time[:end])
    return row


def warm(scenario: Scenario, periods: Sequence[float], delays: Sequence[float] = ()) -> dict:
    """Compile (or load) the summary rollout (one for every period and run length; one
    per whole-period count of an input delay: of each of ``periods`` with each of
    ``delays``), tabulate the references of ``periods`` and design their gains (with each
    of ``delays``) in this process; returns the engine's :meth:`~_Engine.state` for the
    workers. (The full rollout, needed only by flagged runs, is built on first use.)"""
    return _warm(scenario, periods, delays)


def install(scenario: Scenario, state: dict) -> None:
    """A worker takes the main process's libraries and tables (:func:`warm`)."""
    _engine(scenario).install(state)


def run_chunk(
    scenario: Scenario, spec: SweepSpec, seed: int, indices: Sequence[int], *, stop=None
) -> list[dict]:
    """Rows of the runs ``indices`` (the unit of work sent to a worker); ``stop``, a
    :class:`threading.Event` (the threaded sweep's): the rows done before it was set."""
    engine = _engine(scenario)
    rows = []
    for i in indices:
        if stop is not None and stop.is_set():
            break
        rows.append(run_one(scenario, spec, seed, int(i), engine=engine))
    return rows
