"""The compiled loop's checks, build and run (private: moved unchanged from
:class:`~.compiled_loop.CompiledClosedLoop`'s methods, which call these, so that its
module stays under 400 lines). The loop is passed in; its methods (``initial_state``,
``table``, ``parameters``, ``rollout``, ``_result``, ``_measured``) are called on it, so a
subclass's overrides (:class:`~.compiled_torque.CompiledTorqueLoop`) still apply."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .._checks import non_negative, positive
from ..control import TrajectoryForceController
from ..control.compiled import inertial_size
from ..errors import ParameterError
from ._compiled_failure import FailureRun
from .compiled_checks import check_rollout, suspect_samples
from .compiled_step import StepLayout, step_library
from .limits import RunLimits
from .reduced_plant import ReducedPlant
from .result import SimulationResult, force_error, tracking_error
from .simulate import delay_periods, judge

if TYPE_CHECKING:
    from .compiled_loop import CompiledClosedLoop


def checked_timing(loop: CompiledClosedLoop) -> int:
    """:meth:`~.compiled_loop.CompiledClosedLoop._checked_timing`."""
    if not isinstance(loop.plant, ReducedPlant):
        raise ParameterError(
            f"plant = {type(loop.plant).__name__}: the compiled closed loop needs a ReducedPlant"
        )
    object.__setattr__(loop, "control_period", positive(loop.control_period, "control_period", "s"))
    delay = non_negative(loop.input_delay, "input_delay", "s")
    whole, remainder = delay_periods(delay, loop.control_period)
    object.__setattr__(loop, "input_delay", delay)
    object.__setattr__(loop, "_remainder", remainder)
    return whole + 1 if delay > 0 else 0


def build_loop(loop: CompiledClosedLoop) -> None:
    """:class:`~.compiled_loop.CompiledClosedLoop`'s ``__post_init__``."""
    if not isinstance(loop.controller, TrajectoryForceController):
        raise ParameterError(
            f"controller = {type(loop.controller).__name__}: the compiled "
            "closed loop compiles a TrajectoryForceController"
        )
    slots = loop._checked_timing()
    integral = getattr(loop.controller, "integral_gains", None)
    object.__setattr__(
        loop,
        "layout",
        StepLayout.of(
            loop.plant,
            slots=slots,
            integral=0 if integral is None else len(integral),
            adaptation=(
                len(loop.controller.system.third_order)
                if getattr(loop.controller, "parametric", None) is not None
                else 0
            ),
            inertial=inertial_size(loop.controller),
        ),
    )
    if loop.failover is not None:  # checked before anything is compiled
        if getattr(loop.failover, "controller", None) is not loop.controller:
            raise ParameterError(
                f"failover = {type(loop.failover).__name__}: expected "
                "the FailoverController of this loop's controller"
            )
        object.__setattr__(loop, "_failure", FailureRun(loop.failover, loop.plant, loop.control_period))
    object.__setattr__(
        loop,
        "library",
        step_library(loop.plant, loop.controller, backend=loop.backend, layout=loop.layout),
    )
    if loop._failure is not None:
        object.__setattr__(
            loop,
            "after",
            step_library(
                loop.plant,
                loop._failure.law(),
                backend=loop.backend,
                layout=loop.layout,
                dead=loop._failure.dead,
            ),
        )


def simulate_loop(
    loop: CompiledClosedLoop,
    *,
    initial_position,
    duration: float,
    initial_torques,
    self_motion,
    limits: RunLimits | None,
    exact_condition: bool,
) -> SimulationResult:
    """:meth:`~.compiled_loop.CompiledClosedLoop.simulate`."""
    limits = limits if limits is not None else RunLimits()
    controller, period = loop.failover or loop.controller, loop.control_period
    duration = positive(duration, "duration", "s")
    if period > duration:
        raise ParameterError(f"control_period = {period:g} s: expected at most the duration {duration:g} s")
    samples = int(round(duration / period)) + 1
    x0 = loop.initial_state(initial_position, initial_torques, self_motion)
    references, poses, internal_d, refused = loop.table(samples)
    layout = loop.layout
    if refused is not None and len(references) == 0:  # the reference's start error
        controller.evaluate(0.0, loop._measured(x0))
    if loop.input_delay >= duration:
        raise ParameterError(
            f"input_delay = {loop.input_delay:g} s: expected less than "
            f"the duration {duration:g} s (no command would reach the "
            "plant)"
        )
    parameters = loop.parameters(len(references))
    run = loop.rollout(x0, references, parameters)
    if len(
        suspect_samples(controller, run.u[:1], run.cond[:1], run.states[:1], run.observed[:1])
    ):  # the reference's singular-start error
        controller.evaluate(0.0, loop._measured(x0))
    n = len(references)
    controlled = None if loop._failure is None else loop._failure.controlled(n, layout.internal)
    errors = (
        run.observed[:, layout.q],
        tracking_error(run.observed[:, layout.pose_slice][:, 0:2], poses[:n, 0, 0:2]),
        force_error(run.observed[:, layout.internal_slice], internal_d[:n], controlled),
    )
    end, message, failure = check_rollout(
        loop.plant,
        controller,
        run.states,
        run.final,
        run.u,
        run.cond,
        run.observed,
        period,
        refused=refused,
        limits=limits,
        errors=errors,
    )
    result = loop._result(run, poses, internal_d, end, message, failure, exact_condition)
    if controlled is not None:
        result = dataclasses.replace(result, internal_controlled=controlled[:end])
    return judge(result, limits)
