"""The paper's law against its two remedies for a wrong load mass (issue 11, part 1).

The reproduction's mass study (:mod:`.reproduction.study`: the paper's line and circle with
the plant's object mass changed and the controller kept at its nominal 10 kg, 150 N m
limit), and the same on compare's figure-eight (:func:`.comparison.study.paths`), is run
once per law: ``paper`` (the reproduction's runs themselves), ``integral``
(:mod:`closedchain.control.integral`) and ``adaptive`` (:mod:`closedchain.control.adaptive`),
at :data:`REMEDY_MASSES` and the exact mass; and, as the references of what the torque
limit permits, ``exact`` (the paper's law told the plant's mass) and ``unlimited`` (that,
without the torque limit: the torque the path needs). :meth:`MassRemedies.rows` makes one
row per path, mass and law. :func:`planar_plan` does the same
for the shipped rigid-object scenarios with the plant's mass and/or inertia off, adding the
``inertial`` law (mass and inertia estimated, :mod:`closedchain.control.inertial`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.adaptive import MassAdaptation
from ..control.integral import IntegralAction
from ..errors import ParameterError
from .batch import run_many
from .metrics import SATURATION_SLACK
from .reproduction.study import UNLIMITED_TORQUE, planned_scenarios
from .scenario import Scenario, ScenarioRun

__all__ = [
    "HOLD_INTEGRAL",
    "LAWS",
    "PLANAR_LAWS",
    "PLANAR_SCENARIOS",
    "REMEDY_MASSES",
    "REMEDY_PATHS",
    "MassRemedies",
    "planar_plan",
    "remedy_plan",
    "remedy_scenario",
    "run_mass_remedies",
]

#: Plant object masses (kg) of the issue's targets, against the nominal 10 kg.
REMEDY_MASSES = (1.0, 5.0, 15.0, 20.0, 30.0)
#: The laws compared: the paper's, integral action (the default, and ``integral_hold``:
#: :data:`HOLD_INTEGRAL`), mass adaptation; and, as the references of what the torque limit
#: permits, the paper's law told the plant's true mass, with the limit (``exact``) and
#: without it (``unlimited``: the torque the path needs).
LAWS = ("paper", "integral", "integral_hold", "adaptive", "exact", "unlimited")
#: Integral action with its pole three times the default's and the "hold" anti-windup
#: (:mod:`closedchain.control.integral`): a third of the default's residual on a varying
#: bias, and at the exact mass near the paper's law through the saturated start.
HOLD_INTEGRAL = IntegralAction(integral_pole=3.0 * IntegralAction().integral_pole, anti_windup="hold")
#: The paths of the mass study: the paper's two and compare's figure-eight.
REMEDY_PATHS = ("line", "circle", "figure_eight")
#: The planar scenarios' laws: those, and ``inertial`` (mass and inertia adapted).
PLANAR_LAWS = ("paper", "integral", "adaptive", "inertial", "exact")
#: The windows of the table (s): tracking after TRACKING_AFTER, forces after FORCE_AFTER
#: (the issue's) and after SETTLED_AFTER (once the start's torque saturation is over).
TRACKING_AFTER, FORCE_AFTER, SETTLED_AFTER = 1.0, 0.1, 0.3


def remedy_scenario(scenario: Scenario, law: str) -> Scenario:
    """``scenario`` run by ``law`` (one of :data:`PLANAR_LAWS`, ``integral_hold`` or
    ``unlimited``): the paper's law unchanged, with the default :class:`IntegralAction`
    (``integral_hold``: :data:`HOLD_INTEGRAL`) or :class:`MassAdaptation`
    (``inertial``: with ``parameters = ("mass", "inertia")``), or told the plant's mass (and
    inertia; ``unlimited``: and without the torque limit).

    Parameters
    ----------
    scenario : Scenario
    law : str
        One of :data:`LAWS` or :data:`PLANAR_LAWS`.

    Returns
    -------
    Scenario
        ``scenario`` itself for ``paper``, else a copy named ``{name}_{law}``.

    Raises
    ------
    ParameterError
        An unknown law (one line naming it and the known ones).
    """
    if law == "paper":
        return scenario
    if law in ("integral", "integral_hold"):
        return dataclasses.replace(
            scenario,
            name=f"{scenario.name}_{law}",
            integral=(IntegralAction() if law == "integral" else HOLD_INTEGRAL),
        )
    if law == "adaptive":
        return dataclasses.replace(scenario, name=f"{scenario.name}_adaptive", adaptation=MassAdaptation())
    if law == "inertial":
        return dataclasses.replace(
            scenario,
            name=f"{scenario.name}_inertial",
            adaptation=MassAdaptation(parameters=("mass", "inertia")),
        )
    if law in ("exact", "unlimited"):
        obj = scenario.mechanism.object
        inertia = getattr(obj, "inertia", None)  # a rigid object's, kg m^2
        told: dict[str, Any] = {"nominal_inertia": inertia} if hasattr(obj, "inertia") else {}
        if law == "unlimited":
            told["torque_limit"] = UNLIMITED_TORQUE
        return dataclasses.replace(scenario, name=f"{scenario.name}_{law}", nominal_mass=obj.mass, **told)
    raise ParameterError(
        f"law = {law!r}: expected one of {', '.join(map(repr, dict.fromkeys((*LAWS, *PLANAR_LAWS))))}"
    )


def remedy_plan(masses=REMEDY_MASSES, paths=REMEDY_PATHS, laws=LAWS) -> dict:
    """name -> (path, mass kg, law, Scenario): the reproduction's mass runs (its
    ``{path}_mass_{m}kg`` scenarios, and the exact-mass ``{path}``) under each law; the
    figure-eight's (compare's path) with its plant's mass changed the same way.

    Parameters
    ----------
    masses : sequence of float
        Plant object masses, kg (the exact mass, 10 kg, is added).
    paths : sequence of str
        Among :data:`REMEDY_PATHS`.
    laws : sequence of str
        Among :data:`LAWS`.

    Returns
    -------
    dict
        Scenario name -> (path, plant mass kg, law, Scenario).
    """
    from .comparison.study import paths as compare_paths

    reproduction = dict(planned_scenarios())
    eight = compare_paths()["figure_eight"]
    reproduction["figure_eight"] = eight
    reproduction.update(
        {f"figure_eight_mass_{m:g}kg": eight.with_plant_mass(m, f"figure_eight_mass_{m:g}kg") for m in masses}
    )
    plan = {}
    for path in paths:
        for mass in (*masses, reproduction[path].nominal_mass):
            base = (
                reproduction[path]
                if mass == reproduction[path].nominal_mass
                else reproduction[f"{path}_mass_{mass:g}kg"]
            )
            for law in laws:
                scenario = remedy_scenario(base, law)
                plan[scenario.name] = (path, float(mass), law, scenario)  # type: ignore[arg-type]
    return plan


#: The planar scenarios of the issue's "same targets" (shipped files) and the errors (the
#: plant's object mass or inertia times these factors; the controller keeps the file's).
PLANAR_SCENARIOS = ("dual_arm_box", "three_finger_disc")
PLANAR_FACTORS = (0.5, 1.5)


def planar_plan(laws=PLANAR_LAWS, scenarios=PLANAR_SCENARIOS, factors=PLANAR_FACTORS) -> dict:
    """name -> (scenario name, error, law, Scenario): each planar scenario with the plant's
    object mass (error "mass x0.5", ...), inertia ("inertia x1.5", ...) or both ("both
    x0.5": mass and inertia times the factor) off, per law.

    Parameters
    ----------
    laws : sequence of str
        Among :data:`PLANAR_LAWS`.
    scenarios : sequence of str
        Shipped scenario names (:data:`PLANAR_SCENARIOS`).
    factors : sequence of float
        The plant's error factors, -.

    Returns
    -------
    dict
        Scenario name -> (scenario name, error, law, Scenario).
    """
    from importlib import resources
    from .config import load_scenario

    plan = {}
    for name in scenarios:
        base = load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")
        obj = base.mechanism.object
        for factor in factors:
            heavier = base.with_plant_mass(obj.mass * factor, f"{name}_mass_x{factor:g}")
            turned, both = (
                dataclasses.replace(
                    start,
                    name=f"{name}_{what}_x{factor:g}",
                    nominal_inertia=obj.inertia,  # type: ignore[union-attr]
                    mechanism=dataclasses.replace(
                        start.mechanism,
                        object=dataclasses.replace(start.mechanism.object, inertia=obj.inertia * factor),  # type: ignore[union-attr]
                    ),
                )
                for what, start in (("inertia", base), ("both", heavier))
            )
            for error, scenario in (
                (f"mass x{factor:g}", heavier),
                (f"inertia x{factor:g}", turned),
                (f"both x{factor:g}", both),
            ):
                for law in laws:
                    ruled = remedy_scenario(scenario, law)
                    plan[ruled.name] = (name, error, law, ruled)
    return plan


@dataclass(frozen=True)
class MassRemedies:
    """The runs of :func:`remedy_plan` (or :func:`planar_plan`) by name (frozen).

    Attributes
    ----------
    runs : dict
        Scenario name -> ScenarioRun.
    keys : dict
        Scenario name -> (path, plant mass kg, law), or (scenario, error, law) for the
        planar runs.
    """

    runs: dict[str, ScenarioRun]
    keys: dict[str, tuple]

    def rows(self) -> list[dict]:
        """One row per run: path (the scenario), plant_mass_kg, error (the planar runs'
        "mass x0.5", "inertia x1.5", ...; None for the paper's), law, status, criterion,
        tracking_max_after_1s_m (the line ends at 1 s: its last sample),
        tracking_max_after_0.5s_m, force_error_max_after_0.1s_N,
        force_error_max_after_0.3s_N, final_mass_estimate_kg (None without adaptation),
        integral_max (largest |xi|, m s or rad s; None without integral action),
        peak_torque_over_limit and peak_torque_over_limit_after_0.3s (largest |tau_i| /
        limit_i, -), peak_torque_after_0.1s_Nm (the ``unlimited`` law's: the torque the
        path needs once the start is over), time_at_limit_s and time_at_limit_after_0.3s_s
        (samples with a torque at its limit times the period, s); on a rigid object also
        plant_inertia_kg_m2 and final_inertia_estimate_kg_m2 (the inertial law's; None
        otherwise); angle_max_after_0.5s_rad (rad; None without an angle).

        Returns
        -------
        list of dict
            One per run, in the runs' order, with those keys.
        """
        rows = []
        for name, run in self.runs.items():
            path, mass, law = self.keys[name]
            error = mass if isinstance(mass, str) else None
            mass = run.scenario.mechanism.object.mass if error else mass
            result = run.result
            time = result.time
            memory = result.controller_memory

            def largest(values, after, time=time):
                window = values[time >= after - 1e-12]
                return float(window.max()) if window.size else None

            limit = np.asarray(result.torque_limit, dtype=float)
            torque = np.abs(result.torque)
            at_limit = np.any(torque >= limit - SATURATION_SLACK, axis=1)
            late = time >= SETTLED_AFTER - 1e-12
            rows.append(
                {
                    "path": path,
                    "plant_mass_kg": mass,
                    "error": error,
                    "law": law,
                    "status": str(result.status),
                    "criterion": None if result.failure is None else result.failure.criterion.value,
                    "tracking_max_after_1s_m": largest(result.position_error, TRACKING_AFTER),
                    "tracking_max_after_0.5s_m": largest(result.position_error, 0.5),
                    "force_error_max_after_0.1s_N": largest(result.force_error, FORCE_AFTER),
                    "force_error_max_after_0.3s_N": largest(result.force_error, SETTLED_AFTER),
                    "angle_max_after_0.5s_rad": (
                        largest(result.angle_error, 0.5) if result.angle_error is not None else None
                    ),
                    "final_mass_estimate_kg": (
                        memory[-1].mass if memory and law in ("adaptive", "inertial") else None
                    ),
                    "plant_inertia_kg_m2": getattr(run.scenario.mechanism.object, "inertia", None),
                    "final_inertia_estimate_kg_m2": (
                        memory[-1].inertia if memory and law == "inertial" else None
                    ),
                    "integral_max": (
                        float(max(np.abs(m.integral).max() for m in memory))
                        if memory and law.startswith("integral")
                        else None
                    ),
                    "peak_torque_over_limit": largest((torque / limit).max(axis=1), 0.0),
                    "peak_torque_over_limit_after_0.3s": largest((torque / limit).max(axis=1), SETTLED_AFTER),
                    "peak_torque_after_0.1s_Nm": largest(torque.max(axis=1), FORCE_AFTER),
                    "time_at_limit_s": float(np.count_nonzero(at_limit) * result.control_period),
                    "time_at_limit_after_0.3s_s": float(
                        np.count_nonzero(at_limit & late) * result.control_period
                    ),
                }
            )
        return rows


def run_mass_remedies(
    *,
    masses=None,
    paths=None,
    laws=None,
    workers: int | None = None,
    progress=None,
    planar: bool = False,
) -> MassRemedies:
    """Run :func:`remedy_plan` (one process per core by default), or with ``planar``
    :func:`planar_plan` (rows then hold the scenario as ``path`` and the error as
    ``plant_mass_kg``'s neighbour ``error``).

    Parameters
    ----------
    masses, paths : sequence, optional
        As for :func:`remedy_plan` (default :data:`REMEDY_MASSES`, :data:`REMEDY_PATHS`;
        keyword). Not with ``planar``: its runs are the shipped :data:`PLANAR_SCENARIOS`
        with the file's mass and inertia times ``PLANAR_FACTORS``.
    laws : sequence of str, optional
        As for :func:`remedy_plan` (default :data:`LAWS`), or with ``planar`` as for
        :func:`planar_plan` (default :data:`PLANAR_LAWS`).
    workers : int or None
        Processes (None: one per core).
    progress : callable or None
        As for :func:`~closedchain.analysis.batch.run_many`.
    planar : bool
        Run :func:`planar_plan` instead.

    Returns
    -------
    MassRemedies

    Raises
    ------
    ParameterError
        ``masses`` or ``paths`` with ``planar``; an unknown law (:func:`remedy_scenario`).
    """
    if planar:
        for name, value in (("masses", masses), ("paths", paths)):
            if value is not None:
                raise ParameterError(
                    f"{name} = {value!r}: not used with planar=True (the planar runs are "
                    f"{', '.join(PLANAR_SCENARIOS)} with the mass and inertia times "
                    f"{', '.join(map(str, PLANAR_FACTORS))}); leave it out"
                )
        plan = planar_plan(laws=PLANAR_LAWS if laws is None else laws)
    else:
        plan = remedy_plan(
            REMEDY_MASSES if masses is None else masses,
            REMEDY_PATHS if paths is None else paths,
            LAWS if laws is None else laws,
        )
    runs = run_many(
        {name: (entry[3], {}) for name, entry in plan.items()}, workers=workers, progress=progress
    )
    return MassRemedies(runs, {name: entry[:3] for name, entry in plan.items()})
