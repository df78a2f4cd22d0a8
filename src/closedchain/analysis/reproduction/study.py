"""The paper's Section IV, run as a set of scenarios.

:func:`run_reproduction` runs the line and the circle (the shipped TOML
files), the mass-error study (plant mass 1 ... 30 kg against a nominal 10 kg,
both paths, with and without the torque limit), and two sensitivity studies
of what the paper does not state (assembly mode; initial torques). The claims
of the paper are then evaluated by :mod:`.claims`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from typing import Callable

import numpy as np

from ..config import load_scenario
from ..batch import run_many
from ..scenario import Scenario, ScenarioRun

__all__ = [
    "PAPER_MASSES",
    "Reproduction",
    "paper_scenarios",
    "planned_scenarios",
    "run_reproduction",
    "UNLIMITED_TORQUE",
]

PAPER_MASSES = (1.0, 5.0, 9.0, 11.0, 15.0, 20.0, 30.0)  # kg, against a nominal 10 kg
UNLIMITED_TORQUE = 1e9  # N m: "no torque limit"
ASSEMBLY_MODES = ((-1, 1), (1, -1), (1, 1), (-1, -1))


def paper_scenarios() -> dict[str, Scenario]:
    """The line and the circle of Section IV, read from the shipped scenario files.

    Returns
    -------
    dict of str to Scenario
        ``"line"`` and ``"circle"``.
    """
    folder = resources.files("closedchain") / "scenarios"
    return {name: load_scenario(folder / f"paper_{name}.toml") for name in ("line", "circle")}


def planned_scenarios() -> dict[str, Scenario]:
    """Every run of the reproduction, by run name (folder name).

    Returns
    -------
    dict of str to Scenario
        The paper's two runs, each path's mass study (with and without the torque limit)
        and zero initial torques, and the line in the other three assembly modes.
    """
    base = paper_scenarios()
    plan: dict[str, Scenario] = dict(base)
    for path, scenario in base.items():
        for mass in PAPER_MASSES:
            name = f"{path}_mass_{mass:g}kg"
            plan[name] = scenario.with_plant_mass(mass, name)
        for mass in (*PAPER_MASSES, scenario.nominal_mass):  # type: ignore[assignment]
            name = f"{path}_mass_{mass:g}kg_unlimited"
            plan[name] = dataclasses.replace(
                scenario.with_plant_mass(mass, name), torque_limit=UNLIMITED_TORQUE
            )
        name = f"{path}_zero_initial_torques"
        plan[name] = dataclasses.replace(scenario, name=name, initial_torques="zero")
        name = f"{path}_zero_initial_torques_unlimited"
        plan[name] = dataclasses.replace(
            scenario, name=name, initial_torques="zero", torque_limit=UNLIMITED_TORQUE
        )
    for signs in ASSEMBLY_MODES[1:]:
        name = f"line_elbows_{signs[0]:+d}{signs[1]:+d}"
        mechanism = base["line"].mechanism
        plan[name] = dataclasses.replace(
            base["line"],
            name=name,
            mechanism=dataclasses.replace(
                mechanism,
                arms=tuple(dataclasses.replace(arm, elbow=sign) for arm, sign in zip(mechanism.arms, signs)),
            ),
        )
    return plan


@dataclass(frozen=True)
class Reproduction:
    """All runs of the reproduction (by name) and the tables derived from them.

    Attributes
    ----------
    runs : dict of str to ScenarioRun
        By run name (the names of :func:`planned_scenarios`).
    """

    runs: dict[str, ScenarioRun]

    def mass_rows(self, path: str) -> list[dict]:
        """Mass-error study of one path: one row per plant mass (with and without torque limit).

        Parameters
        ----------
        path : str
            ``"line"`` or ``"circle"``.

        Returns
        -------
        list of dict
            One row per mass of :data:`PAPER_MASSES`: its tracking (m), settling (s),
            force-error (N) metrics, saturated joints and status, limited and unlimited.
        """
        rows = []
        nominal = self.runs[path].scenario.nominal_mass
        for mass in PAPER_MASSES:
            limited = self.runs[f"{path}_mass_{mass:g}kg"]
            free = self.runs[f"{path}_mass_{mass:g}kg_unlimited"]
            rows.append(
                {
                    "path": path,
                    "plant_mass_kg": mass,
                    "mass_error_percent": 100.0 * (mass - nominal) / nominal,  # type: ignore[operator]
                    "tracking_max_after_0.5s_m": limited.metrics["tracking_max_after_0.5s_m"],
                    "tracking_rms_after_0.5s_m": limited.metrics["tracking_rms_after_0.5s_m"],
                    "settle_time_path_s": limited.metrics["settle_time_path_s"],
                    "force_error_max_first_0.1s_N": early_force_error(limited),
                    "force_error_max_after_0.1s_N": limited.metrics["force_error_max_after_0.1s_N"],
                    "saturated_joints": saturated_joints(limited),
                    "unlimited_tracking_max_after_0.5s_m": free.metrics["tracking_max_after_0.5s_m"],
                    "unlimited_force_error_max_N": free.metrics["force_error_max_N"],
                    "status": limited.metrics["status"],
                    "failure_criterion": (limited.metrics["failure"] or {}).get("criterion"),
                    "failure_time_s": (limited.metrics["failure"] or {}).get("time_s"),
                }
            )
        return rows

    def assembly_rows(self) -> list[dict]:
        """The line in each assembly mode: which joints saturate, peak torques.

        Returns
        -------
        list of dict
            ``elbow_signs``, ``saturated_joints``, ``peak_torque_Nm`` (n_q values, N m),
            ``settle_time_path_s`` (s) of each mode.
        """
        rows = []
        for signs in ASSEMBLY_MODES:
            name = "line" if signs == ASSEMBLY_MODES[0] else f"line_elbows_{signs[0]:+d}{signs[1]:+d}"
            run = self.runs[name]
            rows.append(
                {
                    "elbow_signs": list(signs),
                    "saturated_joints": saturated_joints(run),
                    "peak_torque_Nm": run.metrics["peak_torque_Nm"],
                    "settle_time_path_s": run.metrics["settle_time_path_s"],
                }
            )
        return rows


def saturated_joints(run: ScenarioRun) -> list[int]:
    """Joint numbers (1-4) whose torque reached the limit during the run."""
    return [int(key[3:]) for key, value in run.metrics["saturation"].items() if value["saturated"]]


def early_force_error(run: ScenarioRun, until: float = 0.1) -> float:
    """max |F_I - F_I,d| (N) over t < ``until`` s."""
    result = run.result
    return float(np.max(result.force_error[result.time < until]))


def run_reproduction(
    *, workers: int | None = None, progress: Callable[[str, int, int], None] | None = None
) -> Reproduction:
    """Run every scenario of :func:`planned_scenarios` (see :func:`.batch.run_many`).

    Parameters
    ----------
    workers : int, optional
        Processes (default one per core).
    progress : callable, optional
        ``progress(name, done, total)``.

    Returns
    -------
    Reproduction

    Raises
    ------
    Interrupted
        Ctrl-C (the runs finished so far).
    """
    jobs: dict[str, tuple] = {name: (scenario, {}) for name, scenario in planned_scenarios().items()}
    return Reproduction(run_many(jobs, workers=workers, progress=progress))
