"""The controller on independent engines: agreement tables and the link-mass studies.

:func:`run_validation` runs scenarios (default: the paper's line and circle) on every
available plant (the reduced model, MuJoCo, Pinocchio; massless links of a description get
1e-3 kg on the engines), and, for the paper's paths, two link-mass studies: the controller
keeps assuming massless links while MuJoCo's links weigh :data:`LINK_MASSES` kg each; and
the heavy-link five-bar (``heavy_five_bar.toml``) on MuJoCo with a massless-link controller
against a link-mass-aware one. Differences are taken against the reduced-model run of the
same scenario, sample by sample.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import Callable

import numpy as np

import dataclasses
from importlib import resources

from ..batch import run_many
from ..config import load_scenario
from ..reproduction.study import paper_scenarios, saturated_joints
from ..scenario import Scenario, ScenarioRun

__all__ = [
    "ENGINE_LINK_MASS",
    "LINK_MASSES",
    "Validation",
    "available_plants",
    "heavy_scenarios",
    "run_validation",
]

ENGINE_LINK_MASS = 1e-3  # kg per massless link for the agreement runs
LINK_MASSES = (1e-3, 0.1, 0.5, 1.0, 2.0)  # kg per link for the MuJoCo study
PATHS = ("line", "circle")
#: The heavy-link study's controllers: the paper's massless-link model, and the plant's.
HEAVY_CONTROLLERS = ("massless", "plant")


def heavy_scenarios() -> dict[str, Scenario]:
    """The heavy-link five-bar with each controller of :data:`HEAVY_CONTROLLERS`.

    Returns
    -------
    dict of str to Scenario
        ``heavy_massless`` and ``heavy_plant``.
    """
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "heavy_five_bar.toml")
    return {
        f"heavy_{links}": dataclasses.replace(scenario, name=f"heavy_{links}", controller_links=links)
        for links in HEAVY_CONTROLLERS
    }


_MODULES = {"mujoco": "mujoco", "pinocchio": "pinocchio"}


def available_plants() -> tuple[str, ...]:
    """The reduced model and the engines whose Python package is installed.

    Returns
    -------
    tuple of str
        ``"reduced"``, then ``"mujoco"``, ``"pinocchio"`` where installed.
    """
    return ("reduced",) + tuple(
        kind for kind, module in _MODULES.items() if importlib.util.find_spec(module) is not None
    )


@dataclass(frozen=True)
class Validation:
    """Runs by name: ``{scenario}_{plant}``, ``{path}_mujoco_links_{mass}kg`` and
    ``heavy_{controller}_{plant}``.

    Attributes
    ----------
    runs : dict of str to ScenarioRun
        By the names above.
    plants : tuple of str
        The plants run (``"reduced"`` first).
    link_masses : tuple of float
        kg per link of the MuJoCo link-mass study (() where it did not run).
    names : tuple of str
        The scenarios' names.
    heavy : bool
        Whether the heavy-link five-bar ran.
    """

    runs: dict[str, ScenarioRun]
    plants: tuple[str, ...]
    link_masses: tuple[float, ...]
    names: tuple[str, ...] = PATHS
    heavy: bool = False

    def agreement_rows(self) -> list[dict]:
        """One row per scenario and plant: differences to the reduced model and run metrics.

        Returns
        -------
        list of dict
            ``position_difference_max_m``, ``position_difference_after_0.5s_m`` (m) and
            ``force_difference_after_0.1s_N`` (N), closure error (m), peak torques (N m), saturated joints,
            tracking (m) and status.
        """
        rows = []
        for path in self.names:
            reference = self.runs[f"{path}_reduced"].result
            for plant in self.plants:
                run = self.runs[f"{path}_{plant}"]
                rows.append(
                    {
                        "path": path,
                        "plant": plant,
                        **_differences(run, reference),
                        "max_closure_error_m": run.metrics["max_closure_error_m"],
                        "peak_torque_Nm": run.metrics["peak_torque_Nm"],
                        "saturated_joints": saturated_joints(run),
                        "tracking_max_after_0.5s_m": run.metrics["tracking_max_after_0.5s_m"],
                        "status": run.metrics["status"],
                    }
                )
        return rows

    def engine_rows(self) -> list[dict]:
        """MuJoCo against Pinocchio (when both ran): two engines, two ways to close the loop.

        Returns
        -------
        list of dict
            One per scenario: ``position_difference_max_m``, ``position_difference_after_0.5s_m`` (m) and
            ``force_difference_after_0.1s_N`` (N); [] unless both ran.
        """
        if not {"mujoco", "pinocchio"} <= set(self.plants):
            return []
        return [
            {
                "path": path,
                "plants": "mujoco vs pinocchio",
                **_differences(self.runs[f"{path}_mujoco"], self.runs[f"{path}_pinocchio"].result),
            }
            for path in self.names
        ]

    def heavy_rows(self) -> list[dict]:
        """The heavy-link five-bar: each controller on each plant (the massless-link model
        against the link-mass-aware one).

        Returns
        -------
        list of dict
            Tracking (m), force-error (N) and closure (m) metrics and status of each
            controller on each plant ([] where the study did not run).
        """
        rows = []
        for links in HEAVY_CONTROLLERS if self.heavy else ():
            for plant in self.plants:
                run = self.runs.get(f"heavy_{links}_{plant}")
                if run is None:
                    continue
                m = run.metrics
                rows.append(
                    {
                        "controller_links": links,
                        "plant": plant,
                        "tracking_rms_after_0.5s_m": m["tracking_rms_after_0.5s_m"],
                        "tracking_max_after_0.5s_m": m["tracking_max_after_0.5s_m"],
                        "force_error_max_after_0.1s_N": m["force_error_max_after_0.1s_N"],
                        "force_error_max_after_0.5s_N": m["force_error_max_after_0.5s_N"],
                        "max_closure_error_m": m["max_closure_error_m"],
                        "status": m["status"],
                    }
                )
        return rows

    def link_mass_rows(self) -> list[dict]:
        """One row per path and MuJoCo link mass: tracking and force errors, as the controller sees them.

        Returns
        -------
        list of dict
            Tracking (m), force-error (N), closure (m) metrics, saturated joints, the
            differences to the reduced model and status of each run.
        """
        rows = []
        for path in PATHS:
            reference = self.runs[f"{path}_reduced"].result
            for mass in self.link_masses:
                run = self.runs[_link_run(path, mass)]
                m = run.metrics
                rows.append(
                    {
                        "path": path,
                        "link_mass_kg": mass,
                        "tracking_rms_after_0.5s_m": m["tracking_rms_after_0.5s_m"],
                        "tracking_max_after_0.5s_m": m["tracking_max_after_0.5s_m"],
                        "force_error_max_after_0.1s_N": m["force_error_max_after_0.1s_N"],
                        "force_error_max_after_0.5s_N": m["force_error_max_after_0.5s_N"],
                        "max_closure_error_m": m["max_closure_error_m"],
                        "saturated_joints": saturated_joints(run),
                        **_differences(run, reference),
                        "status": m["status"],
                    }
                )
        return rows


def _link_run(path: str, mass: float) -> str:
    return f"{path}_mujoco_links_{mass:g}kg"


def _differences(run: ScenarioRun, reference) -> dict:
    """Position and interaction-force differences to ``reference`` over the common samples."""
    result = run.result
    n = min(len(result.time), len(reference.time))
    time = result.time[:n]
    position = np.linalg.norm(result.position[:n] - reference.position[:n], axis=1)
    force = np.linalg.norm(result.interaction_force[:n] - reference.interaction_force[:n], axis=1)
    late, settled = time >= 0.5 - 1e-12, time >= 0.1 - 1e-12
    return {
        "position_difference_max_m": float(position.max()),
        "position_difference_after_0.5s_m": float(position[late].max()) if late.any() else None,
        "force_difference_after_0.1s_N": float(force[settled].max()) if settled.any() else None,
    }


def run_validation(
    scenarios: dict[str, Scenario] | None = None,
    *,
    plants: tuple[str, ...] | None = None,
    link_masses: tuple[float, ...] | None = LINK_MASSES,
    heavy: bool = True,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> Validation:
    """Run ``scenarios`` (name -> Scenario; default: the paper's line and circle) on ``plants``
    (default: all installed). For the default scenarios, when MuJoCo is among the plants,
    also the link-mass study over ``link_masses`` (None or () to skip) and, with ``heavy``,
    the heavy-link five-bar with both controllers on every plant.

    Parameters
    ----------
    scenarios : dict of str to Scenario, optional
        Name -> scenario (default: the paper's line and circle).
    plants : tuple of str, optional
        Of ``"reduced"``, ``"mujoco"``, ``"pinocchio"`` (the reduced model is always run).
    link_masses : tuple of float, optional
        kg per link of the MuJoCo study (None or () to skip).
    heavy : bool
        Run the heavy-link five-bar study (default scenarios only).
    workers : int, optional
        Processes (default one per core).
    progress : callable, optional
        ``progress(name, done, total)``.

    Returns
    -------
    Validation

    Raises
    ------
    Interrupted
        Ctrl-C (the runs finished so far).
    """
    plants = available_plants() if plants is None else tuple(plants)
    if "reduced" not in plants:
        plants = ("reduced",) + plants
    default = scenarios is None
    scenarios = paper_scenarios() if scenarios is None else dict(scenarios)
    jobs = {
        f"{name}_{plant}": (scenario, {"plant": plant, "link_mass": ENGINE_LINK_MASS})
        for name, scenario in scenarios.items()
        for plant in plants
    }
    masses = tuple(link_masses or ()) if default and "mujoco" in plants else ()
    for path in PATHS if masses else ():
        for mass in masses:
            jobs[_link_run(path, mass)] = (scenarios[path], {"plant": "mujoco", "link_mass": mass})
    heavy = bool(heavy and default)
    if heavy:
        for name, scenario in heavy_scenarios().items():
            for plant in plants:
                jobs[f"{name}_{plant}"] = (scenario, {"plant": plant, "link_mass": ENGINE_LINK_MASS})
    return Validation(
        run_many(jobs, workers=workers, progress=progress), plants, masses, tuple(scenarios), heavy
    )
