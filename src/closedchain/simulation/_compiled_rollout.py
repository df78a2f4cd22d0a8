"""A compiled rollout (private: :class:`~.compiled_loop.CompiledClosedLoop` is the API).

Its raw output (:class:`Rollout`, re-exported by :mod:`.compiled_loop`), the one call into
the generated C that runs it (:func:`run_rollout`) and the
:class:`~.result.SimulationResult` made of its first samples (:func:`loop_result`), so
that the compiled loop's module stays small. The loop is passed in (its plant,
controller, layout, period and failover are read), never imported. Units: s, rad, m, N,
N m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from ..model._linalg import condition_numbers
from ..model.internal import internal_names
from ._step_memory import step_memories, theta_in_use
from .result import RunLayout, RunStatus, SimulationResult

if TYPE_CHECKING:
    from .compiled_loop import CompiledClosedLoop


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


def run_rollout(library, x0, references, parameters) -> Rollout:
    """``len(references)`` samples of ``library``'s rollout scan from x0 in one call (no
    failure checks): see :meth:`~.compiled_loop.CompiledClosedLoop.rollout`."""
    references = np.ascontiguousarray(references, dtype=float)
    parameters = np.ascontiguousarray(parameters, dtype=float)
    x0 = np.ascontiguousarray(x0, dtype=float)
    if not len(references):
        width = library.functions["step"].size1_out(3)
        return Rollout(
            np.empty((0, len(x0))),
            np.empty((0, library.functions["step"].size1_out(1))),
            np.empty(0),
            np.empty((0, width)),
            x0.copy(),
        )
    after, u, cond, observed = library.fast["rollout"](x0, references, parameters)
    states = np.empty_like(after)
    if len(after):
        states[0] = x0
        states[1:] = after[:-1]
    return Rollout(states, u, np.ravel(cond), observed, after[-1].copy() if len(after) else x0.copy())


def loop_result(
    loop: CompiledClosedLoop,
    run: Rollout,
    poses,
    internal_d,
    end: int,
    message: str,
    failure,
    exact_condition: bool,
) -> SimulationResult:
    """The :class:`~.result.SimulationResult` of ``loop``'s rollout ``run`` up to sample
    ``end`` (desired poses and internal set-points from the reference table; status,
    message and failure from the checks); see
    :meth:`~.compiled_loop.CompiledClosedLoop.simulate`."""
    layout, mech = loop.layout, loop.plant.model
    observed, states = run.observed[:end], run.states[:end]
    definition = loop.controller.internal_forces
    pose, wrenches = observed[:, layout.pose_slice], observed[:, layout.wrenches]
    internal = observed[:, layout.internal_slice]
    measured = np.column_stack([observed[:, layout.q], observed[:, layout.q_dot], states[:, layout.tau]])
    if exact_condition and loop.failover is not None:  # the switched law's own cond
        condition = np.array(
            [
                loop.failover.evaluate(k * loop.control_period, x).condition_number
                for k, x in enumerate(measured)
            ]
        )
    elif exact_condition:  # Phi of the law: with the estimate in use at each sample
        phis: Iterable[np.ndarray]
        augmented: Any = loop.controller  # an AugmentedController where it has memory
        if layout.adaptation:
            phis = (
                augmented.parametric.evaluate(x, estimate)[0]
                for x, estimate in zip(measured, states[:, layout.estimator.start])
            )
        elif layout.inertial:
            phis = (
                augmented.inertial.linearize(x, theta_in_use(augmented, theta)[0])[0]
                for x, theta in zip(measured, states[:, layout.theta])
            )
        else:
            phis = map(loop.controller.linearization.Phi, measured)
        # one batched SVD (inf where a Phi is singular or not finite, as no error)
        condition = condition_numbers(np.array(list(phis))) if end else np.zeros(0)
    else:
        condition = run.cond[:end]
    # views of this rollout's own arrays (made for this call); the cached tables copied
    return SimulationResult(
        time=np.arange(end) * loop.control_period,
        pose=pose,
        pose_desired=poses[:end, 0].copy(),
        pose_rate=observed[:, layout.pose_dot],
        pose_rate_desired=poses[:end, 1].copy(),
        theta=observed[:, layout.q],
        theta_dot=observed[:, layout.q_dot],
        torque=states[:, layout.tau],
        torque_rate=run.u[:end],
        wrenches=wrenches,
        internal=internal,
        internal_desired=internal_d[:end].copy(),
        condition_number=condition,
        closure_error=np.zeros(end),
        layout=RunLayout.of(mech, internal_names(mech, definition)),
        torque_limit=loop.plant.torque_limit,
        control_period=loop.control_period,
        reports_closure=False,
        status=RunStatus.FAILED if message else RunStatus.SUCCESS,
        message=message,
        failure=failure,
        controller_memory=step_memories(
            loop.controller,
            layout,
            states,
            np.vstack([run.states[1:], run.final])[:end],
            loop.plant.torque_limit,
            loop.control_period,
        ),
    )
