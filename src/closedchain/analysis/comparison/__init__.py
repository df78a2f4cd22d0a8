"""The paper's controller against the alternatives it argues against: the cases and runs
(:mod:`.study`), the verdicts and ``comparison.md`` (:mod:`.report`)."""

from .report import comparison_claims, force_loop_stable, render_comparison
from .study import (
    CONTROLLERS,
    Case,
    CaseResult,
    Comparison,
    build_controller,
    paths,
    plan_cases,
    run_case,
    run_comparison,
)

__all__ = [
    "CONTROLLERS",
    "Case",
    "CaseResult",
    "Comparison",
    "build_controller",
    "comparison_claims",
    "force_loop_stable",
    "paths",
    "plan_cases",
    "render_comparison",
    "run_case",
    "run_comparison",
]
