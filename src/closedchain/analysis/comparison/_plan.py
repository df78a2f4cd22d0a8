"""The comparison's plan (private: :mod:`.study` is the API and re-exports it all): the
controllers compared, the conditions swept (masses, control periods, input delays) and
the records of one case and its result. Units: kg, s.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._tables import NOMINAL_MASS

__all__: list[str] = []

MASSES = (1.0, 5.0, 10.0, 15.0, 20.0, 30.0)  # kg, plant; the controllers assume 10 kg
PERIODS = (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3, 20e-3)  # s
DELAYS = (0.0, 1e-3, 2e-3, 5e-3)  # s
MAX_PLANT_STEP = 0.25e-3  # s: RK4 step of the plant, whatever the period


#: name (a key of closedchain.control.baselines.BASELINES) -> label
CONTROLLERS: dict[str, str] = {
    "paper": "paper: linearizing feedback + force integrators",
    "minimum_norm": "computed torque, minimum-norm distribution (no force control)",
    "algebraic_force": "computed torque, algebraic force distribution",
    "leader_follower": "leader-follower (master/slave), impedance follower",
    "optimal_load": "optimal load distribution: QP, least squared torques",
    "optimal_load_minimax": "optimal load distribution: QP, least largest torque",
    "lqr": "LQR designed at one operating point",
    "sampled": "paper's law, outer loop re-designed for the sampled, delayed loop "
    "(closedchain.control.sampled)",
    "sampled_force": "paper's law, only its force gain re-designed for the sampled loop "
    "(the motion loop's own limit)",
    "integral": "paper's law + integral action on the motion channels, conditional "
    "anti-windup (closedchain.control.integral)",
    "adaptive": "paper's law + object-mass adaptation (closedchain.control.adaptive)",
}
#: The controllers that are the paper's law (its outer loop designed one way or another):
#: the compiled closed loop runs them (:func:`compiles`).
COMPILED = ("paper", "sampled", "sampled_force")
#: The baselines whose laws are algebra (no QP): the compiled torque loop runs them
#: (:mod:`closedchain.simulation.compiled_torque`; with input delay too).
TORQUE_COMPILED = ("minimum_norm", "algebraic_force", "leader_follower", "lqr")
#: Variants without the mass sweep (nominal runs and the timing grid: to keep the sweep's size).
NO_MASS_SWEEP = ("optimal_load_minimax",)
#: Variants run on the circle's timing grid only (and its nominal run, the map's reference).
TIMING_ONLY = ("sampled_force",)
#: The mass-error remedies (issue 11, :mod:`..mass_remedies`): the paper's law with a
#: controller state (integrators; the mass estimator, mass only), which the compiled loop
#: carries in its step's state (:func:`compiles`). Their cases: nominal (on the
#: reduced plant only: the engines check the plant, not the law), the mass sweep, and of
#: the timing grid the two lines the map's summary reads (the 1 ms row: every
#: delay; the no-delay column: every period); the map shows the other cells as not run.
REMEDIES = ("integral", "adaptive")


@dataclass(frozen=True)
class Case:
    """One run: controller x path x condition (plant mass, control period, input delay).

    Attributes
    ----------
    controller : str
        A key of :data:`CONTROLLERS`.
    path : str
        "line", "circle" or "figure_eight" (:func:`~.study.paths`).
    condition : str
        "nominal", "mass" or "timing".
    plant_mass : float
        The plant's object mass, kg (the controllers assume 10 kg).
    control_period, input_delay : float
        s.
    plant : str
        "reduced" or "mujoco" (1e-3 kg links).
    """

    controller: str
    path: str
    condition: str = "nominal"  # "nominal", "mass" or "timing"
    plant_mass: float = NOMINAL_MASS
    control_period: float = 1e-3
    input_delay: float = 0.0
    plant: str = "reduced"  # or "mujoco" (1e-3 kg links)

    @property
    def name(self) -> str:
        return (
            f"{self.controller}_{self.path}_{self.condition}_m{self.plant_mass:g}"
            f"_T{1e3 * self.control_period:g}ms_d{1e3 * self.input_delay:g}ms_{self.plant}"
        )


@dataclass(frozen=True)
class CaseResult:
    """Metrics of a case (JSON-ready) and, for nominal cases, the run's arrays.

    Attributes
    ----------
    case : Case
    metrics : dict
        :func:`~closedchain.analysis.metrics.run_metrics`' keys and the comparison's own
        (SI units, named by their suffixes).
    result : SimulationResult or None
        The run (nominal cases only).
    """

    case: Case
    metrics: dict
    result: object | None = None
