"""The 3-D baselines (closedchain.control.baselines3d) and ``closedchain compare FILE3D``.

On the UR5 box circle (two UR5s, 12 joints, 6 internal wrench coordinates), shortened to
0.1 s, with the exact model (the plant's mechanism is the controllers') and no
saturation:

* minimum_norm's centre-of-mass error follows its designed error system ``e'' + Kd e' +
  Kp e = 0`` from the file's 1 cm start offset: the sampled loop's deviation from the
  analytic solution is first order in the control period (halving the period halves it);
* algebraic_force's error follows the same designed error system, and it imposes the
  internal wrench: at each commanded torque the model's wrench is the set-point (to
  rounding), and the recorded wrench (at the torque held from the sample before) misses it
  by the zero-order hold only, first order in the period; it reports and checks cond(Phi);
* the QP meets its motion equality ``y'' = a_cmd`` at the samples (y'' from the model's
  constrained dynamics and finite differences of the chart: not from the channel map the
  QP uses), its torque bounds at every sample (also where they bind), and its internal
  wrench stays within the QP's optimality bound ``|t - t_d| <= |tau_a| / sqrt(w_t)`` of
  the set-point;
* the compare command writes its files (exit 0) and refuses bad input in one line (exit
  2, nothing written).
"""

from __future__ import annotations

import csv
import dataclasses
from importlib import resources

import casadi as ca
import numpy as np
import pytest

from closedchain.analysis.comparison.study3d import COLUMNS, CONTROLLERS_3D, build_controller_3d
from closedchain.analysis.config3d import load_scenario_3d
from closedchain.control.baselines._common import DEFAULT_PD_POLES
from closedchain.errors import SingularConfigurationError
from closedchain.interfaces.cli import main
from closedchain.model.dynamics3d import dynamics_function
from closedchain.model.internal3d import internal_matrix_3d
from closedchain.simulation.plant3d import ReducedPlant3D, simulate_3d
from closedchain.simulation.torque_hold import TorqueHoldPlant

FOLDER = resources.files("closedchain") / "scenarios"
UR5 = (FOLDER / "ur5_box_circle.toml").read_text()
DURATION = 0.1  # s: e(t) is at e^(-1) = 37 % of its start offset by then


@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    path = tmp_path_factory.mktemp("ur5") / "ur5_box_circle.toml"
    path.write_text(UR5, encoding="utf-8")
    scenario = dataclasses.replace(load_scenario_3d(path), duration=DURATION)
    plant = TorqueHoldPlant(ReducedPlant3D(scenario.mechanism, torque_limit=tuple(scenario.torque_limits())))
    return scenario, plant


def _run(scenario, plant, controller, period):
    start = scenario.start()
    return simulate_3d(
        plant,
        controller,
        q0=start.q,
        tau0=start.tau,
        duration=DURATION,
        control_period=period,
        limits=scenario.limits,
    )


def test_minimum_norm_follows_its_designed_error_system(ur5):
    scenario, plant = ur5
    p1, p2 = DEFAULT_PD_POLES
    deviation = {}
    for period in (1e-3, 0.5e-3):
        run = dataclasses.replace(scenario, control_period=period)
        result = _run(run, plant, build_controller_3d("minimum_norm", run), period)
        assert result.completed, result.message
        error = result.com_desired - result.com
        assert np.linalg.norm(error[0]) == pytest.approx(0.01, rel=1e-9)  # the file's offset
        # e(0) = e0, e'(0) = 0 (the path and the chain start at rest):
        shape = (p2 * np.exp(p1 * result.time) - p1 * np.exp(p2 * result.time)) / (p2 - p1)
        designed = np.outer(shape, error[0])
        chart = result.chart_desired - result.chart  # designed: 0
        deviation[period] = (np.abs(error - designed).max(), np.abs(chart).max())
    (com_1, chart_1), (com_half, chart_half) = deviation[1e-3], deviation[0.5e-3]
    # The torque held over a period lags the continuous law: a deviation first order in T,
    # small against the offset (|p2| T = 0.087 at 1 ms: a few per cent of e0 at most).
    assert com_1 < 0.02 * 0.01
    # First order: halving T halves it, up to the O(T^2) remainder (|p2| T / 2 ~ 4 %):
    assert com_1 / com_half == pytest.approx(2.0, rel=0.1)
    assert chart_1 / chart_half == pytest.approx(2.0, rel=0.1)


def test_algebraic_force_follows_its_error_system_and_imposes_the_wrench(ur5):
    scenario, plant = ur5
    p1, p2 = DEFAULT_PD_POLES
    force_d = np.asarray(scenario.internal_setpoint)
    deviation, held = {}, {}
    for period in (1e-3, 0.5e-3):
        run = dataclasses.replace(scenario, control_period=period)
        controller = build_controller_3d("algebraic_force", run)
        result = _run(run, plant, controller, period)
        assert result.completed, result.message
        error = result.com_desired - result.com
        shape = (p2 * np.exp(p1 * result.time) - p1 * np.exp(p2 * result.time)) / (p2 - p1)
        deviation[period] = (
            np.abs(error - np.outer(shape, error[0])).max(),
            np.abs(result.chart_desired - result.chart).max(),
        )
        # Sample k's wrench is at the torque commanded at sample k - 1 (the ZOH), which set
        # t = t_d at that sample's state: |t_k - t_d| = |t(x_k, tau) - t(x_k-1, tau)|, first
        # order in T. Sample 0 is at the file's start torque (not this law's).
        held[period] = result.force_error[1:].max()
        if period == 1e-3:
            for k, _, y_ddot, a_cmd, internal in _check_samples(
                run, controller, result, range(len(result.time))
            ):
                # The model's own constrained dynamics (not the channel map the law
                # solves) at the commanded torque: y'' = a_cmd as for the QP (same finite
                # differences, 1e-6), t = t_d to the rounding of the KKT solve and of
                # Phi's solve (cond(Phi) |t| eps ~ 1e3 * 20 N * 2e-16, far below 1e-6 N).
                np.testing.assert_allclose(y_ddot, a_cmd, rtol=0, atol=1e-6, err_msg=f"{k}")
                np.testing.assert_allclose(internal, force_d, rtol=0, atol=1e-6, err_msg=f"sample {k}")
    # cond(Phi) is what it reports and checks: a limit between cond(A) and cond(Phi) at the
    # start (cond(A) <= cond(Phi), A's rows being Phi's) stops it in one line.
    x0 = np.concatenate([result.theta[0], result.theta_dot[0], result.torque[0]])
    values = controller.channel_map.values(x0)
    cond_a, cond_phi = (np.linalg.cond(m) for m in (values.A, np.vstack([values.A, values.D])))
    assert result.condition_number[0] == pytest.approx(cond_phi, rel=1e-9) and cond_a < cond_phi
    strict = dataclasses.replace(controller, cond_limit=float(np.sqrt(cond_a * cond_phi)))
    with pytest.raises(SingularConfigurationError, match=r"cond\(Phi\)") as raised:
        strict.evaluate(0.0, x0)
    assert "\n" not in str(raised.value)
    (com_1, chart_1), (com_half, chart_half) = deviation[1e-3], deviation[0.5e-3]
    # As for minimum_norm (same error law, same hold): a few per cent of e0, first order.
    assert com_1 < 0.02 * 0.01
    assert com_1 / com_half == pytest.approx(2.0, rel=0.1)
    assert chart_1 / chart_half == pytest.approx(2.0, rel=0.1)
    # The hold's wrench error is first order in T too (the O(T^2) remainder: a few per cent).
    assert held[1e-3] / held[0.5e-3] == pytest.approx(2.0, rel=0.1)


def _check_samples(scenario, controller, result, samples):
    """At each of ``samples``: the commanded torque, its y'' (the model's constrained
    dynamics + finite differences of the chart), the acceleration command rebuilt from the
    recorded outputs, and the model's internal wrench at the commanded torque."""
    system, mech, period = controller.system, scenario.mechanism, scenario.control_period
    joints = ca.SX.sym("q", mech.joint_count)
    chart = ca.Function("chart", [joints], [system.pose_outputs(joints)[1]])
    dynamics = dynamics_function(mech)  # constrained_dynamics_3d's, compiled once
    h = 1e-3  # s along q(s) = q + s q' + s^2 q''/2 (see the tolerance below)
    for k in samples:
        q, q_dot = result.theta[k], result.theta_dot[k]
        command = result.torque[k] + period * result.torque_rate[k]
        q_ddot, accel, *wrenches = (np.asarray(v).ravel() for v in dynamics(q, q_dot, command))
        path = [np.asarray(chart(q + s * q_dot + 0.5 * s * s * q_ddot)).ravel() for s in (-h, 0, h)]
        chart_rate = (path[2] - path[0]) / (2 * h)
        chart_accel = (path[2] - 2 * path[1] + path[0]) / h**2
        y = np.concatenate([result.com[k], path[1]])
        y_dot = np.concatenate([result.com_rate[k], chart_rate])
        y_ddot = np.concatenate([accel[:3], chart_accel])
        reference = controller.reference(result.time[k]).third
        a_cmd = reference[2] + controller.kd * (reference[1] - y_dot) + controller.kp * (reference[0] - y)
        internal = internal_matrix_3d(mech, result.rotation[k]) @ np.concatenate(wrenches)
        yield k, command, y_ddot, a_cmd, internal


def test_qp_meets_its_motion_equality_and_tracks_the_internal_wrench(ur5):
    scenario, plant = ur5
    controller = build_controller_3d("optimal_load", scenario)
    result = _run(scenario, plant, controller, scenario.control_period)
    assert result.success, result.message
    assert controller.stats.relaxed == 0
    limit = scenario.torque_limits()
    force_d = np.asarray(scenario.internal_setpoint)
    samples = range(len(result.time))
    for k, command, y_ddot, a_cmd, internal in _check_samples(scenario, controller, result, samples):
        assert np.all(np.abs(command) <= limit)  # not binding here: see below
        # Finite differences with h = 1e-3 s: truncation h^2 y''''/12 and rounding
        # eps |y| / h^2 (1e-10) are both far below 1e-6 (m/s^2, 1/s^2); |a_cmd| reaches
        # Kp 0.01 m = 8.7 m/s^2.
        np.testing.assert_allclose(y_ddot, a_cmd, rtol=0, atol=1e-6, err_msg=f"sample {k}")
        # The QP's optimality bound (baselines3d docstring): w_t |e|^2 + |tau|^2 <=
        # |tau_a|^2 with tau_a the algebraic distribution (feasible: within the limits).
        values = controller.channel_map.values(
            np.concatenate([result.theta[k], result.theta_dot[k], result.torque[k]])
        )
        tau_a = np.linalg.solve(
            np.vstack([values.A, values.D]), np.concatenate([a_cmd - values.B, force_d - values.offset])
        )
        assert np.all(np.abs(tau_a) <= limit)
        bound = np.sqrt((tau_a @ tau_a - command @ command) / controller.wrench_weight)
        assert np.linalg.norm(internal - force_d) <= bound + 1e-9, f"sample {k}"


def test_qp_keeps_its_torque_bounds_where_they_bind(ur5):
    """The shoulder and elbow joints limited to 30 N m in the QP (the path needs up to
    38 N m there with the default distribution): the bounds bind, and the motion
    equality still holds (the 6 free torques are redistributed)."""
    scenario, plant = ur5
    limit = scenario.torque_limits()
    limit[[1, 2, 7, 8]] = 30.0
    controller = dataclasses.replace(build_controller_3d("optimal_load", scenario), torque_limit=tuple(limit))
    result = _run(scenario, plant, controller, scenario.control_period)
    assert result.success, result.message
    assert controller.stats.relaxed == 0
    command = result.torque + scenario.control_period * result.torque_rate
    assert np.all(np.abs(command) <= limit + 1e-9)  # quadprog's bounds, to rounding
    binding = np.abs(command) >= limit - 1e-6
    # TorqueHoldPlant: the next sample's torque state is the command (the plant's own limits
    # are wider), up to the rounding of tau + ((command - tau) / T) T:
    np.testing.assert_allclose(result.torque[1:], command[:-1], rtol=0, atol=1e-9)
    assert binding.any()  # not vacuous
    for k, _, y_ddot, a_cmd, _ in _check_samples(
        scenario, controller, result, np.flatnonzero(binding.any(axis=1))
    ):
        np.testing.assert_allclose(y_ddot, a_cmd, rtol=0, atol=1e-6, err_msg=f"sample {k}")


# ---------------------------------------------------------------- the command
SHORT = UR5.replace("duration = 2.0\ncontrol_period = 0.001", "duration = 0.04\ncontrol_period = 0.002")


def test_compare_writes_its_files(tmp_path, capsys):
    path = tmp_path / "ur5_short.toml"
    path.write_text(SHORT, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["compare", str(path), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    assert "wrote" in capsys.readouterr().out
    for name in ("comparison.md", "comparison.csv", "errors.csv", "figures/errors.png"):
        assert (out / name).is_file(), name
    with (out / "comparison.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [r["controller"] for r in rows] == list(CONTROLLERS_3D)
    assert list(rows[0]) == list(COLUMNS)
    assert all(r["status"] in ("success", "out_of_tolerance") for r in rows)
    with (out / "errors.csv").open() as handle:
        errors = list(csv.DictReader(handle))
    assert len(errors) == 21  # 0.04 s at 2 ms
    assert float(errors[0]["paper.position_error_m"]) == pytest.approx(0.01, rel=1e-9)
    text = (out / "comparison.md").read_text()
    assert all(f"| {name} |" in text for name in CONTROLLERS_3D)
    assert "| algebraic_force |" in text  # the 3-D algebraic baseline
    assert "figures/errors.png" in text


@pytest.mark.parametrize(
    "case, words",
    [
        ("planar", "a planar scenario file"),
        ("quick", "--quick with a scenario file"),
        ("missing", "missing.toml"),
        ("bad_key", "colour"),
    ],
)
def test_compare_refuses_bad_input_in_one_line(tmp_path, capsys, case, words):
    path = tmp_path / "scenario.toml"
    extra = []
    if case == "planar":
        path.write_text((FOLDER / "paper_line.toml").read_text(), encoding="utf-8")
    elif case == "quick":
        path.write_text(SHORT, encoding="utf-8")
        extra = ["--quick"]
    elif case == "missing":
        path = tmp_path / "missing.toml"
    else:
        path.write_text(SHORT.replace("[object]\n", "[object]\ncolour = 'red'\n"), encoding="utf-8")
    out = tmp_path / "out"
    code = main(["compare", str(path), "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and words in err, err
    assert not out.exists()
