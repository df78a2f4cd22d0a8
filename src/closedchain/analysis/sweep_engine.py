"""The compiled rollouts of a sweep: plant mass, inertia and sensor noise as runtime inputs.

A summary rollout (a fold that returns the run's metrics and its first flagged sample)
and a full rollout (every sample), both compiled with the plant's object mass (and a rigid
object's inertia), the control period and the sensor noise as RUNTIME inputs and a runtime
run length (so one compilation serves every mass, inertia, period and duration; cached
in-process and on disk). The controller keeps its nominal model (the scenario's
``nominal_mass`` and ``nominal_inertia``); the force set-point enters through the
per-sample force table. Failure detection is that of
:class:`~closedchain.simulation.CompiledClosedLoop`: a run the cheap tests (non-finite,
conditioning bound) flag anywhere is re-run in full and its flagged samples re-checked with
the reference plant and controller. A start that cannot be held (unreachable, torques over
the limit) counts as a failed run at t = 0.

Both rollouts are made from the one step of
:func:`closedchain.simulation.compiled_step.step_function` (the compiled closed loop's own;
the plant mass and inertia, the control period and the noise are its runtime inputs), each
compiled ONCE per scenario for every period and run length (runtime-length scans,
:class:`~closedchain.control.compiled.Scan`):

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

from typing import Sequence

import numpy as np

from ..errors import ClosedChainError
from ..simulation.compiled_checks import check_rollout, tolerance_message
from ..simulation.limits import Criterion
from ..simulation.result import force_error, tracking_error
from ._sweep_engine import _Engine, _engine, _row, _warm
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .scenario import Scenario
from .sweep_spec import SweepSpec, sample_run
from .sweep_summary import SUMMARY, initial_accumulator, summary_row, summary_step_function

__all__ = ["SUMMARY", "install", "run_chunk", "run_one", "summary_step_function", "warm"]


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

    Parameters
    ----------
    scenario : Scenario
        The sweep file's scenario (:func:`.sweep_spec.parse_sweep`).
    spec : SweepSpec
        The distributions the run's parameters are drawn from.
    seed : int
        The sweep's seed.
    index : int
        The run's index: with ``seed`` it determines every drawn value
        (:func:`.sweep_spec.sample_run`).
    engine : _Engine or None
        The scenario's compiled rollouts and tables; default this process's
        (made on first use).
    full_outputs : bool
        Take the full rollout even where the summary rollout flags nothing.

    Returns
    -------
    dict
        The row: {column: value} of :func:`.sweep_spec.columns` (SI units; NaN where a
        failed run has no samples; a start that cannot be held is status "failed" at
        t = 0 s).
    """
    engine = engine or _engine(scenario)
    params = sample_run(spec, scenario, seed, index)
    row = _row(engine.columns, params)
    period, delay = params.control_period, params.input_delay
    layout = engine.layout_for(period, delay)
    _, desired, windows, refused = engine.table(period, params.samples)
    inputs = engine.run_inputs(layout, period, delay, params.samples)  # this thread's, refilled
    references = inputs.references_for(params.force_setpoint)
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
    p = inputs.parameters_for(params.object_mass, params.noise[:samples], params.object_inertia)
    limits = scenario.limits
    if not (full_outputs or refused is not None):
        final = engine.summary(layout)(initial_accumulator(x0), references, desired, p, windows)
        counts = engine.window_counts(period, params.samples)
        decided = summary_row(final, layout.state, windows, period, limits, counts=counts)
        if decided is not None:  # no sample flagged: the summary is the row
            row.update(decided)
            return row
    after, u, cond, observed = engine.rollout(layout)(x0, references, p)
    states = np.vstack([x0[None, :], after[:-1]])
    time = np.arange(samples) * period
    tracking = tracking_error(observed[:, layout.pose_slice][:, 0:2], desired[:, 0:2])
    start = engine.force_start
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
    workers. (The full rollout, needed only by flagged runs, is built on first use.)

    Parameters
    ----------
    scenario : Scenario
    periods : sequence of float
        Control periods, s (:meth:`.sweep_spec.SweepSpec.periods`).
    delays : sequence of float
        Input delays, s (:meth:`.sweep_spec.SweepSpec.delays`).

    Returns
    -------
    dict
        What a worker installs (picklable, :func:`install`): the compiled libraries'
        handles (``"libraries"``), the reference tables (``"tables"``) and the gains
        (``"gains"``).
    """
    return _warm(scenario, periods, delays)


def install(scenario: Scenario, state: dict) -> None:
    """A worker takes the main process's libraries and tables (:func:`warm`).

    Parameters
    ----------
    scenario : Scenario
    state : dict
        :func:`warm`'s; a library whose file is not on this machine is left out (built
        here on first use).
    """
    _engine(scenario).install(state)


def run_chunk(
    scenario: Scenario, spec: SweepSpec, seed: int, indices: Sequence[int], *, stop=None
) -> list[dict]:
    """Rows of the runs ``indices`` (the unit of work sent to a worker).

    Parameters
    ----------
    scenario : Scenario
    spec : SweepSpec
    seed : int
    indices : sequence of int
        The runs' indices.
    stop : threading.Event or None
        The threaded sweep's: once set, the rows done before it (after the row being run).

    Returns
    -------
    list of dict
        :func:`run_one`'s rows, in the order of ``indices``.
    """
    engine = _engine(scenario)
    rows = []
    for i in indices:
        if stop is not None and stop.is_set():
            break
        rows.append(run_one(scenario, spec, seed, int(i), engine=engine))
    return rows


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
