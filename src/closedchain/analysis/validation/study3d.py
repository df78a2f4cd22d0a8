"""3-D scenarios on every plant: each engine against the reduced plant, and the two engines'
grasp wrenches against each other (issue 10), every quantity with a stated bound.

:func:`run_validation_3d` runs each :class:`~closedchain.analysis.scenario3d.Scenario3D`
on the reduced plant (:class:`~closedchain.simulation.plant3d.ReducedPlant3D`), MuJoCo
(:class:`~closedchain.simulation.mujoco3d.MujocoPlant3D`) and Pinocchio
(:class:`~closedchain.simulation.pinocchio_plant3d.PinocchioPlant3D`), the same controller
on each. :meth:`Validation3D.checks` compares them sample by sample over the samples both
runs have (max over samples; SI units):

* per engine against the reduced run: ``com_difference_m`` (|com_e - com_r|, m),
  ``angle_difference_rad`` (the angle of R_r^T R_e, rad), ``internal_force_difference_N``
  (largest |t_e - t_r| over the tension coordinates, N), ``internal_moment_difference_Nm``
  (over the internal moments, N m; rigid grasps only), ``torque_difference_Nm`` (largest
  |tau_e - tau_r| over the joints, N m);
* per plant, its own ``closure_error_m`` (the largest grasp pose mismatch, m);
* MuJoCo against Pinocchio: ``wrench_force_difference_N`` and
  ``wrench_moment_difference_Nm`` (largest entry of the grasp wrenches' difference: the
  force of each arm on the object and, for a rigid grasp, its moment at the grasp point,
  world axes, as both engines report them). Both engines read their wrenches out of their
  own constraint forces, so this pins down the sign and the frame.

The bounds (:data:`BOUNDS`) are per engine, stated as a multiple of a scale of the
reduced run where the quantity scales with the load: F, the largest grasp force entry
(N); M = F L (N m), the moment such a force makes across the object (L: the largest
distance from the object's centre of mass to a grasp point, m; the grasp moments
themselves are ~0 when the internal moments are held at zero, so they are no scale);
T, the largest |torque| (N m). Why each
bound holds is said where it is defined. A check's verdict is ``within`` (value <=
bound), ``exceeds``, or ``n/a`` (no common samples, or no such coordinate).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import ParameterError
from ...model.internal3d import internal_names_3d
from ..batch import run_many_calls
from ._checks3d import UNITS as UNITS  # re-exported
from ._checks3d import Check
from ..scenario3d import PLANTS_3D, Scenario3D, ScenarioRun3D, run_scenario_3d

__all__ = ["BOUNDS", "Bound", "Check", "ENGINES", "Validation3D", "available_plants_3d", "run_validation_3d"]

ENGINES = ("mujoco", "pinocchio")
#: MuJoCo's soft equalities at a fresh state (no residual yet) deliver (A + R)^-1 A of
#: the rigid wrench: 1.1e-2 relative deficit measured on two UR5s (the weld's rotation
#: rows' regularization; simulation.mujoco3d's docstring, MuJoCo documentation,
#: Computation: Soft constraints). Twice that bounds every wrench difference it causes.
MUJOCO_WRENCH = 2e-2
#: Pinocchio closes the chain rigidly with the same equations (constraintDynamics) and
#: integrates by RK4 on the Lie group where the reduced plant integrates RK4 in joint
#: coordinates: both fourth order at 0.25 ms steps, so they differ by truncation and
#: rounding (measured <= 1e-12 relative). 1e-8 relative leaves 1e4 of margin and still
#: fails any modelling difference (a sign, a frame, a missing term: >= 1e-3).
PINOCCHIO_RELATIVE = 1e-8


@dataclass(frozen=True)
class Bound:
    """A bound: ``absolute`` (in the quantity's unit) plus ``relative`` times the scale
    named by ``scale`` ("F" N, "M" N m, "T" N m of the reduced run, or "" for none).

    Attributes
    ----------
    absolute : float
        In the quantity's unit.
    relative : float
        Dimensionless multiple of the scale.
    scale : str
        ``"F"``, ``"M"``, ``"T"`` or ``""``.
    """

    absolute: float = 0.0
    relative: float = 0.0
    scale: str = ""

    def value(self, scales: dict[str, float]) -> float:
        """The bound's value for a run's scales.

        Parameters
        ----------
        scales : dict of str to float
            ``{"F": N, "M": N m, "T": N m}`` (:meth:`Validation3D.scales`).

        Returns
        -------
        float
            ``absolute + relative * scales[scale]``, in the quantity's unit.
        """
        return self.absolute + (self.relative * scales[self.scale] if self.scale else 0.0)

    def text(self) -> str:
        """How the bound is made, e.g. ``"0.02 F"`` or ``"1e-06"``.

        Returns
        -------
        str
        """
        parts = ([f"{self.absolute:g}"] if self.absolute else []) + (
            [f"{self.relative:g} {self.scale}"] if self.scale else []
        )
        return " + ".join(parts) or "0"


#: (plant or "mujoco vs pinocchio", quantity) -> Bound. Pose: MuJoCo's welds leave a
#: closure residual of ~1e-8 m (the deficit over the equality's stiffness, relaxed in a
#: few 5e-4 s time constants); 1 um of centre of mass (1/5000 of the runs' 5 mm tracking
#: tolerance) and 1e-5 rad (1 um across the ~0.1 m between grasps) bound what that
#: residual moves. Torques: the controller answers a wrench deficit e with at most
#: k_F h ~ 0.3 of it per sample, which the residual's spring removes within one sample:
#: 1e-2 (MuJoCo) of T. Closure: the reduced plant and Pinocchio start on the closure and
#: hold it by Baumgarte's terms (float drift, ~1e-14 m); MuJoCo's is the residual above
#: (1 um, 1/100 of the runs' 1e-4 m closure limit).
BOUNDS = {
    ("mujoco", "com_difference_m"): Bound(1e-6),
    ("mujoco", "angle_difference_rad"): Bound(1e-5),
    ("mujoco", "internal_force_difference_N"): Bound(relative=MUJOCO_WRENCH, scale="F"),
    ("mujoco", "internal_moment_difference_Nm"): Bound(relative=MUJOCO_WRENCH, scale="M"),
    ("mujoco", "torque_difference_Nm"): Bound(relative=1e-2, scale="T"),
    ("mujoco", "closure_error_m"): Bound(1e-6),
    ("pinocchio", "com_difference_m"): Bound(1e-9),
    ("pinocchio", "angle_difference_rad"): Bound(1e-8),
    ("pinocchio", "internal_force_difference_N"): Bound(relative=PINOCCHIO_RELATIVE, scale="F"),
    ("pinocchio", "internal_moment_difference_Nm"): Bound(relative=PINOCCHIO_RELATIVE, scale="M"),
    ("pinocchio", "torque_difference_Nm"): Bound(relative=PINOCCHIO_RELATIVE, scale="T"),
    ("pinocchio", "closure_error_m"): Bound(1e-9),
    ("reduced", "closure_error_m"): Bound(1e-9),
    ("mujoco vs pinocchio", "wrench_force_difference_N"): Bound(relative=MUJOCO_WRENCH, scale="F"),
    ("mujoco vs pinocchio", "wrench_moment_difference_Nm"): Bound(relative=MUJOCO_WRENCH, scale="M"),
}


def available_plants_3d() -> tuple[str, ...]:
    """The reduced plant and the engines whose Python package is installed.

    Returns
    -------
    tuple of str
        ``"reduced"``, then those of :data:`ENGINES` installed.
    """
    return ("reduced",) + tuple(e for e in ENGINES if importlib.util.find_spec(e) is not None)


def _split(mechanism, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grasp wrenches (k, n_c) as (forces (k, 3 g), moments (k, 3 r)) entries."""
    forces, moments = [], []
    for piece in mechanism.constraint_slices():
        forces.append(values[:, piece][:, :3])
        moments.append(values[:, piece][:, 3:])
    return np.concatenate(forces, axis=1), np.concatenate(moments, axis=1)


def _largest(values: np.ndarray) -> float | None:
    return float(np.max(np.abs(values))) if values.size else None


def _angle(result, reference, n: int) -> np.ndarray:
    """The angle of R_r^T R_e per sample, by SimulationResult3D.angle_error's formula."""
    pair = dataclasses.replace(result, rotation=result.rotation[:n], rotation_desired=reference.rotation[:n])
    return pair.angle_error


@dataclass(frozen=True)
class Validation3D:
    """Runs by name ``{scenario}_{plant}`` (:class:`ScenarioRun3D`), the scenario names and
    the plants run (the reduced one first).

    Attributes
    ----------
    runs : dict of str to ScenarioRun3D
        By ``{scenario}_{plant}``.
    names : tuple of str
        The scenarios' names.
    plants : tuple of str
        The plants run, ``"reduced"`` first.
    """

    runs: dict[str, ScenarioRun3D]
    names: tuple[str, ...]
    plants: tuple[str, ...]

    def scales(self, name: str) -> dict[str, float]:
        """F (N), M (N m), T (N m) of the reduced run of scenario ``name`` (module doc).

        Parameters
        ----------
        name : str
            A scenario's name.

        Returns
        -------
        dict of str to float
            ``{"F": N, "M": N m, "T": N m}``.
        """
        run = self.runs[f"{name}_reduced"]
        mechanism = run.scenario.mechanism
        force = _largest(_split(mechanism, run.result.wrenches)[0]) or 0.0
        lever = max(
            float(np.linalg.norm(np.subtract(g.position, mechanism.object.com))) for g in mechanism.grasps
        )
        return {"F": force, "M": force * lever, "T": _largest(run.result.torque) or 0.0}

    def _check(self, name, compared, plant, quantity, value, scales) -> Check:
        bound = BOUNDS[(plant, quantity)]
        return Check(name, compared, quantity, value, bound.value(scales), bound.text())

    def checks(self) -> list[Check]:
        """Every check of every scenario (module doc), in table order.

        Returns
        -------
        list of Check
        """
        out = []
        for name in self.names:
            scales = self.scales(name)
            reference = self.runs[f"{name}_reduced"]
            mechanism = reference.scenario.mechanism
            moments = np.array(
                [not n.startswith("tension") for n in internal_names_3d(mechanism)], dtype=bool
            )
            out.append(
                self._check(
                    name,
                    "reduced",
                    "reduced",
                    "closure_error_m",
                    _largest(reference.result.closure_error),
                    scales,
                )
            )
            for plant in self.plants[1:]:
                result, ref = self.runs[f"{name}_{plant}"].result, reference.result
                n = min(len(result.time), len(ref.time))
                internal = result.internal[:n] - ref.internal[:n]
                values = {
                    "com_difference_m": _largest(np.linalg.norm(result.com[:n] - ref.com[:n], axis=1)),
                    "angle_difference_rad": _largest(_angle(result, ref, n)),
                    "internal_force_difference_N": _largest(internal[:, ~moments]),
                    "internal_moment_difference_Nm": _largest(internal[:, moments]),
                    "torque_difference_Nm": _largest(result.torque[:n] - ref.torque[:n]),
                }
                out += [
                    self._check(name, f"{plant} vs reduced", plant, quantity, value, scales)
                    for quantity, value in values.items()
                ]
                out.append(
                    self._check(name, plant, plant, "closure_error_m", _largest(result.closure_error), scales)
                )
            if set(ENGINES) <= set(self.plants):
                a, b = (self.runs[f"{name}_{e}"].result for e in ENGINES)
                n = min(len(a.time), len(b.time))
                forces, moments_w = _split(mechanism, a.wrenches[:n] - b.wrenches[:n])
                compared = " vs ".join(ENGINES)
                out += [
                    self._check(
                        name, compared, compared, "wrench_force_difference_N", _largest(forces), scales
                    ),
                    self._check(
                        name, compared, compared, "wrench_moment_difference_Nm", _largest(moments_w), scales
                    ),
                ]
        return out

    def rows(self) -> list[dict]:
        """:meth:`checks` as rows (``agreement3d.csv`` / ``.json``).

        Returns
        -------
        list of dict
            :meth:`Check.row` of each.
        """
        return [check.row() for check in self.checks()]

    def run_rows(self) -> list[dict]:
        """One row per run: scenario, plant, status, samples, seconds simulated.

        Returns
        -------
        list of dict
            scenario, plant, status, samples, simulated_s (s), message.
        """
        return [
            {
                "scenario": name,
                "plant": plant,
                "status": run.result.status.value,
                "samples": int(len(run.result.time)),
                "simulated_s": float(run.result.time[-1]) if len(run.result.time) else 0.0,
                "message": run.result.message,
            }
            for name in self.names
            for plant in self.plants
            for run in [self.runs[f"{name}_{plant}"]]
        ]


def _run_job(job: tuple[Scenario3D, str]) -> ScenarioRun3D:
    scenario, plant = job
    return run_scenario_3d(scenario, plant=plant)


def run_validation_3d(
    scenarios: dict[str, Scenario3D],
    *,
    plants: tuple[str, ...] | None = None,
    workers: int | None = 1,
    progress: Callable[[str, int, int], None] | None = None,
) -> Validation3D:
    """Run every scenario (name -> Scenario3D) on ``plants`` (default: the reduced plant
    and every installed engine; the reduced one is always run, first). workers: processes
    (:func:`~closedchain.analysis.batch.run_many_calls`; 1, the default, runs here and
    builds each scenario's controller once for all its plants). progress: as there.

    Parameters
    ----------
    scenarios : dict of str to Scenario3D
        Name -> scenario.
    plants : tuple of str, optional
        Of :data:`~closedchain.analysis.scenario3d.PLANTS_3D`.
    workers : int, optional
        Processes.
    progress : callable, optional
        ``progress(name, done, total)``.

    Returns
    -------
    Validation3D

    Raises
    ------
    ParameterError
        An unknown plant.
    Interrupted
        Ctrl-C (the runs finished so far).
    """
    plants = available_plants_3d() if plants is None else tuple(plants)
    for plant in plants:
        if plant not in PLANTS_3D:
            raise ParameterError(f"plant {plant!r}: expected one of {', '.join(PLANTS_3D)}")
    plants = ("reduced",) + tuple(p for p in plants if p != "reduced")
    jobs = {
        f"{name}_{plant}": (_run_job, (scenario, plant))
        for name, scenario in scenarios.items()
        for plant in plants
    }
    return Validation3D(run_many_calls(jobs, workers=workers, progress=progress), tuple(scenarios), plants)
