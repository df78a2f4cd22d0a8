"""A scenario's actuator failure: the reduced output set chosen over its path, the run's
plant and controller, and the numbers of the run before and after the failure.

The kept internal coordinates (:func:`~closedchain.control.actuator_loss.select_internal`)
are chosen on the controller's decoupling matrix at rest at every control sample of the
desired path from the failure time to the end (Phi depends on the configuration only, so
these are the matrices the switched law inverts when it tracks): the subset with the
smallest worst-case condition number over the rest of the run, not only at the switch.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..control.actuator_loss import FailoverController, InternalSelection, select_internal
from ..control.failure_detection import DetectingFailoverController, ResidualDetection
from ..errors import ParameterError
from ..simulation.failing_plant import FailingPlant
from ..simulation.result import RunStatus, SimulationResult
from ..simulation.simulate import judge

__all__ = [
    "SETTLE_S",
    "detection_from_table",
    "detection_metrics",
    "failing_build",
    "failure_document",
    "failure_metrics",
    "failure_selection",
    "judge_failure",
]

_DETECTION_KEYS = ("threshold", "consecutive", "window", "armed_after", "time_constant")

#: s after the failure before the "after" statistics start: the designed motion error
#: dynamics (slowest pole -10 1/s in the paper's design) shrink a transient started at the
#: switch to exp(-10 x 0.3) = 5 % of its size in 0.3 s; the force channel (k_F = 300 1/s)
#: is settled long before.
SETTLE_S = 0.3


@functools.lru_cache(maxsize=16)
def failure_selection(scenario) -> InternalSelection | None:
    """The reduced output set of ``scenario``'s actuator failure (None without one, or when
    the controller does not switch), chosen over the desired path after the failure time
    (its last sample for a run that ends before it; the scenario file refuses that).
    Raises ParameterError when no subset keeps the reduced Phi regular along it."""
    failure = scenario.actuator_failure
    if failure is None or not failure.switch:
        return None
    from .path_checks import _path_times, _rest_function, unstack

    controller = scenario.controller()
    model = controller.system.mechanism
    size = model.object.pose_size
    times = _path_times(scenario)
    after = np.array([failure.active(t) for t in times], dtype=bool)
    times = times[after] if after.any() else times[-1:]  # a run cut before the failure
    setpoint = controller.reference.self_motion_setpoint
    poses = np.array([scenario.trajectory.sample(t).pose_jet(size)[0] for t in times])
    angles = (
        np.array([np.asarray(setpoint(t))[0] for t in times])
        if setpoint is not None
        else np.zeros((len(times), 0))
    )
    _, phi = _rest_function(controller).map(len(times))(poses.T, angles.T)
    phi = unstack(phi, len(times))
    return select_internal(controller, failure, phi)


def detection_from_table(table, failure, control_period: float) -> ResidualDetection | None:
    """The ``[actuator_failure]`` table's residual detector.

    Parameters
    ----------
    table : object
        The parsed ``[actuator_failure]`` table: ``detect`` ("declared" or "residual") and
        the detector's keys (threshold, consecutive, window, armed_after, time_constant;
        None where not given).
    failure : ActuatorFailure
    control_period : float
        s per sample.

    Returns
    -------
    ResidualDetection or None
        None for ``detect = "declared"``.

    Raises
    ------
    ParameterError
        With one line: a detector's key without ``detect = "residual"``, a detector that
        does not switch, one armed after the failure, a bad detector option, or an
        observer time constant over a third of the window.
    """
    given = {key: getattr(table, key) for key in _DETECTION_KEYS if getattr(table, key) is not None}
    if table.detect == "declared":
        if given:
            raise ParameterError(
                f"actuator_failure {next(iter(given))} = "
                f"{next(iter(given.values()))!r}: a detector's key; expected "
                'detect = "residual" with it'
            )
        return None
    if not failure.switch:
        raise ParameterError(
            'actuator_failure detect = "residual": expected switch = true (the '
            "detector's alarm switches the law)"
        )
    detection = ResidualDetection(**given)
    if detection.armed_after > failure.time:
        raise ParameterError(
            f"actuator_failure armed_after = {detection.armed_after:g} s: "
            f"expected at most the failure time {failure.time:g} s"
        )
    detection.check_period(control_period)
    return detection


def failure_document(failure, detection) -> dict:
    """The ``[actuator_failure]`` table of a failure and its detector.

    Parameters
    ----------
    failure : ActuatorFailure
    detection : ResidualDetection or None
        None: declared.

    Returns
    -------
    dict
        time (s), joint, mode, switch, keep (when given) and, with a detector,
        ``detect = "residual"`` and its fields.
    """
    return {
        "time": failure.time,
        "joint": failure.joint,
        "mode": failure.mode.value,
        "switch": failure.switch,
        **({} if failure.keep is None else {"keep": list(failure.keep)}),
        **({} if detection is None else {"detect": "residual", **dataclasses.asdict(detection)}),
    }


def failing_build(scenario, plant, controller):
    """The plant and controller of a scenario with an actuator failure.

    Parameters
    ----------
    scenario : Scenario
        With an ``actuator_failure`` (and optionally ``failure_detection``).
    plant : Plant
        The scenario's plant.
    controller : TrajectoryForceController
        The scenario's controller.

    Returns
    -------
    plant : FailingPlant
        The plant wrapped in a :class:`~closedchain.simulation.failing_plant.FailingPlant`.
    controller : FailoverController or DetectingFailoverController
        The controller in a :class:`~closedchain.control.actuator_loss.FailoverController`
        (told the time) or, with ``failure_detection``, a
        :class:`~closedchain.control.failure_detection.DetectingFailoverController` (not
        told: its alarm's failure gets the reduced set over the rest of the path, as a
        declared one).
    """
    failure, detection = scenario.actuator_failure, scenario.failure_detection
    if detection is None:
        return (
            FailingPlant(plant, failure),
            FailoverController(controller, failure, failure_selection(scenario)),
        )

    def selector(found):
        return failure_selection(dataclasses.replace(scenario, actuator_failure=found))

    return (
        FailingPlant(plant, failure),
        DetectingFailoverController(controller, detection, selector, keep=failure.keep),
    )


def detection_metrics(result: SimulationResult, scenario) -> dict | None:
    """The detector's alarm (JSON-ready; s, N m).

    Parameters
    ----------
    result : SimulationResult
        The run (its last controller memory holds the alarm).
    scenario : Scenario
        With its ``failure_detection`` and ``actuator_failure``.

    Returns
    -------
    dict or None
        The detector's options, whether it fired and then its time, first-over and onset
        times, the delay after the declared failure (s and control samples), the joint
        and mode identified and whether they are the plant's, the dead joint's torque it
        assumes and the statistic (N m), the misfit; None without a detector.
    """
    detection = scenario.failure_detection
    if detection is None:
        return None
    memory = result.controller_memory[-1] if result.controller_memory else None
    found = getattr(memory, "detected", None)
    failure = scenario.actuator_failure
    out = {**dataclasses.asdict(detection), "detected": found is not None}
    if found is not None:
        delay = found.time - failure.time
        out.update(
            time_s=found.time,
            first_over_s=found.first,
            onset_s=found.onset,
            delay_s=delay,
            delay_samples=int(round(delay / scenario.control_period)),
            joint=found.joint,
            mode=found.mode,
            joint_correct=found.joint == failure.joint,
            mode_correct=found.mode == failure.mode.value,
            torque_Nm=found.torque,
            statistic_Nm=found.statistic,
            misfit=list(found.misfit),
        )
    return out


def judge_failure(result: SimulationResult, scenario, *, settle_s: float = SETTLE_S) -> SimulationResult:
    """A completed run with an actuator failure judged against its tolerances outside the
    ``settle_s`` after the failure (the new transient the failure starts, as the start's is
    outside the limits' windows); failures (divergence, singularity) stand as they are.

    Parameters
    ----------
    result : SimulationResult
    scenario : Scenario
        With its ``actuator_failure`` and ``limits``.
    settle_s : float
        s after the failure left out of the judgement (keyword).

    Returns
    -------
    SimulationResult
        ``result`` with the status, message and failure of that judgement (unchanged when
        not completed).
    """
    if not result.completed:
        return result
    failure = scenario.actuator_failure
    keep = ~np.array(
        [failure.active(t) and t < failure.time + settle_s - 1e-12 for t in result.time], dtype=bool
    )
    arrays = {
        f.name: getattr(result, f.name)[keep]
        for f in dataclasses.fields(result)
        if isinstance(getattr(result, f.name), np.ndarray)
    }
    outside = judge(
        dataclasses.replace(result, **arrays, status=RunStatus.SUCCESS, message="", failure=None),
        scenario.limits,
    )
    return dataclasses.replace(
        result, status=outside.status, message=outside.message, failure=outside.failure
    )


def _window(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.max(values[mask])) if mask.any() else None


def failure_metrics(
    result: SimulationResult,
    scenario,
    *,
    settle_s: float = SETTLE_S,
    tracking_after_s: float = 0.5,
    force_after_s: float = 0.1,
) -> dict:
    """The run before and after its actuator failure (JSON-ready; m, N, N m, s; force
    errors mix N and N m as the run's force error does, a dropped coordinate names its unit).

    Parameters
    ----------
    result : SimulationResult
    scenario : Scenario
        With its ``actuator_failure`` (and ``failure_detection``, if any).
    settle_s : float
        s after the failure that make the ``transient`` window (keyword).
    tracking_after_s : float
        s, the start of the ``before`` tracking window (keyword).
    force_after_s : float
        s, the start of the ``before`` force window (keyword).

    Returns
    -------
    dict
        failure time, joint, mode, switch, kept and dropped internal coordinates (with
        every candidate subset's worst cond); ``before``: max tracking error from
        ``tracking_after_s`` and max force error (every internal coordinate) from
        ``force_after_s`` to the failure; ``transient``: the same maxima over the
        ``settle_s`` after it; ``after``: from the failure + ``settle_s`` to the end (the
        force error of the coordinates the law controls); ``dropped``: per internal
        coordinate given up, its value at the failure, its range and final value after
        it, and its largest distance from the set-point; the peak torque per joint after
        the failure; ``detection``: :func:`detection_metrics`.
    """
    failure = scenario.actuator_failure
    selection = failure_selection(scenario)
    if scenario.failure_detection is not None:  # the alarm's own set, as the run used it
        memory = result.controller_memory[-1] if result.controller_memory else None
        failover = getattr(memory, "failover", None)
        selection = failover.selection if failover is not None else None
    time = result.time
    at = np.array([failure.active(t) for t in time], dtype=bool)
    later = at & (time >= failure.time + settle_s - 1e-12)
    early = at & ~later
    tracking, force = result.position_error, result.force_error
    names = list(result.layout.internal)
    dropped = selection.dropped if selection is not None else ()
    metrics = {
        "time_s": failure.time,
        "joint": failure.joint,
        "mode": failure.mode.value,
        "switch": failure.switch,
        "kept_internal": list(selection.kept) if selection is not None else names,
        "dropped_internal": list(dropped),
        "settle_s": settle_s,
        "worst_cond_by_subset": (
            selection.as_dict()["worst_cond_by_subset"] if selection is not None else None
        ),
        "before": {
            "tracking_max_m": _window(tracking, ~at & (time >= tracking_after_s - 1e-12)),
            "force_error_max_N": _window(force, ~at & (time >= force_after_s - 1e-12)),
        },
        "transient": {"tracking_max_m": _window(tracking, early), "force_error_max_N": _window(force, early)},
        "after": {"tracking_max_m": _window(tracking, later), "force_error_max_N": _window(force, later)},
    }
    first = int(np.argmax(at)) if at.any() else None
    metrics["dropped"] = {}
    units = {c.name: c.unit for c in scenario.controller().system.channels}
    for name in dropped if first is not None else ():
        k = names.index(name)
        values = result.internal[at, k]
        metrics["dropped"][name] = {
            "unit": units[name],
            "at_failure": float(values[0]),
            "min": float(np.min(values)),
            "max": float(np.max(values)),
            "final": float(values[-1]),
            "setpoint": float(result.internal_desired[first, k]),
            "max_deviation": float(np.max(np.abs(values - result.internal_desired[at, k]))),
        }
    metrics["peak_torque_after_Nm"] = (
        [float(v) for v in np.max(np.abs(result.torque[at]), axis=0)] if at.any() else None
    )
    metrics["detection"] = detection_metrics(result, scenario)
    return metrics
