"""The paper's Section IV reproduced: the runs (:mod:`.study`), the paper's claims against
them with verdicts (:mod:`.claims`) and ``report.md`` (:mod:`.report`)."""

from .claims import Claim, evaluate_claims
from .report import claims_json, render_report
from .study import (
    PAPER_MASSES,
    UNLIMITED_TORQUE,
    Reproduction,
    early_force_error,
    paper_scenarios,
    planned_scenarios,
    run_reproduction,
    saturated_joints,
)

__all__ = [
    "Claim",
    "PAPER_MASSES",
    "Reproduction",
    "UNLIMITED_TORQUE",
    "claims_json",
    "early_force_error",
    "evaluate_claims",
    "paper_scenarios",
    "planned_scenarios",
    "render_report",
    "run_reproduction",
    "saturated_joints",
]
