"""`closedchain reproduce`: files, and the numbers behind every verdict of report.md.

The reproduction runs once per test session (about 50 s on 2 cores). Where a
number has an independent reason (the paper's claim, a theory of the sampled
loop, algebra) the assertion uses it; the rest are regression bands around
the values measured when the report was written, wide enough for
floating-point differences between machines (a few per cent) and narrow
enough that a changed controller, plant or metric shows.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from closedchain.analysis.reproduction.claims import FORCE_HELD, VIRTUALLY_ZERO
from closedchain.interfaces.cli import main
from test_cli_tools import PAPER_COLUMNS


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction") / "out"
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())}
    return out, claims


def test_files_written(reproduction):
    out, _ = reproduction
    runs = [p for p in out.iterdir() if p.is_dir() and p.name != "figures"]
    assert len(runs) >= 2 + 2 * 7
    for run in runs:
        with open(run / "timeseries.csv") as handle:
            assert handle.readline().strip() == ",".join(PAPER_COLUMNS)
        table = np.loadtxt(run / "timeseries.csv", delimiter=",", skiprows=1)
        assert table.shape[1] == 25 and np.all(np.isfinite(table))
        metrics = json.loads((run / "metrics.json").read_text())
        # the paper's runs succeed; the studies' variations may leave a tolerance (a mass
        # error: no integral action), and the 30 kg circle is lost (test_mass_claims)
        allowed = ("success",) if run.name in ("line", "circle") else ("success", "out_of_tolerance")
        if run.name != "circle_mass_30kg":
            assert metrics["status"] in allowed, (run.name, metrics["message"])
        assert np.allclose(np.diff(table[:, 0]), metrics["scenario"]["simulation"]["control_period"])
    figures = sorted(p.name for p in (out / "figures").iterdir())
    for number in range(4, 18):
        assert any(name.startswith(f"fig{number:02d}_") for name in figures), number
    for path in ("line", "circle"):  # the errors the mm-level claims rest on
        assert (out / "figures" / f"{path}_errors.png").stat().st_size > 10_000
    report = (out / "report.md").read_text()
    for name in figures:
        assert f"figures/{name}" in report
    assert "nan" not in report.lower().replace("nanometre", "")
    assert (out / "mass_study.csv").read_text().count("\n") == 1 + 2 * 7


def test_every_claim_is_in_the_report_with_its_verdict(reproduction):
    out, claims = reproduction
    report = (out / "report.md").read_text()
    for claim in claims.values():
        assert f"| {claim['id']} |" in report and f"**{claim['verdict']}**" in report
    expected = {
        "S3-1": "holds",
        "S4B-1": "does not hold",
        "L-1": "holds",
        "L-2": "does not hold",
        "L-3": "holds",
        "L-4": "holds",
        "L-5": "does not hold",
        "L-6": "holds",
        "C-1": "holds",
        "C-2": "holds",
        "C-3": "holds",
        "C-4": "holds",
        "M-1": "does not hold",
        "M-2": "does not hold",
        "M-3": "does not hold",
    }
    assert {k: v["verdict"] for k, v in claims.items()} == expected


def test_section_three_and_poles(reproduction):
    _, claims = reproduction
    assert claims["S3-1"]["values"]["relative_degrees"] == [3, 3, 1, 1]
    assert claims["S3-1"]["values"]["phi_gap"] < 1e-12
    # The polynomial built from the printed poles has them as roots: +86.67 is algebra.
    assert claims["S4B-1"]["values"]["max_real_part_as_printed"] == pytest.approx(86.67, rel=1e-9)


def test_line_claims(reproduction):
    _, c = reproduction
    assert c["L-1"]["values"]["settle_time_path_s"] <= 1 / 3  # the paper's claim
    assert 0.22 <= c["L-1"]["values"]["settle_time_path_s"] <= 0.30  # regression (0.258)
    assert 0.43 <= c["L-2"]["values"]["settle_time_position_s"] <= 0.52  # regression (0.472)
    assert 3.0e-3 <= c["L-2"]["values"]["error_at_third_m"] <= 5.0e-3  # regression (3.97 mm)
    assert c["L-3"]["values"]["final_position_error_m"] < VIRTUALLY_ZERO
    # steady state judged over the last 0.1 s, not one sample: the worst of them is no
    # smaller than the last one, and still "virtually zero"
    steady = c["L-3"]["values"]["steady_state_max_error_m"]
    assert c["L-3"]["values"]["final_position_error_m"] <= steady < VIRTUALLY_ZERO
    assert c["L-4"]["values"]["early_peak_Nm"] == pytest.approx(150.0)  # the torque limit
    assert c["L-4"]["values"]["torque_limit_Nm"] == 150.0  # the scenario's
    assert c["L-4"]["values"]["late_peak_Nm"] < 75.0
    assert c["L-5"]["values"]["saturated_joints"] == [2, 3]
    assert c["L-5"]["values"]["joint1_any_mode"] is False
    assert c["L-6"]["values"]["force_error_after_0.1s_N"] < FORCE_HELD


def test_circle_claims(reproduction):
    _, c = reproduction
    assert c["C-1"]["values"]["settle_time_position_s"] <= 0.5  # the paper's claim
    assert 0.39 <= c["C-1"]["values"]["settle_time_position_s"] <= 0.48  # regression (0.434)
    assert c["C-2"]["values"]["force_error_after_0.1s_N"] < FORCE_HELD
    assert c["C-3"]["values"]["third_order_deviation"] < 0.05
    # Zero-order-hold theory of a first-order loop: 1 - k_F h = 1 - 300 * 0.001 per sample.
    # The drift term changes within a period (the linearization holds only at the sample
    # instants), which shifts the ratio at second order; measured 0.7015: tolerance 0.5 %.
    assert c["C-4"]["values"]["expected_ratio"] == pytest.approx(0.7)
    assert c["C-4"]["values"]["force_step_ratio"] == pytest.approx(0.7, rel=5e-3)


def test_mass_claims(reproduction):
    _, c = reproduction
    ten = c["M-1"]["values"]["ten_percent_tracking_m"]
    worst = c["M-1"]["values"]["worst_tracking_m"]
    assert 1.5e-3 <= ten["line"] <= 3.0e-3 and 1.5e-3 <= ten["circle"] <= 3.0e-3  # ~2.2 mm
    assert 0.035 <= worst["line"] <= 0.055  # regression (45 mm at 30 kg)
    # tracking lost at +200 % with saturation: the run fails when its error passes 0.1 m,
    # and keeps its samples up to the last one within that limit
    assert 0.09 < worst["circle"] <= 0.1
    assert c["M-1"]["values"]["failed"] == [c["M-1"]["values"]["failed"][0]]
    assert c["M-1"]["values"]["failed"][0].startswith("circle at 30 kg failed (divergence_tracking at ")
    assert 0.018 <= c["M-2"]["values"]["tracking_m"] <= 0.026  # regression (21.9 mm)
    # Independent reason for the growth: the quasi-static offset (k2/k0) g |m/m_nom - 1| of a
    # loop without integral action. The measured RMS follows it for every mass within a
    # constant factor (1.13-1.16 measured; the path's motion adds to the static offset).
    ratios = c["M-1"]["values"]["line_rms_over_predicted"]
    assert len(ratios) == 7 and all(1.0 <= r <= 1.35 for r in ratios)
    assert max(ratios) / min(ratios) < 1.1
    assert c["M-3"]["values"]["grows_with_heavier"] is True
    # issue 12: the lighter loads contradict "grows with the perturbation": the 1 kg run
    # (-90 %) has a smaller transient than the 9 kg run (-10 %), so the verdict fails
    lighter = c["M-3"]["values"]["early_force_lighter_N"]
    assert c["M-3"]["values"]["grows_with_lighter_error"] is False and lighter[0] < lighter[-1]
    # The force channel is exact whatever the mass: without torque limit the force error only
    # comes from the 1 ms hold (< 1 N), while the saturated runs see ~100 N.
    assert c["M-3"]["values"]["unlimited_force_error_max_N"] < 1.0
    assert min(c["M-3"]["values"]["early_force_heavier_N"]) > 50.0
