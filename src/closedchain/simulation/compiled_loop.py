"""Compiled closed loop: plant + saturating torque integrators + controller in one C call.

:func:`~.compiled_step.step_function` writes one control period of :func:`closedchain.simulate`
on a :class:`~.reduced_plant.ReducedPlant` as a CasADi SX function from the same code the
numpy loop runs; a runtime-length scan in C (:func:`~.compiled_step.step_library`) rolls it
out over all samples of a run, so 1 s at 1 kHz is ONE call into generated C
(:class:`CompiledClosedLoop`), and one compilation serves every duration and period. The
graph rewriting and the compilation are those of :mod:`closedchain.control.compiled`.
The reference (the controller's own generator, sampled in Python) is tabulated once per
(trajectory, set-points, period, duration) and reused.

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

from ..control import TrajectoryForceController
from ..control.actuator_loss import FailoverController
from ..control.compiled import Library, reference_size
from ..errors import ClosedChainError
from ._compiled_failure import FailureRun, unwrap
from ._compiled_rollout import Rollout, loop_result, run_rollout
from ._compiled_run import build_loop, checked_timing, simulate_loop
from ._compiled_start import equilibrium_start
from .compiled_step import StepLayout, _hashable, gain_vector
from .limits import RunLimits
from .reduced_plant import ReducedPlant, ReducedPlantData
from .result import SimulationResult
from .simulate import start_state

__all__ = ["CompiledClosedLoop", "Rollout", "reference_table", "simulate_compiled"]


def reference_table(controller, times, *, vector=None, width: int | None = None) -> tuple:
    """(references (k, reference size), desired pose jets (k, 2, pose size): pose and rate,
    internal set-points (k, n_int), error) of the controller's task at ``times`` (s): k =
    len(times), error None, or k the first sample whose reference the controller's own
    generator refuses (a desired pose out of reach or singular) and ``error`` its
    :class:`~closedchain.errors.ClosedChainError` (the reference run fails there).
    ``vector``, ``width``: each sample's reference input and its size (default
    :meth:`~closedchain.control.ChannelReference.vector`, the paper's law's).

    Parameters
    ----------
    controller : TrajectoryForceController
        Its reference generator and channels.
    times : array_like, shape (n,)
        s.
    vector, width : callable and int, optional
        ``vector(reference)``, an ndarray of ``width`` entries (default
        :func:`~closedchain.control.compiled.reference_size`: 4 n_third + 2 n_int).

    Returns
    -------
    references : ndarray, shape (k, width)
    poses : ndarray, shape (k, 2, pose_size)
        The desired pose and its rate, m [, rad], m/s [, rad/s].
    internal : ndarray, shape (k, n_int)
        The internal set-points, N.
    error : ClosedChainError or None
    """
    mech = controller.system.mechanism
    size = mech.object.pose_size
    samples, error = [], None
    for t in times:
        try:
            samples.append(controller.reference.sample(t))
        except ClosedChainError as failure:
            error = failure
            break
    if width is None:
        width = reference_size(controller)
    references = np.array([s.vector() if vector is None else vector(s) for s in samples]).reshape(
        len(samples), width
    )
    poses = np.array([s.sample.pose_jet(size)[0:2] for s in samples]).reshape(len(samples), 2, size)
    internal = np.array([s.internal[0] for s in samples]).reshape(
        len(samples), len(controller.system.internal)
    )
    return references, poses, internal, error


@dataclass(frozen=True)
class CompiledClosedLoop:
    """The sampled-data loop of :func:`closedchain.simulate` compiled for ``plant`` and
    ``controller`` (see the module docstring).

    plant: a :class:`ReducedPlant` (method "rk4"; its model, torque limit and substeps
    are compiled in). controller: a :class:`TrajectoryForceController` (its nominal model,
    gains and cond limit). control_period: s. backend: "auto", "c" or "vm". The step is
    compiled once (cached in this process and on disk) for every run length, period and
    gain design (:func:`~.compiled_step.step_library`). input_delay: s, as ``simulate``'s
    (its whole periods compiled in as the state's queue of pending commands). An
    :class:`~closedchain.control.augmented.AugmentedController` with integral action
    and/or an estimator (``[adaptation]``: the mass estimator, or the inertial least
    squares with its theta and covariance) runs with its memory in the step's state (the
    result's ``controller_memory`` is read back from it,
    :func:`~._step_memory.step_memories`; :attr:`layout` names its slices). failover: a
    :class:`~closedchain.control.actuator_loss.FailoverController` of ``controller``:
    its declared actuator failure (at a control sample) fails the plant's joint and
    switches the law there (:mod:`._compiled_failure`; :func:`simulate_compiled` takes
    the scenario's FailingPlant and FailoverController).

    Parameters
    ----------
    plant : ReducedPlant
    controller : TrajectoryForceController
    control_period, input_delay : float
        s.
    backend : str
    failover : FailoverController, optional

    Attributes
    ----------
    layout : StepLayout
    library : Library
        The compiled step (:func:`~.compiled_step.step_library`).
    after : Library or None
        The step after the failure sample (with a ``failover``).

    Raises
    ------
    ParameterError
        Another plant or controller kind, a period or delay out of range, a foreign failover.
    """

    plant: ReducedPlant
    controller: TrajectoryForceController
    control_period: float = 1e-3
    backend: str = "auto"
    input_delay: float = 0.0
    failover: FailoverController | None = None
    layout: StepLayout = field(init=False, repr=False, compare=False)
    library: Library = field(init=False, repr=False, compare=False)
    after: Library | None = field(init=False, repr=False, compare=False, default=None)
    _failure: FailureRun | None = field(init=False, repr=False, compare=False, default=None)
    _tables: dict = field(init=False, repr=False, compare=False, default_factory=dict)
    _starts: dict = field(init=False, repr=False, compare=False, default_factory=dict)
    _remainder: float = field(init=False, repr=False, compare=False, default=0.0)

    def _checked_timing(self) -> int:
        """Check the plant, the period and the delay (one line each), keep the delay's
        remainder; the pending commands' slots the delay needs (0 without one)."""
        return checked_timing(self)

    def __post_init__(self):
        build_loop(self)

    @property
    def step(self) -> ca.Function:
        """The step function (as compiled: ``casadi.external``, or the SX function on the VM)."""
        return self.library.functions["step"]

    def initial_state(self, initial_position, initial_torques="equilibrium", self_motion=()) -> np.ndarray:
        """x0 of :func:`closedchain.simulate`: at rest with the object at ``initial_position``.

        Raises as the reference does (unreachable start, singular statics, torques over the
        limit); the default "equilibrium" torques come from the compiled ``start``, other
        choices (and ill-conditioned starts) from the reference.

        Parameters
        ----------
        initial_position : array_like, shape (pose_size,)
            m [, rad].
        initial_torques : str or array_like, shape (n_q,)
            "equilibrium", "zero" or the torques, N m.
        self_motion : array_like, shape (n_self,)
            rad.

        Returns
        -------
        ndarray, shape (n_x,)
            The step's state (:attr:`StepLayout.state` entries).
        """
        plant, controller = self.plant, self.controller
        if not (isinstance(initial_torques, str) and initial_torques == "equilibrium"):
            return self._chart_state(
                *start_state(
                    plant,
                    controller,
                    initial_position,
                    self_motion=self_motion,
                    initial_torques=initial_torques,
                )
            )
        return equilibrium_start(self, initial_position, self_motion)

    def _chart_state(self, q, pose, tau) -> np.ndarray:
        data = self.plant.reset(q, pose, tau)
        return self.layout.start_of(self.controller, np.concatenate([data.state, data.tau]))

    def parameters(self, samples: int, noise=None) -> np.ndarray:
        """p (samples, ·) of this loop's runs: the plant's mass, the period, ``noise``
        (default none), the controller's gains, the delay's remainder and the plant's
        inertia (a rigid object's) (:meth:`~.compiled_step.StepLayout.parameters_of`).

        Parameters
        ----------
        samples : int
        noise : ndarray, shape (samples, 2 n_q), optional
            On [q, q_dot], rad, rad/s; None: none.

        Returns
        -------
        ndarray, shape (samples, n_p)
            :attr:`StepLayout.parameters` entries per row.
        """
        obj = self.plant.model.object
        return self.layout.parameters_of(
            obj.mass,
            self.control_period,
            noise,
            samples,
            remainder=self._remainder,
            gains=gain_vector(self.controller.gains, getattr(self.controller, "integral_gains", None)),
            inertia=getattr(obj, "inertia", None),
        )

    def rollout(self, x0, references, parameters) -> Rollout:
        """Run ``len(references)`` samples from x0 in one call; references (n, reference
        size), parameters (n, ·) per sample (mass, period, noise, gains, the delay's
        remainder: see :class:`~.compiled_step.StepLayout`, :meth:`parameters`). No
        failure checks. With a ``failover``: two calls, split at the failure sample (the
        state there with the joint's torque failed).

        Parameters
        ----------
        x0 : array_like, shape (n_x,)
        references : array_like, shape (n, reference_size)
        parameters : array_like, shape (n, n_p)

        Returns
        -------
        Rollout
        """
        if self._failure is None:
            return run_rollout(self.library, x0, references, parameters)
        k = min(self._failure.sample, len(references))
        before = run_rollout(self.library, x0, references[:k], parameters[:k])
        failed = run_rollout(
            self.after, self._failure.failed(before.final, self.layout), references[k:], parameters[k:]
        )
        return Rollout(
            np.concatenate([before.states, failed.states]),
            np.concatenate([before.u, failed.u]),
            np.concatenate([before.cond, failed.cond]),
            np.concatenate([before.observed, failed.observed]),
            failed.final,
        )

    def table(self, samples: int):
        """:func:`reference_table` of ``samples`` samples (cached per trajectory, set-points
        and length).

        Parameters
        ----------
        samples : int
            k, at t = 0, h, ..., (k - 1) h.

        Returns
        -------
        tuple
            :func:`reference_table`'s (its arrays read-only where cached).
        """
        controller = self.controller
        key = (
            controller.trajectory,
            controller.force_setpoint,
            controller.self_motion_setpoint,
            self.control_period,
            samples,
        )
        times = np.arange(samples) * self.control_period
        if not _hashable(key):
            return self._tabulate(times)
        if key not in self._tables:
            tables = self._tabulate(times)
            for table in tables[:3]:
                table.setflags(write=False)
            self._tables[key] = tables
        return self._tables[key]

    def _tabulate(self, times) -> tuple:
        return reference_table(self.controller, times)

    def simulate(
        self,
        *,
        initial_position,
        duration: float,
        initial_torques="equilibrium",
        self_motion=(),
        limits: RunLimits | None = None,
        exact_condition: bool = False,
    ) -> SimulationResult:
        """:func:`closedchain.simulate` of this plant and controller, compiled (same
        arguments and result: its failures and tolerances by :mod:`.compiled_checks` and
        :func:`~.simulate.judge`; bad arguments and an unreachable or singular start raise
        before the run, as there).

        Parameters
        ----------
        initial_position, duration, initial_torques, self_motion, limits : see simulate
            As :func:`closedchain.simulate`'s (m, rad, s, N m).
        exact_condition : bool
            The reference's cond_2(Phi) per sample (slow) instead of the bound.

        Returns
        -------
        SimulationResult

        Raises
        ------
        ParameterError
            A bad duration, a period over it, a delay not under it (and the start's errors).
        """
        return simulate_loop(
            self,
            initial_position=initial_position,
            duration=duration,
            initial_torques=initial_torques,
            self_motion=self_motion,
            limits=limits,
            exact_condition=exact_condition,
        )

    def _result(self, run, poses, internal_d, end, message, failure, exact_condition) -> SimulationResult:
        """The run's result (:func:`._compiled_rollout.loop_result`); a hook that subclasses
        override (:class:`~.compiled_torque.CompiledTorqueLoop` zeroes ``torque_rate``)."""
        return loop_result(self, run, poses, internal_d, end, message, failure, exact_condition)

    def _measured(self, x0) -> np.ndarray:
        """The controller's state [q, q_dot, tau] at the chart state x0."""
        seen = self.plant.observe(ReducedPlantData(x0[self.layout.chart].copy(), x0[self.layout.tau].copy()))
        return seen.controller_state


_LOOPS: dict = {}


def simulate_compiled(
    plant: ReducedPlant,
    controller: TrajectoryForceController,
    *,
    initial_position,
    duration: float,
    control_period: float = 1e-3,
    initial_torques="equilibrium",
    self_motion=(),
    backend: str = "auto",
    limits: RunLimits | None = None,
    input_delay: float = 0.0,
    exact_condition: bool = False,
) -> SimulationResult:
    """:func:`closedchain.simulate` through a (cached) :class:`CompiledClosedLoop`; a
    scenario's FailingPlant and FailoverController (a declared actuator failure) run as
    its ``failover``.

    Parameters
    ----------
    plant : ReducedPlant or FailingPlant
    controller : TrajectoryForceController or FailoverController
    initial_position, duration, control_period, initial_torques, self_motion : see simulate
        As :func:`closedchain.simulate`'s.
    backend, input_delay : see CompiledClosedLoop
    limits, exact_condition : see CompiledClosedLoop.simulate

    Returns
    -------
    SimulationResult
    """
    plant, controller, failover = unwrap(plant, controller)
    key = (plant, controller, float(control_period), backend, input_delay, failover)
    loop = _LOOPS.get(key) if _hashable(key) else None
    if loop is None:
        loop = CompiledClosedLoop(plant, controller, control_period, backend, input_delay, failover)
        if _hashable(key):
            if len(_LOOPS) >= 32:
                _LOOPS.clear()
            _LOOPS[key] = loop
    return loop.simulate(
        initial_position=initial_position,
        duration=duration,
        initial_torques=initial_torques,
        self_motion=self_motion,
        limits=limits,
        exact_condition=exact_condition,
    )
