"""``closedchain compare --quick`` end to end: the CLI, its real outputs (comparison.md,
comparison.csv with its documented columns, comparison_claims.json, the figures).

One run of the whole quick grid (the command as a user types it, two worker processes),
shared by the tests below. What is checked is what the command promises: one row per case
of the quick grid, the columns the README documents, no silent NaN, the compiled loop on
the rows the study routes there, every figure the report links, and verdicts that the
report and the JSON agree on.

In the default run (issue 12: "make --quick part of the tests, end to end"): the quick
grid is 160 runs (and 4 for two figures), ~100 s of CPU now that the paper's law, the
remedies and the algebraic baselines run compiled (only the QPs and the MuJoCo rows in
Python), ~55 s of wall time on 2 cores with warm library caches.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import pytest

from closedchain.analysis.comparison.study import (
    COMPILED,
    REMEDIES,
    TORQUE_COMPILED,
    Case,
    compiles,
    plan_cases,
)
from closedchain.interfaces.cli import main

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

README = Path(__file__).resolve().parents[1] / "README.md"
QUICK = dict(masses=(1.0, 20.0), periods=(1e-3, 5e-3, 20e-3), delays=(0.0, 2e-3))

FIGURES = (
    "errors_line.png",
    "errors_circle.png",
    "errors_figure_eight.png",
    "stability_map.png",
    "mass_robustness.png",
    "friction_margin.png",
    "actuator_loss.png",
)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "quick"
    assert main(["compare", "--quick", "--out", str(out), "--quiet", "--jobs", "2"]) == 0
    with open(out / "comparison.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return out, rows


def _documented_columns() -> set[str]:
    """The column names the README's compare section spells in backticks."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Against the alternatives") :]
    section = section[: section.index("\n## ", 1)]
    return set(re.findall(r"`([A-Za-z_0-9.]+)`", section))


def test_one_row_per_case_of_the_quick_grid(quick):
    _, rows = quick
    cases = plan_cases(**QUICK)
    assert sorted(
        (
            r["controller"],
            r["path"],
            r["condition"],
            float(r["plant_mass_kg"]),
            float(r["control_period_s"]),
            float(r["input_delay_s"]),
            r["plant"],
        )
        for r in rows
    ) == sorted(
        (c.controller, c.path, c.condition, c.plant_mass, c.control_period, c.input_delay, c.plant)
        for c in cases
    )


def test_columns_are_the_documented_ones(quick):
    _, rows = quick
    metrics_json = {
        "status",
        "failure",
        "samples",
        "settle_time_position_s",
        "settle_time_path_s",
        "tracking_rms_after_0.5s_m",
        "tracking_max_after_0.5s_m",
        "final_position_error_m",
        "force_error_max_after_0.1s_N",
        "force_error_max_after_0.5s_N",
        "force_error_max_N",
        "peak_torque_Nm",
        "max_condition_number",
        "max_closure_error_m",
    }  # run_metrics' docstring, less message/saturation
    study = {
        "controller",
        "path",
        "condition",
        "plant_mass_kg",
        "control_period_s",
        "input_delay_s",
        "plant",
        "loop",
        "force_rms_after_0.1s_N",
        "peak_torque_max_Nm",
        "time_at_limit_s",
        "torque_squared_integral_N2m2s",
        "step_time_median_s",
        "stable",
        "tracking_max_after_1s_m",
        "final_mass_estimate_kg",
    }
    assert set(rows[0]) == metrics_json | study
    assert {
        "loop",
        "force_rms_after_0.1s_N",
        "peak_torque_max_Nm",
        "time_at_limit_s",
        "torque_squared_integral_N2m2s",
        "step_time_median_s",
        "stable",
        "tracking_max_after_1s_m",
        "final_mass_estimate_kg",
    } <= _documented_columns()


def test_values_are_numbers_or_marked_missing(quick):
    """A completed run has every statistic; nothing is NaN; the compiled loop ran exactly
    the rows the study routes to it (the paper's law and the remedies on the reduced plant, up to
    the path's period, with or without delay)."""
    _, rows = quick
    for row in rows:
        assert row["status"] in ("success", "out_of_tolerance", "failed"), row["status"]
        for key in (
            "tracking_max_after_0.5s_m",
            "force_rms_after_0.1s_N",
            "peak_torque_max_Nm",
            "step_time_median_s",
        ):
            if row["status"] != "failed":
                assert math.isfinite(float(row[key])) and float(row[key]) >= 0, (key, row)
        assert all(value.lower() != "nan" for value in row.values())
        case = Case(
            row["controller"],
            row["path"],
            row["condition"],
            float(row["plant_mass_kg"]),
            float(row["control_period_s"]),
            float(row["input_delay_s"]),
            row["plant"],
        )
        assert row["loop"] == ("compiled" if compiles(case) else "python"), case.name
    compiled = [r for r in rows if r["loop"] == "compiled"]
    assert {r["controller"] for r in compiled} == set(COMPILED) | set(REMEDIES) | set(TORQUE_COMPILED)
    assert all(r["plant"] == "reduced" for r in compiled)
    assert any(float(r["input_delay_s"]) > 0 for r in compiled)  # the delayed cells too


def test_report_figures_and_claims(quick):
    out, rows = quick
    text = (out / "comparison.md").read_text(encoding="utf-8")
    assert f"{len(rows)} runs" in text
    for name in FIGURES:
        assert (out / "figures" / name).stat().st_size > 1000
        assert f"](figures/{name})" in text  # the report links every figure
    listed = json.loads((out / "comparison_claims.json").read_text(encoding="utf-8"))
    assert {c["id"] for c in listed} == {"A-1", "A-2", "A-3", "A-4", "A-5"}
    for claim in listed:
        assert f"| {claim['id']} |" in text and f"**{claim['verdict']}**" in text
