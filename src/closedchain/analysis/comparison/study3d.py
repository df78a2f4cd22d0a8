"""The paper's 3-D controller against the 3-D baselines on one scenario (issue 10).

Every controller runs on one plant - by default the scenario's reduced plant
(:class:`~closedchain.simulation.plant3d.ReducedPlant3D`, the scenario's own mechanism:
the exact model), or an engine's (``plant="mujoco" | "pinocchio"``:
:func:`~..scenario3d.make_plant_3d`) - from the same start (:meth:`~..scenario3d.Scenario3D.start`), with the
same reference, torque limits, run limits and control period:

* ``paper``: the scenario's :class:`~closedchain.control.controller3d.
  TrajectoryForceController3D` (torque rates into the plant's torque integrators);
* ``minimum_norm``, ``algebraic_force``, ``optimal_load``: :mod:`closedchain.control.baselines3d` (torques,
  held over the period: :class:`~closedchain.simulation.torque_hold.TorqueHoldPlant`),
  the QP with the scenario's torque limits as its bounds.

:func:`run_comparison_3d` runs them; :meth:`Comparison3D.rows` gives the table of
:data:`COLUMNS` (``comparison.csv``) and :meth:`Comparison3D.error_rows` the errors against
time (``errors.csv``, :data:`ERROR_COLUMNS`).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...control import ConstantForce
from ...control.baselines3d import make_controller_3d
from ...simulation.plant3d import SimulationResult3D, simulate_3d
from ...simulation.torque_hold import TorqueHoldPlant
from ..metrics import SATURATION_SLACK
from ..scenario3d import Scenario3D, make_plant_3d, run_metrics_3d

__all__ = [
    "COLUMNS",
    "CONTROLLERS_3D",
    "Comparison3D",
    "ControllerRun3D",
    "ERROR_COLUMNS",
    "build_controller_3d",
    "run_comparison_3d",
    "run_controller_3d",
]

#: name -> label of the controllers compared.
CONTROLLERS_3D = {
    "paper": "paper: linearizing feedback + force integrators",
    "minimum_norm": "computed torque, minimum-norm distribution (no force control)",
    "algebraic_force": "computed torque, algebraic force distribution [A; D] tau = [a - B; t_d - d0]",
    "optimal_load": "QP load distribution (TSID / LASA style): motion equality, "
    "internal-wrench tracking + least squared torques, torque bounds",
}
#: comparison.csv: column -> meaning (SI units).
COLUMNS = {
    "controller": "name (closedchain.analysis.comparison.study3d.CONTROLLERS_3D)",
    "status": "success, out_of_tolerance (completed, a tolerance missed) or failed",
    "message": "why the run is not a success (one line; empty otherwise)",
    "samples": "control samples run",
    "tracking_max_after_0.5s_m": "max |com - com_d| after the transient (0.5 s), m",
    "angle_error_max_after_0.5s_rad": "max angle of R_d^T R after 0.5 s, rad",
    "force_error_max_after_0.1s_N": "max |t - t_d| (internal wrench coordinates) after 0.1 s, "
    "N (N m mixed in for the internal moments)",
    "peak_torque_ratio": "max over joints and samples of |tau| / limit (1: at the limit)",
    "saturated_time_s": "time with some joint at its limit (|tau| >= limit - 1e-9 N m), s",
    "step_time_median_s": "median wall time of one controller evaluation (one control sample), s",
    "qp_solve_median_s": "median time of the QP solver itself per sample, s (optimal_load; timed "
    "around its call where the back-end reports none)",
    "qp_relaxed_samples": "samples whose motion equality had to be softened (optimal_load)",
}
#: errors.csv: column -> meaning (one row per control sample of the longest run).
ERROR_COLUMNS = {
    "time_s": "s",
    "<controller>.position_error_m": "|com - com_d|, m (empty after a failed run's end)",
    "<controller>.angle_error_rad": "angle of R_d^T R, rad",
    "<controller>.force_error_N": "|t - t_d|, N (N m)",
}


def build_controller_3d(name: str, scenario: Scenario3D):
    """The controller ``name`` (a key of :data:`CONTROLLERS_3D`) for ``scenario``: its
    mechanism, trajectory, internal and self-motion set-points, chart reference, control
    period and (the QP) torque limits.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS_3D`.
    scenario : Scenario3D

    Returns
    -------
    TrajectoryForceController3D or Baseline3D

    Raises
    ------
    ParameterError
        An unknown name (:func:`~closedchain.control.baselines3d.make_controller_3d`).
    """
    if name == "paper":
        return scenario.controller()
    start = scenario.start()
    options = dict(
        force_setpoint=ConstantForce(scenario.internal_setpoint),
        self_motion=scenario.self_motion,
        self_motion_setpoint=start.self_motion_setpoint or None,
        orientation_reference=scenario.chart_reference(),
        control_period=scenario.control_period,
    )
    if name == "optimal_load":
        options["torque_limit"] = tuple(scenario.torque_limits().tolist())
    return make_controller_3d(name, scenario.mechanism, scenario.trajectory, **options)


class _Timed:
    """A controller whose ``evaluate`` wall times are recorded; otherwise the controller."""

    def __init__(self, inner):
        self.inner, self.seconds = inner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def evaluate(self, t, x):
        start = time.perf_counter()
        try:
            return self.inner.evaluate(t, x)
        finally:
            self.seconds.append(time.perf_counter() - start)


@dataclass(frozen=True)
class ControllerRun3D:
    """One controller's run.

    Attributes
    ----------
    controller : str
        Its name (a key of :data:`CONTROLLERS_3D`).
    result : SimulationResult3D
    metrics : dict
        A comparison.csv row (:data:`COLUMNS`) plus :func:`~..scenario3d.run_metrics_3d`'s
        keys (SI units).
    """

    controller: str
    result: SimulationResult3D
    metrics: dict


def run_controller_3d(
    scenario: Scenario3D,
    name: str,
    *,
    plant: str = "reduced",
    progress: Callable[[int, int], None] | None = None,
) -> ControllerRun3D:
    """Build and run the controller ``name`` on ``scenario``'s plant ``plant`` (one of
    :data:`~..scenario3d.PLANTS_3D`; the baselines through a TorqueHoldPlant of it).

    Parameters
    ----------
    scenario : Scenario3D
    name : str
        A key of :data:`CONTROLLERS_3D`.
    plant : str
        One of :data:`~..scenario3d.PLANTS_3D`.
    progress : callable, optional
        ``progress(done, total)``, control samples.

    Returns
    -------
    ControllerRun3D
    """
    controller = _Timed(build_controller_3d(name, scenario))
    engine = make_plant_3d(
        plant,
        scenario.mechanism,
        torque_limit=tuple(scenario.torque_limits()),
        substeps=scenario.rk4_substeps,
    )
    if name != "paper":
        engine = TorqueHoldPlant(engine)
    stats = getattr(controller.inner, "stats", None)
    if stats is not None:
        stats.reset()
    start = scenario.start()
    result = simulate_3d(
        engine,
        controller,
        q0=start.q,
        tau0=start.tau,
        duration=scenario.duration,
        control_period=scenario.control_period,
        limits=scenario.limits,
        input_delay=scenario.input_delay,
        measurement_noise=scenario.measurement_noise(),
        progress=progress,
    )
    base = run_metrics_3d(result, scenario)
    limit = scenario.torque_limits()
    torque = np.abs(result.torque)
    saturated = np.any(torque >= limit - SATURATION_SLACK, axis=1)
    summary = stats.summary() if stats is not None else {}
    row = {
        "controller": name,
        "status": base["status"],
        "message": base["message"],
        "samples": base["samples"],
        "tracking_max_after_0.5s_m": base["tracking_max_after_0.5s_m"],
        "angle_error_max_after_0.5s_rad": base["angle_error_max_after_0.5s_rad"],
        "force_error_max_after_0.1s_N": base["force_error_max_after_0.1s_N"],
        "peak_torque_ratio": float(np.max(torque / limit)) if len(torque) else None,
        "saturated_time_s": float(np.count_nonzero(saturated) * scenario.control_period),
        "step_time_median_s": float(np.median(controller.seconds)) if controller.seconds else None,
        "qp_solve_median_s": summary.get("solve_median_s"),
        "qp_relaxed_samples": summary.get("relaxed"),
    }
    return ControllerRun3D(name, result, {**row, **{k: v for k, v in base.items() if k not in row}})


@dataclass(frozen=True)
class Comparison3D:
    """The runs of one scenario, in controller order, on the plant ``plant``.

    Attributes
    ----------
    scenario : Scenario3D
    runs : dict of str to ControllerRun3D
        By controller name.
    plant : str
        One of :data:`~..scenario3d.PLANTS_3D`.
    """

    scenario: Scenario3D
    runs: dict
    plant: str = "reduced"

    def rows(self) -> list[dict]:
        """comparison.csv: one row per controller, the :data:`COLUMNS`.

        Returns
        -------
        list of dict
            SI units (:data:`COLUMNS`).
        """
        return [{key: run.metrics[key] for key in COLUMNS} for run in self.runs.values()]

    def error_rows(self) -> list[dict]:
        """errors.csv: the :data:`ERROR_COLUMNS` per control sample (empty cells where a
        failed run stopped).

        Returns
        -------
        list of dict
            One per sample of the longest run: ``time_s`` and each controller's errors
            (m, rad, N).
        """
        longest = max(self.runs.values(), key=lambda r: len(r.result.time)).result.time
        rows = []
        for k, t in enumerate(longest):
            row: dict[str, float | str] = {"time_s": float(t)}
            for name, run in self.runs.items():
                r = run.result
                inside = k < len(r.time)
                for key, values in (
                    ("position_error_m", r.position_error),
                    ("angle_error_rad", r.angle_error),
                    ("force_error_N", r.force_error),
                ):
                    row[f"{name}.{key}"] = float(values[k]) if inside else ""
            rows.append(row)
        return rows


def run_comparison_3d(
    scenario: Scenario3D,
    *,
    controllers=tuple(CONTROLLERS_3D),
    plant: str = "reduced",
    progress: Callable[[str, int, int], None] | None = None,
) -> Comparison3D:
    """Check ``scenario`` (:func:`~..path_checks3d.check_scenario_3d`) and run each of
    ``controllers`` on it, on ``plant`` (:func:`run_controller_3d`). progress:
    ``progress(name, done, total)`` in control samples of the run of controller ``name``.

    Parameters
    ----------
    scenario : Scenario3D
    controllers : sequence of str
        Keys of :data:`CONTROLLERS_3D` (default all).
    plant : str
        One of :data:`~..scenario3d.PLANTS_3D`.
    progress : callable, optional

    Returns
    -------
    Comparison3D

    Raises
    ------
    ParameterError
        An unknown controller.
    UnreachableError, SingularConfigurationError
        A task the path checks reject (:func:`~..path_checks3d.check_scenario_3d`; a
        ParameterError too).
    """
    from ..path_checks3d import check_scenario_3d

    check_scenario_3d(scenario)
    unknown = [c for c in controllers if c not in CONTROLLERS_3D]
    if unknown:
        from ...errors import ParameterError

        raise ParameterError(
            f"controllers = {list(controllers)}: {unknown[0]!r} is not one of {', '.join(CONTROLLERS_3D)}"
        )
    runs = {
        name: run_controller_3d(
            scenario,
            name,
            plant=plant,
            progress=None if progress is None else functools.partial(progress, name),
        )
        for name in controllers
    }
    return Comparison3D(scenario, runs, plant)
