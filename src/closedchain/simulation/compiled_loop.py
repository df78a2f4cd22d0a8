"""Compiled closed loop: plant + saturating torque integrators + controller in one C call.

:func:`~.compiled_step.step_function` writes one control period of :func:`closedchain.simulate`
on a :class:`~.reduced_plant.ReducedPlant` as a CasADi SX function from the same code the
numpy loop runs; ``step.mapaccum`` rolls it out over all samples of a run, so 1 s at
1 kHz is ONE call into generated C (:class:`CompiledClosedLoop`). The trigonometric
simplification and the compilation are those of :mod:`closedchain.control.compiled`.
The reference (the controller's own generator, sampled in Python) is tabulated once per
(trajectory, set-points, duration) and reused.

:meth:`CompiledClosedLoop.simulate` returns the same :class:`~.result.SimulationResult`
as :func:`closedchain.simulate` (agreement ~1e-13 relative), with two documented
differences: the rows are computed first and failures found afterwards (the first sample
the cheap tests flag - a non-finite value or the conditioning bound - is re-checked with
the reference plant and controller, so status, message and the truncated arrays are the
reference's), and ``condition_number`` holds the bound ``||Phi||_F ||Phi^-1||_F``
(between cond_2(Phi) and n cond_2(Phi)) unless ``exact_condition=True`` (which evaluates
the reference's cond per sample, slow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import positive
from ..control import TrajectoryForceController
from ..control.compiled import Library, build_library
from ..errors import ParameterError
from ..model.internal import internal_matrix, internal_names
from ..model.statics import STATIC_COND_LIMIT, assemble
from .compiled_step import StepLayout, first_failure, start_function, step_function, suspect_samples
from .reduced_plant import ReducedPlant
from .result import RunLayout, SimulationResult
from .simulate import start_state, start_torques

__all__ = ["CompiledClosedLoop", "Rollout", "reference_table", "simulate_compiled"]


def reference_table(controller, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(references (n, reference size), desired pose jets (n, 2, pose size): pose and rate,
    internal set-points (n, n_int)) of the controller's task at ``times`` (s)."""
    size = controller.system.mechanism.object.pose_size
    samples = [controller.reference.sample(t) for t in times]
    references = np.array([s.vector() for s in samples])
    poses = np.array([s.sample.pose_jet(size)[0:2] for s in samples])
    internal = np.array([s.internal[0] for s in samples])
    return references, poses, internal


def _hashable(value) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


@dataclass(frozen=True)
class Rollout:
    """Raw output of one compiled rollout of ``n`` samples (time-major arrays): states (n,
    state size): x at each sample (x_0 first); u (n, n_q) N m/s; cond (n,) the bound on
    cond(Phi); observed (n, observed size): see :class:`~.compiled_step.StepLayout`;
    final: the state one period after the last sample."""

    states: np.ndarray
    u: np.ndarray
    cond: np.ndarray
    observed: np.ndarray
    final: np.ndarray


@dataclass(frozen=True)
class CompiledClosedLoop:
    """The sampled-data loop of :func:`closedchain.simulate` compiled for ``plant`` and
    ``controller`` (see the module docstring).

    plant: a :class:`ReducedPlant` (method "rk4"; its model, torque limit and substeps
    are compiled in). controller: a :class:`TrajectoryForceController` (its nominal model,
    gains and cond limit). control_period: s. backend: "auto", "c" or "vm". A rollout of
    ``n`` samples is compiled on first use for that ``n`` (then cached on disk). No input
    delay (``simulate``'s ``input_delay`` = 0).
    """

    plant: ReducedPlant
    controller: TrajectoryForceController
    control_period: float = 1e-3
    backend: str = "auto"
    step: ca.Function = field(init=False, repr=False, compare=False)
    layout: StepLayout = field(init=False, repr=False, compare=False)
    _libraries: dict = field(init=False, repr=False, compare=False, default_factory=dict)
    _tables: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.plant, ReducedPlant):
            raise ParameterError(f"plant = {type(self.plant).__name__}: the compiled closed "
                                 "loop needs a ReducedPlant")
        if not isinstance(self.controller, TrajectoryForceController):
            raise ParameterError(f"controller = {type(self.controller).__name__}: the compiled "
                                 "closed loop compiles a TrajectoryForceController")
        object.__setattr__(self, "control_period",
                           positive(self.control_period, "control_period", "s"))
        object.__setattr__(self, "layout", StepLayout.of(self.plant))
        object.__setattr__(self, "step", step_function(self.plant, self.controller,
                                                       self.control_period))

    def library(self, samples: int | None) -> Library:
        """The compiled ``rollout`` of ``samples`` control samples (None: ``start``)."""
        if samples not in self._libraries:
            function = (start_function(self.plant, self.controller) if samples is None else
                        self.step.mapaccum("rollout", samples))
            self._libraries[samples] = build_library([function], backend=self.backend)
        return self._libraries[samples]

    def initial_state(self, initial_position, initial_torques="equilibrium",
                      self_motion=()) -> np.ndarray:
        """x0 of :func:`closedchain.simulate`: at rest with the object at ``initial_position``.

        Raises as the reference does (unreachable start, singular statics, torques over the
        limit); the default "equilibrium" torques come from the compiled ``start``, other
        choices (and ill-conditioned starts) from the reference.
        """
        plant, controller = self.plant, self.controller
        if not (isinstance(initial_torques, str) and initial_torques == "equilibrium"):
            return self._chart_state(*start_state(plant, controller, initial_position,
                                                  self_motion=self_motion,
                                                  initial_torques=initial_torques))
        mech = plant.model
        q, pose = assemble(mech, initial_position, self_motion, what="initial_position")
        motion = np.asarray(self_motion, dtype=float).reshape(len(mech.self_motion))
        force_d, _ = controller.force_setpoint(0.0)
        x0, cond = self.library(None).fast["start"](pose, motion, np.asarray(force_d, float),
                                                    float(mech.object.mass))
        if not (cond < STATIC_COND_LIMIT and np.all(np.isfinite(x0))):   # the reference decides
            return self._chart_state(*start_state(plant, controller, pose, self_motion=motion))
        start_torques(plant, controller, q, pose, x0[self.layout.tau])      # the torque limits
        return x0

    def _chart_state(self, q, pose, tau) -> np.ndarray:
        data = self.plant.reset(q, pose, tau)
        return np.concatenate([data.state, data.tau])

    def rollout(self, x0, references, parameters) -> Rollout:
        """Run ``len(references)`` samples from x0 in one call; references (n, reference
        size), parameters (n, 1 + 2 n_q) (mass, noise) per sample. No failure checks."""
        references = np.ascontiguousarray(references, dtype=float)
        parameters = np.ascontiguousarray(parameters, dtype=float)
        samples = references.shape[0]
        x0 = np.ascontiguousarray(x0, dtype=float)
        after, u, cond, observed = self.library(samples).fast["rollout"](x0, references,
                                                                          parameters)
        states = np.empty_like(after)
        states[0] = x0
        states[1:] = after[:-1]
        return Rollout(states, u, np.ravel(cond), observed, after[-1].copy())

    def table(self, samples: int):
        """Reference table of ``samples`` samples (cached per trajectory and set-points)."""
        controller = self.controller
        key = (controller.trajectory, controller.force_setpoint,
               controller.self_motion_setpoint, samples)
        times = np.arange(samples) * self.control_period
        if not _hashable(key):
            return reference_table(controller, times)
        if key not in self._tables:
            tables = reference_table(controller, times)
            for table in tables:
                table.setflags(write=False)
            self._tables[key] = tables
        return self._tables[key]

    def simulate(self, *, initial_position, duration: float, initial_torques="equilibrium",
                 self_motion=(), exact_condition: bool = False) -> SimulationResult:
        """:func:`closedchain.simulate` of this plant and controller, compiled (same
        arguments and result; bad arguments and an unreachable or singular start raise
        before the run, as there)."""
        controller, period = self.controller, self.control_period
        duration = positive(duration, "duration", "s")
        if period > duration:
            raise ParameterError(
                f"control_period = {period:g} s: expected at most the duration {duration:g} s")
        samples = int(round(duration / period)) + 1
        x0 = self.initial_state(initial_position, initial_torques, self_motion)
        references, poses, internal_d = self.table(samples)
        parameters = np.tile(self.layout.parameters_of(self.plant.model.object.mass),
                             (samples, 1))
        run = self.rollout(x0, references, parameters)
        suspects = suspect_samples(controller, run.u, run.cond, run.states, run.observed)
        if len(suspects) and suspects[0] == 0:          # the reference's singular-start error
            layout = self.layout
            controller.evaluate(0.0, np.concatenate([run.observed[0, layout.q],
                                                     run.observed[0, layout.q_dot],
                                                     x0[layout.tau]]))
        end, message = first_failure(self.plant, controller, run.states, suspects, period)
        return self._result(run, poses, internal_d, end, message, exact_condition)

    def _result(self, run: Rollout, poses, internal_d, end: int, message: str,
                exact_condition: bool) -> SimulationResult:
        layout, mech = self.layout, self.plant.model
        observed, states = run.observed[:end], run.states[:end]
        definition = self.controller.internal_forces
        pose, wrenches = observed[:, layout.pose_slice], observed[:, layout.wrenches]
        internal = np.array([internal_matrix(mech, definition, p) @ w
                             for p, w in zip(pose, wrenches)]).reshape(end, mech.internal_count)
        if exact_condition:
            condition = np.array([np.linalg.cond(self.controller.linearization.Phi(x)) for x in
                                  np.column_stack([observed[:, layout.q], observed[:, layout.q_dot],
                                                   states[:, layout.tau]])])
        else:
            condition = run.cond[:end].copy()
        return SimulationResult(
            time=np.arange(end) * self.control_period, pose=pose.copy(),
            pose_desired=poses[:end, 0].copy(), pose_rate=observed[:, layout.pose_dot].copy(),
            pose_rate_desired=poses[:end, 1].copy(), theta=observed[:, layout.q].copy(),
            theta_dot=observed[:, layout.q_dot].copy(), torque=states[:, layout.tau].copy(),
            torque_rate=run.u[:end].copy(), wrenches=wrenches.copy(), internal=internal,
            internal_desired=internal_d[:end].copy(), condition_number=condition,
            closure_error=np.zeros(end),
            layout=RunLayout.of(mech, internal_names(mech, definition)),
            torque_limit=self.plant.torque_limit, control_period=self.control_period,
            reports_closure=False, status="success" if not message else "failed",
            message=message)


_LOOPS: dict = {}


def simulate_compiled(plant: ReducedPlant, controller: TrajectoryForceController, *,
                      initial_position, duration: float, control_period: float = 1e-3,
                      initial_torques="equilibrium", self_motion=(), backend: str = "auto",
                      exact_condition: bool = False) -> SimulationResult:
    """:func:`closedchain.simulate` through a (cached) :class:`CompiledClosedLoop`."""
    key = (plant, controller, float(control_period), backend)
    loop = _LOOPS.get(key) if _hashable(key) else None
    if loop is None:
        loop = CompiledClosedLoop(plant, controller, control_period, backend)
        if _hashable(key):
            if len(_LOOPS) >= 32:
                _LOOPS.clear()
            _LOOPS[key] = loop
    return loop.simulate(initial_position=initial_position, duration=duration,
                         initial_torques=initial_torques, self_motion=self_motion,
                         exact_condition=exact_condition)
