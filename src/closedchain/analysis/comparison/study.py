"""The paper's controller against the alternatives it argues against.

Every controller runs on the same reduced plant, the same paths, the same
torque limit and the same reference trajectory (and, where MuJoCo is
installed, once more on the MuJoCo plant in nominal conditions);
each path is a :class:`~.scenario.Scenario` (its mechanism, the controllers' nominal
model, set-points and run settings), every controller is built from it by
:func:`build_controller`. :func:`run_comparison` sweeps

* nominal conditions on three paths (the paper's line and circle, and a
  figure-eight nobody was tuned on),
* the plant's object mass (:data:`MASSES`) against a nominal 10 kg,
* sampled data and delay: control periods :data:`PERIODS` x input delays
  :data:`DELAYS` on the circle, for the stability map.

A case is *stable* when the run completes, the tracking error after 0.5 s
stays below :data:`TRACKING_LIMIT` and the interaction-force error after 0.5 s
stays below :data:`FORCE_LIMIT` more than the same controller's on the same
path in nominal conditions (1 ms, no delay, exact mass). For the laws that hold
F_I,d (the paper's, algebraic distribution) that is "force error under 1 N";
for those that do not aim at F_I,d exactly (minimum norm: no force control; the
QP: a band; LQR: a linear model) it asks that sampling and delay do not make
their force behaviour more than 1 N worse.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
from typing import Any, Callable, cast

import numpy as np

from ...control import ConstantForce
from ...simulation import simulate, simulate_compiled
from ...simulation.compiled_torque import simulate_torque_compiled
from ...simulation.plants import make_plant
from ...simulation.reduced_plant import ReducedPlant
from ...trajectories import FigureEight
from ..batch import run_many_calls
from ..metrics import SATURATION_SLACK, run_metrics
from ..reproduction.study import paper_scenarios
from ..path_checks import check_scenario
from ..scenario import Scenario
from ._plan import (
    COMPILED,
    CONTROLLERS,
    DELAYS,
    MASSES,
    MAX_PLANT_STEP,
    NO_MASS_SWEEP,
    PERIODS,
    REMEDIES,
    TIMING_ONLY,
    TORQUE_COMPILED,
    Case,
    CaseResult,
)
from ._runs import _python_step_times, _remedy_metrics, _Timed
from ._tables import FORCE_LIMIT as FORCE_LIMIT  # re-exported: the report reads them here
from ._tables import NOMINAL_MASS, Comparison
from ._tables import TRACKING_LIMIT as TRACKING_LIMIT

__all__ = [
    "COMPILED",
    "Case",
    "CaseResult",
    "CONTROLLERS",
    "Comparison",
    "build_controller",
    "compiles",
    "NO_MASS_SWEEP",
    "REMEDIES",
    "plan_cases",
    "run_case",
    "run_comparison",
    "paths",
]


def build_controller(
    name: str, scenario: Scenario, *, control_period: float | None = None, input_delay: float = 0.0
):
    """The controller ``name`` (a key of :data:`CONTROLLERS`) for ``scenario``: its nominal
    model, trajectory, force and self-motion set-points, channels and torque limit (the
    paper's controller is the scenario's own, with its outer loop; ``sampled`` is that law
    with the outer loop designed for ``control_period`` (default the scenario's) and
    ``input_delay`` s; ``integral`` and ``adaptive`` are that law with the default
    :class:`~closedchain.control.integral.IntegralAction` or
    :class:`~closedchain.control.adaptive.MassAdaptation`, the scenario files' options).

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    scenario : Scenario
        One of :func:`paths`.
    control_period, input_delay : float, optional
        s, the ``sampled`` design's (the period: default the scenario's).

    Returns
    -------
    Controller
        The paper's law (:class:`~closedchain.control.TrajectoryForceController`) or a baseline.

    Raises
    ------
    ParameterError
        An unknown name, or a baseline that does not apply to the chain
        (:func:`~closedchain.control.baselines.make_controller`).
    """
    if name == "paper":
        return scenario.controller()
    if name in REMEDIES:  # the mass study's own scenarios (IntegralAction(), ...)
        from ..mass_remedies import remedy_scenario

        return remedy_scenario(scenario, name).controller()
    if name in ("sampled", "sampled_force"):
        designed = dataclasses.replace(
            scenario,
            gain_design="sampled",
            input_delay=input_delay,
            control_period=scenario.control_period if control_period is None else control_period,
        )
        if name == "sampled_force":
            designed = dataclasses.replace(
                scenario,
                outer_loop=dataclasses.replace(
                    scenario.outer_loop, force_gain=designed.designed_outer_loop().force_gain
                ),
            )
        return designed.controller()
    from ...control.baselines import make_controller

    setpoint = (
        scenario.self_motion_setpoint
        if scenario.self_motion_setpoint is not None
        else (scenario.initial_self_motion or None)
    )
    return make_controller(
        name,
        scenario.controller_model(),
        scenario.trajectory,
        torque_limit=scenario.torque_limit,
        force_setpoint=ConstantForce(scenario.force_setpoint),
        self_motion_setpoint=setpoint,
        motion=scenario.motion,
        internal_forces=scenario.internal_forces,
    )


@functools.lru_cache(maxsize=None)
def paths() -> dict[str, Scenario]:
    """The three paths: the paper's line and circle, and a figure-eight (start on it, at rest).
    Cached: treat the returned scenarios as read-only."""
    base = paper_scenarios()
    eight = FigureEight((0.5, 1.1), 0.5, 0.35, 3.0)
    base["figure_eight"] = dataclasses.replace(
        base["circle"],
        name="figure_eight",
        trajectory=eight,
        initial_position=tuple(
            eight.sample(0.0).pose_jet(base["circle"].mechanism.object.pose_size)[0].tolist()
        ),
        duration=3.0,
    )
    return base


@functools.lru_cache(maxsize=None)
def _checked(path: str) -> Scenario:
    """The path's scenario, checked once per process (reach and conditioning of every
    desired sample: the same for every controller)."""
    scenario = paths()[path]
    check_scenario(scenario)
    return scenario


def compiles(case: Case) -> bool:
    """Whether ``case`` runs through the compiled closed loop
    (:class:`~closedchain.simulation.CompiledClosedLoop`): the paper's law (the controllers
    of :data:`COMPILED`, each a :class:`~closedchain.control.TrajectoryForceController`,
    and the remedies of :data:`REMEDIES`, whose integrators and mass estimate the compiled
    step carries) on the reduced RK4 plant, with or without input delay (its whole
    periods compiled in as a queue), at a control period up to the path's (a longer period
    compiles a step of more RK4 substeps, ~13 s at 20, for a run of few samples: Python is
    cheaper there). The baselines of :data:`TORQUE_COMPILED` run through the compiled
    torque loop (:class:`~closedchain.simulation.compiled_torque.CompiledTorqueLoop`)
    under the same conditions; the QPs (a solver with bounds) run with
    :func:`~closedchain.simulate`.

    Parameters
    ----------
    case : Case

    Returns
    -------
    bool
    """
    scenario = paths()[case.path]
    return (
        (case.controller in COMPILED or case.controller in REMEDIES or case.controller in TORQUE_COMPILED)
        and case.plant == "reduced"
        and scenario.method == "rk4"
        and case.control_period <= scenario.control_period * (1 + 1e-9)
    )


def run_case(case: Case, *, compiled: bool | None = None) -> CaseResult:
    """Build and simulate one case on its plant; compute its metrics. compiled: None (where
    :func:`compiles`), False (always :func:`~closedchain.simulate`) or True (the compiled
    loop; raises where it does not apply). The row's ``loop`` says which ran.

    Parameters
    ----------
    case : Case
    compiled : bool, optional

    Returns
    -------
    CaseResult
        Its metrics (SI units); the run itself for a nominal case.

    Raises
    ------
    ParameterError
        compiled=True where the compiled loop does not apply (a QP's law, a plant not RK4).
    UnreachableError, SingularConfigurationError
        A path the path checks reject (:func:`~..path_checks.check_scenario`).
    """
    scenario = _checked(case.path)
    controller = build_controller(
        case.controller, scenario, control_period=case.control_period, input_delay=case.input_delay
    )
    plant_scenario = scenario.with_plant_mass(case.plant_mass, scenario.name)
    plant = make_plant(
        case.plant,
        plant_scenario.mechanism,
        torque_limit=scenario.torque_limit,
        substeps=max(1, math.ceil(case.control_period / MAX_PLANT_STEP - 1e-9)),
        method=scenario.method,
    )
    run: dict[str, Any] = dict(
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=case.control_period,
        initial_torques=scenario.initial_torques,
        self_motion=scenario.initial_self_motion,
        limits=scenario.limits,
    )
    if compiled is None:
        compiled = compiles(case)
    if compiled:
        # compiles(case): the reduced RK4 plant, the only one the compiled loops take
        loop = simulate_torque_compiled if case.controller in TORQUE_COMPILED else simulate_compiled
        result = loop(
            cast(ReducedPlant, plant), controller, exact_condition=True, input_delay=case.input_delay, **run
        )
        seconds = _python_step_times(controller, result)
    else:
        timed = _Timed(controller)
        result = simulate(plant, timed, input_delay=case.input_delay, **run)
        seconds = timed.seconds
    metrics = run_metrics(result, scenario.trajectory, scenario.duration)
    time_grid, torque = result.time, result.torque
    limit = np.asarray(result.torque_limit, dtype=float)
    saturated = np.any(np.abs(torque) >= limit - SATURATION_SLACK, axis=1)
    after = time_grid >= 0.1 - 1e-12
    force_error = result.force_error
    metrics.update(
        {
            "controller": case.controller,
            "path": case.path,
            "condition": case.condition,
            "plant_mass_kg": case.plant_mass,
            "control_period_s": case.control_period,
            "input_delay_s": case.input_delay,
            "plant": case.plant,
            "loop": "compiled" if compiled else "python",
            "force_rms_after_0.1s_N": float(np.sqrt(np.mean(force_error[after] ** 2)))
            if after.any()
            else None,
            "peak_torque_max_Nm": float(np.max(np.abs(torque))) if len(torque) else None,
            "time_at_limit_s": float(np.count_nonzero(saturated) * case.control_period),
            "torque_squared_integral_N2m2s": float(np.sum(torque**2) * case.control_period),
            "step_time_median_s": float(np.median(seconds)) if seconds else None,
            **_remedy_metrics(result, time_grid, adapting=case.controller == "adaptive"),
        }
    )
    return CaseResult(case, metrics, result if case.condition == "nominal" else None)


def plan_cases(
    *,
    controllers=tuple(CONTROLLERS),
    masses=MASSES,
    periods=PERIODS,
    delays=DELAYS,
    engines: tuple[str, ...] | None = None,
) -> list[Case]:
    """Nominal cases on every path (on the reduced plant and on ``engines``, default MuJoCo
    when installed), the mass sweep on every path, the timing grid on the circle.

    Parameters
    ----------
    controllers : sequence of str
        Keys of :data:`CONTROLLERS` (default all).
    masses : sequence of float
        Plant object masses, kg (:data:`MASSES`).
    periods, delays : sequence of float
        Control periods and input delays, s (:data:`PERIODS`, :data:`DELAYS`).
    engines : tuple of str, optional
        Plants of the nominal runs besides "reduced" (default ("mujoco",) where installed).

    Returns
    -------
    list of Case
    """
    if engines is None:
        engines = ("mujoco",) if importlib.util.find_spec("mujoco") is not None else ()
    cases = []
    for controller in controllers:
        if controller in TIMING_ONLY:
            cases += [Case(controller, "circle")]
            cases += [
                Case(controller, "circle", "timing", control_period=p, input_delay=d)
                for p in periods
                for d in delays
                if (p, d) != (1e-3, 0.0)
            ]
            continue
        cases += [
            Case(controller, path, plant=plant)
            for plant in ("reduced", *(() if controller in REMEDIES else engines))
            for path in ("line", "circle", "figure_eight")
        ]
        if controller not in NO_MASS_SWEEP:
            for path in ("line", "circle", "figure_eight"):
                cases += [Case(controller, path, "mass", plant_mass=m) for m in masses if m != NOMINAL_MASS]
        cases += [
            Case(controller, "circle", "timing", control_period=p, input_delay=d)
            for p in periods
            for d in delays
            if (p, d) != (1e-3, 0.0) and (controller not in REMEDIES or math.isclose(p, 1e-3) or d == 0.0)
        ]
    return cases


def run_comparison(
    *,
    cases: list[Case] | None = None,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    extras: bool = False,
) -> Comparison:
    """Run ``cases`` (default :func:`plan_cases`) in parallel; see :mod:`.batch`. extras:
    also the figures' own runs (:data:`.extras.EXTRA_RUNS`), in the same batch.

    Parameters
    ----------
    cases : list of Case, optional
    workers : int, optional
        Processes (default one per CPU core).
    progress : callable, optional
        ``progress(name, done, total)``, runs.
    extras : bool

    Returns
    -------
    Comparison
        The results in the cases' order.

    Raises
    ------
    Interrupted
        Ctrl-C (:func:`~closedchain.analysis.batch.run_many_calls`).
    """
    from .extras import EXTRA_RUNS

    cases = plan_cases() if cases is None else cases
    # longest first (a pool that starts the long runs last idles a core at the end); the
    # results keep the cases' order; the extras (a few seconds each) go first
    ordered = sorted(cases, key=_cost, reverse=True)
    jobs: dict[str, tuple[Callable[..., Any], object]] = dict(EXTRA_RUNS) if extras else {}
    results = run_many_calls(
        {**jobs, **{case.name: (run_case, case) for case in ordered}}, workers=workers, progress=progress
    )
    return Comparison([results[case.name] for case in cases], {name: results[name] for name in jobs})


def _cost(case: Case) -> float:
    """A rough relative cost of a case (for the order of the runs only): its samples, the
    compiled loop's runs ~20x cheaper per sample than Python's, MuJoCo's ~2x dearer."""
    samples = paths()[case.path].duration / case.control_period
    if compiles(case):
        return samples / 20
    return samples * (2.0 if case.plant != "reduced" else 1.0)
