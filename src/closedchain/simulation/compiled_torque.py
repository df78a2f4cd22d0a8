"""Compiled closed loop of the torque-commanding baselines: plant + clipped torque + law in
one C call.

The compiled loop of the paper's law (:mod:`.compiled_loop`, :mod:`.compiled_step`)
integrates a torque rate u; the baselines of :mod:`closedchain.control.baselines` command
the torques themselves, which replace the torque state at each sample, clipped at the
limit, and are held over the period (:func:`closedchain.simulate`). Here that loop is one
CasADi step, mirroring the step graph of :func:`~.compiled_step.step_function`,

    step(x, reference, p) -> (x_next, tau_cmd, blocks, observed)

* x, p, observed: as :class:`~.compiled_step.StepLayout` names them (the layout's gain
  slots are unused: the baselines' PD gains are compiled in); with an input delay the
  queue holds the pending torque commands (a start with none pending holds the start
  torques, as ``simulate``'s zero torque rates do);
* ``tau_cmd`` from the law's own graph,
  :meth:`~closedchain.control.baselines.ComputedTorqueBase.torque_graph` (the same code as
  its ``evaluate``, at the measured state ``[q + noise, q_dot + noise, tau]``), with the
  reference input :meth:`~closedchain.control.baselines.ComputedTorqueBase.torque_reference`
  (tabulated once per task by :func:`~.compiled_loop.reference_table`);
* the torque state ``clip_torque(tau_cmd, limit)`` (:func:`~.plant.clip_torque`, as
  ``simulate`` applies a torque command) and the chart state advanced by the plant's own
  :func:`~.plant.rk4_period` with that torque held (``plant.torque_at`` with u = 0);
* ``blocks``: the entries of the matrices whose conditioning the law checks; the loop
  takes their 2-norm condition numbers with numpy's SVD after the rollout, so
  ``condition_number`` is the reference's own (no bound).

Compiled for the minimum-norm and algebraic-force computed torque, the LQR and the
leader-follower; the QPs (``optimal_load``, a solver with bounds) have no graph and run with
:func:`closedchain.simulate`. Failures are found after the rollout as in the compiled loop
(:mod:`.compiled_checks`: the reference plant and controller decide at the suspect
samples). The library is found by a description of the plant and the law
(:func:`~closedchain.control.compiled.model_library`): a second process loads it without
building the graph.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import cast

import casadi as ca
import numpy as np

from ..control.baselines import ComputedTorqueBase
from ..control.compiled import Library, Scan, model_key, model_library
from ..errors import ParameterError
from ..model._linalg import condition_numbers
from .compiled_loop import CompiledClosedLoop, Rollout, reference_table
from ._step_graph import _object_of, plant_parts
from .compiled_step import StepLayout, _hashable, with_object_mass
from .plant import clip_torque, rk4_period
from .reduced_plant import ReducedPlant
from ._torque_law import _block_shapes, _law, law_description

__all__ = [
    "CompiledTorqueLoop",
    "compiles_torque_law",
    "simulate_torque_compiled",
    "torque_step_function",
    "torque_step_library",
]


def compiles_torque_law(controller) -> bool:
    """Whether ``controller`` has a law graph (a baseline whose law is algebra, not a QP).

    Parameters
    ----------
    controller : Controller

    Returns
    -------
    bool
        A :class:`~closedchain.control.baselines.ComputedTorqueBase` overriding
        ``torque_graph``.
    """
    return isinstance(controller, ComputedTorqueBase) and (
        type(controller).torque_graph is not ComputedTorqueBase.torque_graph
    )


def torque_step_function(
    plant: ReducedPlant, controller, *, simplify: bool = True, layout: StepLayout | None = None
) -> ca.Function:
    """``step(x, reference, p) -> (x_next, tau_cmd, blocks, observed)`` (module docstring).

    Parameters
    ----------
    plant : ReducedPlant
        Method "rk4"; its model, torque limit and substeps are compiled in.
    controller : ComputedTorqueBase
        A baseline with a law graph (:func:`compiles_torque_law`).
    simplify : bool
        Rewrite the parts (:func:`~closedchain.control.compiled.optimize`).
    layout : StepLayout, optional
        Default :meth:`StepLayout.of` the plant (``slots``: an input delay's queue).

    Returns
    -------
    casadi.Function
        ``step(x (n_x), reference (torque_reference_size), p (n_p)) -> (x_next (n_x),
        tau (n_q) N m, blocks, observed)``.

    Raises
    ------
    ParameterError
        A plant method other than "rk4".
    """
    if plant.method != "rk4":
        raise ParameterError(f"compiled closed loop: plant method = {plant.method!r}; only 'rk4' is compiled")
    layout = layout if layout is not None else StepLayout.of(plant)
    observe, derivative = plant_parts(plant, controller.internal_forces, simplify)
    law, _, _ = _law(controller, simplify)
    x = ca.SX.sym("x", layout.state)
    reference = ca.SX.sym("reference", controller.torque_reference_size())
    p = ca.SX.sym("p", layout.parameters)
    mass, inertia = _object_of(layout, p)  # the plant object's runtime parameters
    obj = mass if inertia is None else ca.vertcat(mass, inertia)
    splant = with_object_mass(plant, mass, inertia)
    period, n, noise = p[1], layout.joints, p[layout.noise]
    state, tau = x[layout.chart], x[layout.tau]
    observed = observe(state, tau, obj)
    measured = ca.vertcat(observed[layout.q] + noise[0:n], observed[layout.q_dot] + noise[n:], tau)
    command, blocks = law(measured, reference)
    limit, hold = ca.DM(splant.limits), ca.SX.zeros(n)
    rhs = lambda s, t: derivative(s, t, obj)  # noqa: E731
    # simulate's _apply: the torque state becomes the clipped command, then the plant
    # steps with a zero torque rate (plant.torque_at(tau, 0, s) = tau)
    queue = [x[layout.pending][k * n : (k + 1) * n] for k in range(layout.slots)] + [command]
    if not layout.slots:
        applied = clip_torque(command, limit)
        final = rk4_period(rhs, state, lambda s: splant.torque_at(applied, hold, s), period, splant.substeps)
        x_next = ca.vertcat(final, splant.torque_at(applied, hold, period))
    else:  # the input delay: the oldest pending command for r, the next for the rest
        r = p[layout.remainder]
        first, second = clip_torque(queue[0], limit), clip_torque(queue[1], limit)
        middle = rk4_period(rhs, state, lambda s: splant.torque_at(first, hold, s), r, splant.substeps)
        final = rk4_period(
            rhs, middle, lambda s: splant.torque_at(second, hold, s), period - r, splant.substeps
        )
        x_next = ca.vertcat(final, splant.torque_at(second, hold, period - r), *queue[1:])
    return ca.Function(
        "step",
        [x, reference, p],
        [x_next, command, blocks, observed],
        ["x", "reference", "p"],
        ["x_next", "tau", "blocks", "observed"],
        {"cse": True},
    )


def torque_step_library(
    plant: ReducedPlant, controller, *, backend: str = "auto", layout: StepLayout | None = None
) -> Library:
    """The compiled step, the start (:func:`~.compiled_step.start_function`) and the rollout
    scan of ``plant`` and ``controller``, as :func:`~.compiled_step.step_library` (the
    object's mass, a rigid object's inertia and the period are runtime inputs), found by
    ``law_description`` (the private ``_torque_law``) and the plant (mass and inertia set
    to 1) in the model cache.

    Parameters
    ----------
    plant : ReducedPlant
    controller : ComputedTorqueBase
    backend : str
        "auto", "c" or "vm".
    layout : StepLayout, optional
        As :func:`torque_step_function`'s.

    Returns
    -------
    Library
        Its ``step``, ``start`` and the scan ``rollout``.
    """
    from .compiled_step import start_function

    layout = layout if layout is not None else StepLayout.of(plant)
    key = model_key(
        "torque_step",
        with_object_mass(plant, 1.0, 1.0 if layout.rigid else None),
        law_description(controller),
        layout,
    )
    return model_library(
        key,
        lambda: [torque_step_function(plant, controller, layout=layout), start_function(plant, controller)],
        scans=[Scan("rollout", "step")],
        backend=backend,
    )


@dataclass(frozen=True)
class CompiledTorqueLoop(CompiledClosedLoop):
    """The sampled-data loop of :func:`closedchain.simulate` for a torque-commanding
    baseline (:func:`compiles_torque_law`) on a :class:`ReducedPlant` (method "rk4"),
    compiled (module docstring). Same arguments, result and failure handling as
    :class:`~.compiled_loop.CompiledClosedLoop`; ``torque_rate`` is zero (the command is a
    torque) and ``condition_number`` is the law's own.

    Parameters
    ----------
    plant, controller, control_period, backend, input_delay : see CompiledClosedLoop
        As :class:`~.compiled_loop.CompiledClosedLoop`'s; ``controller`` a baseline with a
        law graph. ``failover`` must be None (refused: this loop has no failure switch).

    Attributes
    ----------
    layout : StepLayout
        The step's slices (no controller memory).
    library : Library
        :func:`torque_step_library`'s.

    Raises
    ------
    ParameterError
        A controller without a law graph, a ``failover``; the timing errors of
        :class:`~.compiled_loop.CompiledClosedLoop`.
    """

    def __post_init__(self):
        if self.failover is not None:
            raise ParameterError(
                f"failover = {type(self.failover).__name__}: the compiled torque loop has no "
                "actuator-failure switch (a failover switches the paper's law: CompiledClosedLoop); "
                "expected None"
            )
        if not compiles_torque_law(self.controller):
            raise ParameterError(
                f"controller = {type(self.controller).__name__}: the compiled "
                "torque loop needs a baseline whose law has a graph (not a QP)"
            )
        object.__setattr__(self, "layout", StepLayout.of(self.plant, slots=self._checked_timing()))
        object.__setattr__(
            self,
            "library",
            torque_step_library(self.plant, self.controller, backend=self.backend, layout=self.layout),
        )

    def initial_state(self, initial_position, initial_torques="equilibrium", self_motion=()) -> np.ndarray:
        """x0 as :meth:`CompiledClosedLoop.initial_state`, the pending commands (with an
        input delay) the start torques.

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
        x0 = super().initial_state(initial_position, initial_torques, self_motion)
        layout = self.layout
        x0[layout.pending] = np.tile(x0[layout.tau], layout.slots)
        return x0

    def parameters(self, samples: int, noise=None) -> np.ndarray:
        """p (samples, ·): the plant's mass, the period, ``noise``, the delay's remainder
        and the plant's inertia (a rigid object's; the gain slots zero).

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
        layout, obj = self.layout, self.plant.model.object
        return layout.parameters_of(
            obj.mass,
            self.control_period,
            noise,
            samples,
            remainder=self._remainder,
            gains=np.zeros(layout.gains.stop - layout.gains.start),
            inertia=getattr(obj, "inertia", None),
        )

    def _tabulate(self, times) -> tuple:
        controller = cast(ComputedTorqueBase, self.controller)  # this loop's: a baseline
        return reference_table(
            controller, times, vector=controller.torque_reference, width=controller.torque_reference_size()
        )

    def rollout(self, x0, references, parameters) -> Rollout:
        """``len(references)`` samples from x0 in one call (as
        :meth:`CompiledClosedLoop.rollout`); ``u`` holds the commanded torques (N m,
        before the clip) and ``cond`` the law's condition number.

        Parameters
        ----------
        x0 : array_like, shape (n_x,)
        references : array_like, shape (n, torque_reference_size)
        parameters : array_like, shape (n, n_p)

        Returns
        -------
        Rollout
        """
        references = np.ascontiguousarray(references, dtype=float)
        parameters = np.ascontiguousarray(parameters, dtype=float)
        x0 = np.ascontiguousarray(x0, dtype=float)
        after, tau, blocks, observed = self.library.fast["rollout"](x0, references, parameters)
        states = np.empty_like(after)
        if len(after):
            states[0] = x0
            states[1:] = after[:-1]
        return Rollout(
            states,
            tau,
            self._conditions(np.reshape(blocks, (len(after), -1))),
            observed,
            after[-1].copy() if len(after) else x0.copy(),
        )

    def _conditions(self, blocks) -> np.ndarray:
        """The law's condition number per sample from its blocks' entries (k, ·)."""
        shapes, constant = _block_shapes(self.controller)
        if constant is not None:
            return np.full(len(blocks), float(constant))
        out, start = np.zeros(len(blocks)), 0
        for rows, cols in shapes:
            part = blocks[:, start : start + rows * cols].reshape(len(blocks), cols, rows)
            out = np.maximum(out, condition_numbers(np.swapaxes(part, 1, 2)))
            start += rows * cols
        return out

    def _result(self, run, poses, internal_d, end, message, failure, exact_condition):
        result = super()._result(run, poses, internal_d, end, message, failure, False)
        return dataclasses.replace(result, torque_rate=np.zeros_like(result.torque))


_LOOPS: dict = {}


def simulate_torque_compiled(
    plant: ReducedPlant,
    controller,
    *,
    initial_position,
    duration: float,
    control_period: float = 1e-3,
    initial_torques="equilibrium",
    self_motion=(),
    backend: str = "auto",
    limits=None,
    input_delay: float = 0.0,
    exact_condition: bool = True,
):
    """:func:`closedchain.simulate` of a torque-commanding baseline through a (cached)
    :class:`CompiledTorqueLoop` (``exact_condition``: accepted for the compiled loop's
    signature; the condition number is always the law's own).

    Parameters
    ----------
    plant : ReducedPlant
    controller : ComputedTorqueBase
    initial_position, duration, control_period, initial_torques, self_motion, backend : see simulate
        As :func:`closedchain.simulate`'s (s, m, rad, N m).
    limits : RunLimits, optional
    input_delay : float
        s.
    exact_condition : bool
        Not read.

    Returns
    -------
    SimulationResult
    """
    key = (plant, controller, float(control_period), backend, input_delay)
    loop = _LOOPS.get(key) if _hashable(key) else None
    if loop is None:
        loop = CompiledTorqueLoop(plant, controller, control_period, backend, input_delay)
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
    )
