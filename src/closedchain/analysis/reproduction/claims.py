"""Each claim of the paper beside the value measured in the reproduction.

A :class:`Claim` holds the paper's words, where they are (section, figure),
the measured numbers (``values``, asserted by the tests), a verdict ("holds",
"does not hold", "not measurable") decided by the stated criterion, and an
explanation. Criteria are module constants so the report can quote them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...model import Chart, FiveBar
from ._responses import force_step_ratio, third_order_deviation
from .study import PAPER_MASSES, Reproduction, early_force_error, saturated_joints

__all__ = ["Claim", "evaluate_claims", "force_step_ratio", "third_order_deviation"]

VIRTUALLY_ZERO = 1e-4  # m: "virtually zero" steady-state error (0.1 mm)
STEADY_WINDOW = 0.1  # s: the end of the run over which "steady state" is judged
FORCE_HELD = 0.01 * np.hypot(1.0, 1.5)  # N: "maintained" = within 1 % of |F_I,d|
INSENSITIVE = 1e-3  # m: "insensitive" = tracking error after 0.5 s below 1 mm
RATE_TOLERANCE = 0.01  # relative: per-sample force-error ratio within 1 % of 1 - k_F h
SHAPE_TOLERANCE = 0.05  # relative RMS deviation from the third-order solution
HOLDS, FAILS, NOT_MEASURABLE = "holds", "does not hold", "not measurable"


@dataclass(frozen=True)
class Claim:
    """One claim: id, where in the paper, the paper's words, measurement, verdict, explanation.

    Attributes
    ----------
    id : str
        E.g. ``"L-1"`` (section: S3, S4B; L line, C circle, M mass).
    source : str
        Where in the paper (section, equations, figures).
    text : str
        The paper's words.
    measured : str
        The measurement, with its units.
    verdict : str
        ``"holds"``, ``"does not hold"`` or ``"not measurable"``, by the stated criterion.
    explanation : str
        The criterion and why the verdict.
    values : dict
        The measured numbers (SI units; asserted by the tests).
    """

    id: str
    source: str
    text: str
    measured: str
    verdict: str
    explanation: str
    values: dict = field(default_factory=dict)


def _verdict(ok: bool) -> str:
    return HOLDS if ok else FAILS


def evaluate_claims(reproduction: Reproduction) -> list[Claim]:
    """All claims of Sections III-IV with measured values and verdicts.

    Parameters
    ----------
    reproduction : Reproduction
        The runs of :func:`~.study.run_reproduction`.

    Returns
    -------
    list of Claim
        Section III, the line, the circle, the mass perturbation, in that order.
    """
    return [
        *_section_three(reproduction),
        *_line_claims(reproduction),
        *_circle_claims(reproduction),
        *_mass_claims(reproduction),
    ]


def _section_three(rep: Reproduction) -> list[Claim]:
    scenario = rep.runs["line"].scenario
    mechanism = scenario.controller_model()
    feedback = scenario.controller().linearization
    model = FiveBar.from_mechanism(mechanism)  # the paper's closed forms, eqs. (4), (6)
    chart = Chart(mechanism)
    q, pose = chart.configuration(np.array(model.inverse_kinematics((0.5, 1.2))[0:2]))
    q_dot, _ = chart.rates(q, pose, np.array([0.3, -0.2]))
    x = np.concatenate([q, q_dot, [20.0, 40.0, -20.0, -40.0]])
    theta = np.array(q[0:2])
    gap = float(np.max(np.abs(feedback.Phi(x) - np.vstack([model.A(theta), model.D(theta)]))))
    printed = np.poly([10.0, 86.67 + 50j, 86.67 - 50j]).real
    printed_roots = np.roots(printed)
    return [
        Claim(
            "S3-1",
            "Sec. III, eqs. (11)-(13)",
            "Relative degrees (3, 3, 1, 1); decoupling matrix Phi = [A; D].",
            f"derived relative degrees {feedback.relative_degrees}; max |Phi - [A; D]| = {gap:.1e}",
            _verdict(feedback.relative_degrees == (3, 3, 1, 1) and gap < 1e-12),
            "Derived by CasADi from the model's A, B, D (not typed in).",
            {"relative_degrees": feedback.relative_degrees, "phi_gap": gap},
        ),
        Claim(
            "S4B-1",
            "Sec. IV.B",
            "Position poles placed at -10, 86.67 + j50, 86.67 - j50 (as printed).",
            f"as printed, the closed loop has poles with real parts "
            f"{', '.join(f'{r.real:+.2f}' for r in printed_roots)} 1/s",
            FAILS,
            "The printed poles lie in the right half-plane (unstable): a sign lost in the "
            "scan. The reproduction uses -10, -86.67 +/- 50j.",
            {"max_real_part_as_printed": float(np.max(printed_roots.real))},
        ),
    ]


def _line_claims(rep: Reproduction) -> list[Claim]:
    run = rep.runs["line"]
    m, result = run.metrics, run.result
    at_third = float(result.position_error[np.argmin(np.abs(result.time - 1.0 / 3.0))])
    early = float(np.max(np.abs(result.torque[result.time < 0.1])))
    late = float(np.max(np.abs(result.torque[result.time >= 0.5])))
    limit = float(np.min(run.scenario.torque_limit))
    steady_from = float(result.time[-1]) - STEADY_WINDOW
    steady = float(np.max(result.position_error[result.time >= steady_from - 1e-12]))
    joints = saturated_joints(run)
    modes = rep.assembly_rows()
    joint1_any_mode = any(1 in row["saturated_joints"] for row in modes)
    return [
        Claim(
            "L-1",
            "Sec. IV.C, Figs. 4-6",
            "The object reaches the desired path within one third of a second, after which "
            "desired and actual paths are identical.",
            f"distance to the path < 1 mm from t = {m['settle_time_path_s']:.3f} s on",
            _verdict(m["settle_time_path_s"] is not None and m["settle_time_path_s"] <= 1 / 3),
            "Geometric path (Fig. 4): distance to the segment.",
            {"settle_time_path_s": m["settle_time_path_s"]},
        ),
        Claim(
            "L-2",
            "Sec. IV.C, Figs. 5-6",
            "... the desired trajectory (position in time) is reached within one third of a second.",
            f"|p - p_d| < 1 mm from t = {m['settle_time_position_s']:.3f} s on; "
            f"|p - p_d| = {1e3 * at_third:.2f} mm at t = 1/3 s",
            _verdict(m["settle_time_position_s"] is not None and m["settle_time_position_s"] <= 1 / 3),
            "The slow pole at -10 1/s leaves a few millimetres at 1/3 s: invisible at the "
            "scale of Fig. 4, but above 1 mm.",
            {"settle_time_position_s": m["settle_time_position_s"], "error_at_third_m": at_third},
        ),
        Claim(
            "L-3",
            "Sec. IV.C",
            "The steady-state error is virtually zero.",
            f"max |p - p_d| over the last {STEADY_WINDOW:g} s (t >= {steady_from:.2f} s): "
            f"{1e6 * steady:.1f} um (at t = 1 s: {1e6 * m['final_position_error_m']:.1f} um; "
            f"max after 0.5 s: {1e3 * m['tracking_max_after_0.5s_m']:.2f} mm)",
            _verdict(steady < VIRTUALLY_ZERO),
            f"Criterion: every sample of the last {STEADY_WINDOW:g} s below "
            f"{1e3 * VIRTUALLY_ZERO:.1f} mm (not one final sample).",
            {"final_position_error_m": m["final_position_error_m"], "steady_state_max_error_m": steady},
        ),
        Claim(
            "L-4",
            "Sec. IV.C, Figs. 7-8",
            "Since the system starts from rest, the torque requirements are initially high.",
            f"max |tau| = {early:.0f} N m for t < 0.1 s, {late:.0f} N m after 0.5 s",
            _verdict(early >= limit * (1.0 - 1e-9) and early > 2.0 * late),
            f"Criterion: the early demand reaches the {limit:g} N m torque limit (the "
            "actuators saturate) and is more than twice the late peak; a large early peak "
            "alone would hold for any start from rest.",
            {"early_peak_Nm": early, "late_peak_Nm": late, "torque_limit_Nm": limit},
        ),
        Claim(
            "L-5",
            "Sec. IV.C, Fig. 7",
            "The torque at joint 1 saturates at 150 N m.",
            f"saturated joints: {joints}; peak |tau1| = {m['peak_torque_Nm'][0]:.1f} N m",
            _verdict(1 in joints),
            "Joint 1 (left shoulder) has almost no lever arm at the start (object 7 cm from "
            "its axis); the left elbow (joint 2) and the right shoulder (joint 3) saturate "
            f"instead, and joint 1 saturates in {'some' if joint1_any_mode else 'none'} of the "
            "four assembly modes. The paper may number joints differently; its figure is not "
            "in the scanned text.",
            {"saturated_joints": joints, "joint1_any_mode": joint1_any_mode},
        ),
        Claim(
            "L-6",
            "Sec. IV.C, Fig. 9",
            "The interaction forces are maintained at the desired values, except for the "
            "first tenth of a second.",
            f"max |F_I - F_I,d| = {m['force_error_max_after_0.1s_N'] * 1e3:.1f} mN after 0.1 s "
            f"({early_force_error(run):.0f} N before, while torques saturate)",
            _verdict(m["force_error_max_after_0.1s_N"] < FORCE_HELD),
            f"Criterion: within {1e3 * FORCE_HELD:.0f} mN (1 % of |F_I,d|) after 0.1 s.",
            {"force_error_after_0.1s_N": m["force_error_max_after_0.1s_N"]},
        ),
    ]


def _circle_claims(rep: Reproduction) -> list[Claim]:
    run = rep.runs["circle"]
    m = run.metrics
    deviation = third_order_deviation(rep.runs["circle_mass_10kg_unlimited"])
    first_order = rep.runs["circle_zero_initial_torques_unlimited"]
    ratio = force_step_ratio(first_order)
    period = first_order.scenario.control_period
    gain = first_order.scenario.outer_loop.force_gain
    expected = 1.0 - gain * period  # type: ignore[operator]  # the paper's scalar gain
    return [
        Claim(
            "C-1",
            "Sec. IV.C, Figs. 10-12",
            "The system converges to the desired trajectory within half a second.",
            f"|p - p_d| < 1 mm from t = {m['settle_time_position_s']:.3f} s on "
            f"(path: {m['settle_time_path_s']:.3f} s)",
            _verdict(m["settle_time_position_s"] is not None and m["settle_time_position_s"] <= 0.5),
            "Criterion: 1 mm of the desired position.",
            {"settle_time_position_s": m["settle_time_position_s"]},
        ),
        Claim(
            "C-2",
            "Sec. IV.C, Fig. 15",
            "The desired interaction forces are maintained.",
            f"max |F_I - F_I,d| = {m['force_error_max_after_0.1s_N'] * 1e3:.2f} mN after 0.1 s",
            _verdict(m["force_error_max_after_0.1s_N"] < FORCE_HELD),
            f"Criterion: within {1e3 * FORCE_HELD:.0f} mN after 0.1 s.",
            {"force_error_after_0.1s_N": m["force_error_max_after_0.1s_N"]},
        ),
        Claim(
            "C-3",
            "Sec. IV.C",
            "The trajectory exhibits the response of a third-order system.",
            f"joint errors deviate from the designed third-order response by "
            f"{100 * deviation:.2f} % (RMS, no torque limit)",
            _verdict(deviation < SHAPE_TOLERANCE),
            f"Criterion: below {100 * SHAPE_TOLERANCE:.0f} %; with the 150 N m limit the first "
            "30 ms saturate and the response is not linear.",
            {"third_order_deviation": deviation},
        ),
        Claim(
            "C-4",
            "Sec. IV.C",
            "The interaction forces show a first-order response (gain 300 1/s).",
            f"force error shrinks by {ratio:.4f} per 1 ms sample (zero initial torques, no "
            f"torque limit); a first-order loop through a zero-order hold gives 1 - k_F h = "
            f"{expected:.4f}",
            _verdict(abs(ratio / expected - 1.0) < RATE_TOLERANCE),
            f"Criterion: within {100 * RATE_TOLERANCE:.0f} % of 1 - k_F h. The sampled loop "
            f"decays at -ln({expected:.1f})/h = {-np.log(expected) / period:.0f} 1/s, faster "
            f"than the continuous design's {gain:.0f} 1/s (exp(-0.3) = {np.exp(-gain * period):.4f} "  # type: ignore[operator]
            "per ms).",
            {"force_step_ratio": ratio, "expected_ratio": expected},
        ),
    ]


def _mass_list(rows: list[dict]) -> str:
    return ", ".join(f"{r['plant_mass_kg']:g} kg: {r['force_error_max_first_0.1s_N']:.0f} N" for r in rows)


def _mass_claims(rep: Reproduction) -> list[Claim]:
    rows = {path: rep.mass_rows(path) for path in ("line", "circle")}
    worst = {p: max(r["tracking_max_after_0.5s_m"] for r in rows[p]) for p in rows}
    ten = {
        p: max(r["tracking_max_after_0.5s_m"] for r in rows[p] if abs(r["mass_error_percent"]) <= 10.0 + 1e-9)
        for p in rows
    }
    double = next(r for r in rows["circle"] if r["plant_mass_kg"] == 20.0)
    heavier = [r for r in rows["circle"] if r["plant_mass_kg"] > 10.0]
    lighter = [r for r in rows["circle"] if r["plant_mass_kg"] < 10.0]
    early = [r["force_error_max_first_0.1s_N"] for r in heavier]
    grows_heavier = all(b > a for a, b in zip(early, early[1:]))
    light_early = [r["force_error_max_first_0.1s_N"] for r in lighter]
    # lighter rows in increasing mass: a transient growing with the perturbation falls
    grows_lighter = all(b < a for a, b in zip(light_early, light_early[1:]))
    light_masses = ", ".join(f"{r['plant_mass_kg']:g}" for r in lighter)
    unlimited = max(r["unlimited_force_error_max_N"] for p in rows for r in rows[p])
    scenario = rep.runs["line"].scenario
    k0, _, k2 = scenario.outer_loop.position_gains
    gravity = scenario.mechanism.gravity
    # Quasi-static offset: the estimate of the acceleration is off by (m/m_nom - 1) g in
    # Cartesian terms, and the loop settles where k0 e = k2 x (that error).
    predicted = [
        k2 / k0 * gravity * abs(r["plant_mass_kg"] / scenario.nominal_mass - 1.0) for r in rows["line"]
    ]
    ratios = [r["tracking_rms_after_0.5s_m"] / p for r, p in zip(rows["line"], predicted)]
    failed = [
        f"{r['path']} at {r['plant_mass_kg']:g} kg failed ({r['failure_criterion']} at "
        f"{r['failure_time_s']:.2f} s)"
        for p in rows
        for r in rows[p]
        if r["status"] == "failed"
    ]
    return [
        Claim(
            "M-1",
            "Sec. IV.C",
            "With the actual mass 10 % to 200 % different from the nominal, trajectory "
            "tracking errors are insensitive to the load perturbation.",
            f"max |p - p_d| after 0.5 s: {1e3 * ten['line']:.1f} / {1e3 * ten['circle']:.1f} mm "
            f"(line / circle) at +/-10 %, up to {1e3 * worst['line']:.0f} / "
            f"{1e3 * worst['circle']:.0f} mm over {PAPER_MASSES[0]:g}-{PAPER_MASSES[-1]:g} kg"
            + "".join(f"; {text}" for text in failed),
            _verdict(max(worst.values()) < INSENSITIVE),
            "The error grows linearly with the mass error: the controller's estimate of the "
            "acceleration, A_nominal tau + B, is off by (m/m_nominal - 1) A_plant tau, about "
            "(m/m_nominal - 1) g in Cartesian terms, and the position loop has no integral "
            "action, so it settles at an offset of about (k2/k0) g |m/m_nominal - 1| "
            f"({1e3 * k2 / k0 * gravity:.0f} mm per 100 %). On the line the RMS error after "
            f"0.5 s is {min(ratios):.2f}-{max(ratios):.2f} times this prediction for every "
            "mass. At +200 % on the circle the torque limit is reached repeatedly and "
            "tracking is lost: the run stops when its error passes the divergence limit "
            "(0.1 m after 0.5 s, closedchain.simulation.limits).",
            {
                "worst_tracking_m": worst,
                "ten_percent_tracking_m": ten,
                "failed": failed,
                "line_predicted_offset_m": predicted,
                "line_rms_over_predicted": ratios,
            },
        ),
        Claim(
            "M-2",
            "Sec. IV.C, Fig. 16",
            "With 100 % mass error the difference between commanded and actual circle is insignificant.",
            f"max |p - p_d| after 0.5 s = {1e3 * double['tracking_max_after_0.5s_m']:.1f} mm (radius 250 mm)",
            _verdict(double["tracking_max_after_0.5s_m"] < INSENSITIVE),
            "About 9 % of the radius: visible in a figure of the circle.",
            {"tracking_m": double["tracking_max_after_0.5s_m"]},
        ),
        Claim(
            "M-3",
            "Sec. IV.C, Fig. 17",
            "The interaction force during the first tenth of a second becomes large as the "
            "load perturbation increases.",
            f"circle, max |F_I - F_I,d| for t < 0.1 s: "
            f"{_mass_list(rows['circle'])}; "
            f"without torque limit at most {unlimited:.2f} N for any mass",
            _verdict(grows_heavier and grows_lighter),
            "Does not hold as stated: heavier loads give larger transients, but lighter loads "
            f"give smaller ones ({', '.join(f'{v:.0f}' for v in light_early)} N for "
            f"{light_masses} kg), so the transient "
            "tracks the load mass, not the size of the perturbation. Nor is the mass error its "
            "cause: the force channel is exactly linearized whatever the mass (F_I = D tau is "
            "purely kinematic); the transient comes from the torque saturation, and vanishes "
            "without the limit.",
            {
                "early_force_heavier_N": early,
                "grows_with_heavier": grows_heavier,
                "early_force_lighter_N": light_early,
                "grows_with_lighter_error": grows_lighter,
                "unlimited_force_error_max_N": unlimited,
            },
        ),
    ]
