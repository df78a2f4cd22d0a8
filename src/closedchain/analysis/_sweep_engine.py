"""Private helpers of :mod:`closedchain.analysis.sweep_engine` (the public module is the API):
the per-process engines (one per scenario: its compiled rollouts and reference tables) and
the warm-up of one, a run's row before its rollout, and the full rollout's tolerances and
numpy metrics."""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..control import ConstantForce, TrajectoryForceController
from ..control.augmented import integral_channel_gains
from ..control.compiled import load_library
from ..control.inertial import FIRST_MOMENT_PARAMETERS, INERTIAL_PARAMETERS
from ..control.outputs import ChannelKind, ExtendedSystem
from ..simulation.compiled_loop import reference_table
from ..simulation.compiled_step import (
    StepLayout,
    compiled_start,
    gain_vector,
    start_function,
    step_function,
    step_library,
    with_object_mass,
)
from ..simulation.plants import make_plant
from ..simulation.reduced_plant import ReducedPlant
from ..simulation.simulate import delay_periods
from ._sweep_cache import cached_reference_table, cached_summary_library
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .sweep_spec import METRICS, RunParameters, parameter_columns
from .sweep_summary import summary_step_function, window_counts, windows as window_table

if TYPE_CHECKING:
    from .scenario import Scenario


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
    force_start: int = field(init=False)  # the reference's first internal set-point column
    _controller: TrajectoryForceController | None = None
    _rollouts: dict = field(default_factory=dict)
    #: held while a controller or a rollout is built on first use (the threaded sweep's
    #: threads share this engine: one build, not one per thread)
    _build_lock: threading.RLock = field(default_factory=threading.RLock, repr=False)
    _tables: dict = field(default_factory=dict)
    _counts: dict = field(default_factory=dict)  # (period, samples) -> the windows' counts
    _plants: dict = field(default_factory=dict)
    _gains: dict = field(default_factory=dict)
    #: per thread: {(layout, period, delay, samples): _RunInputs} (:meth:`run_inputs`)
    _local: threading.local = field(default_factory=threading.local, repr=False)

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
        self.force_start = 4 * len(self.system.third_order)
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

                    def build() -> list:
                        step = step_function(self.plant, self.controller, layout=layout)
                        return [
                            summary_step_function(self.plant, self.controller, step=step, layout=layout),
                            start_function(self.plant, self.controller),
                        ]

                    self._rollouts[key] = cached_summary_library(self.scenario, layout, build)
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

            def make() -> tuple:
                references, poses, _, refused = reference_table(self.controller, np.arange(samples) * period)
                return references, np.ascontiguousarray(poses[:, 0, :]), refused

            references, poses, refused = cached_reference_table(self.scenario, period, samples, make)
            time = np.arange(len(references)) * period
            self._tables[key] = (
                references,
                poses,
                window_table(time, (TRACKING_AFTER, FORCE_AFTER[0]), self.scenario.limits),
                refused,
            )
        return self._tables[key]

    def window_counts(self, period: float, samples: int) -> tuple[float, float]:
        """:meth:`table`'s :func:`~.sweep_summary.window_counts`, counted once per table."""
        if (period, samples) not in self._counts:
            self._counts[period, samples] = window_counts(self.table(period, samples)[2])
        return self._counts[period, samples]

    def references(self, period: float, samples: int, force) -> np.ndarray:
        """The reference table with the run's constant internal set-point ``force`` (a new
        array)."""
        return self._with_force(self.table(period, samples)[0].copy(), force)

    def _with_force(self, references: np.ndarray, force) -> np.ndarray:
        """``references`` with its internal set-point columns ``force`` and their rates 0
        (in place)."""
        start = self.force_start
        references[:, start : start + len(force)] = force
        references[:, start + len(force) : start + 2 * len(force)] = 0.0
        return references

    def run_inputs(self, layout: StepLayout, period: float, delay: float, samples: int) -> "_RunInputs":
        """This THREAD's reusable summary-call inputs of runs of ``samples`` at ``period``
        (s) with input ``delay`` (s) under ``layout``: the reference table and p, made once
        and refilled by each run (:meth:`_RunInputs.references_for`,
        :meth:`_RunInputs.parameters_for`), so a run copies neither table (~0.1 ms)."""
        cache = self._local.__dict__.setdefault("inputs", {})
        key = (layout, period, delay, samples)
        inputs = cache.get(key)
        if inputs is None:
            if len(cache) >= 16:
                cache.clear()
            # the set-point's rate columns 0 once: a run refills only the set-point
            references = self._with_force(self.table(period, samples)[0].copy(), np.zeros(layout.internal))
            remainder = delay_periods(delay, period)[1] if delay else 0.0
            rigid = layout.rigid
            parameters = layout.parameters_of(
                1.0,
                period,
                None,
                len(references),
                gains=self.gains(period, delay),
                remainder=remainder,
                inertia=1.0 if rigid else None,
            )
            inputs = cache[key] = _RunInputs(self, layout, references, parameters)
        return inputs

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


@dataclass(frozen=True)
class _RunInputs:
    """One thread's summary-call inputs for one (layout, period, delay, run length), refilled
    run after run: the reference table (samples, reference size) and p (samples,
    parameters) of :class:`~closedchain.simulation.compiled_step.StepLayout`. Valid until
    the thread's next run: a call reads them and keeps nothing."""

    engine: _Engine
    layout: StepLayout
    references: np.ndarray
    parameters: np.ndarray

    def references_for(self, force) -> np.ndarray:
        """The table with the run's internal set-point ``force`` (N; in place; rates 0)."""
        start = self.engine.force_start
        self.references[:, start : start + len(force)] = force
        return self.references

    def parameters_for(self, mass: float, noise, inertia: float | None) -> np.ndarray:
        """p with the run's ``mass`` (kg), ``noise`` (samples, 2 n_q) and ``inertia``
        (kg m^2 or None; in place)."""
        return self.layout.set_run(self.parameters, mass, noise, inertia)


_ENGINES: dict = {}


def _engine(scenario: Scenario) -> _Engine:
    """The scenario's engine in this process (made on first use; at most 8 kept)."""
    key = repr(scenario)
    if key not in _ENGINES:
        if len(_ENGINES) >= 8:
            _ENGINES.clear()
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
