"""One actuator lost (issue 11, section 4): the paper's circle with joint 3 (``right.1``)
lost at 0.8 s.

The runs are the shipped ``paper_circle_actuator_loss.toml`` cut at 1.2 s (0.4 s after the
failure: the settling window of 0.3 s and 0.1 s beyond it; the stuck mode at 0.9 s; the
full 2 s runs are in the README). Claims, each with its own reference:

* after the switch the motion error (the outputs: the left arm's joints) is the *designed*
  error dynamics' response to the error state at the switch (the dead joint's torque jump
  enters as a jump of y''): measured peak 0.49 mrad against 0.53 mrad designed, 38 urad
  against 41 urad after 0.3 s (zero mode). The bound is the design plus 10 % plus 1 urad:
  the sampled loop without any failure, from the same state at 0.8 s, stays within 0.2
  urad of the designed response (measured), so 1 urad is five times that residual;
* the kept internal coordinate tracks its set-point after the window (first-order loop of
  k_F = 300 1/s: 0.7 per sample, so a 44 N jump is below 1 mN after 30 samples);
* without the switch the same failure leaves tens of millimetres (measured 37 mm) and over
  100 N: more than 100 times the switched run's bound;
* the dead joint's torque state is exactly zero / exactly its value at the failure time;
* the reduced decoupling matrix has full rank along the rest of the path and the chosen
  subset is the best conditioned of all (enumerated here with numpy's own cond, not the
  module's);
* the reduced Phi and drift (rows and a column of the controller's) equal an independent
  :func:`io_linearize` of the system with the dead joint's input removed.
"""

from __future__ import annotations

import dataclasses
import itertools
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from closedchain.analysis.actuator_loss import SETTLE_S, failure_selection
from closedchain.analysis.config import load_scenario, parse_scenario, scenario_document
from closedchain.analysis.scenario import run_scenario
from closedchain.control import TrajectoryForceController, io_linearize
from closedchain.control.actuator_loss import ActuatorFailure, FailoverController, select_internal
from closedchain.errors import ParameterError
from closedchain.interfaces.cli import main
from closedchain.model.statics import assemble
from closedchain.simulation import ReducedPlant, simulate
from closedchain.simulation.failing_plant import FailingPlant

SCENARIOS = resources.files("closedchain") / "scenarios"
TEXT = (SCENARIOS / "paper_circle_actuator_loss.toml").read_text()
DURATION = 1.2  # s: the failure at 0.8 s, the window of SETTLE_S, 0.1 s beyond
DEAD = 2  # right.1: theta3 in the paper's order


def _scenario(duration: float = DURATION, **failure) -> object:
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    return dataclasses.replace(
        scenario,
        duration=duration,
        actuator_failure=dataclasses.replace(scenario.actuator_failure, **failure),
    )


@pytest.fixture(scope="module")
def runs():
    """The three runs: switched (zero; stuck, to 0.9 s: it has no jump to settle from) and
    not switched (zero)."""
    return {
        name: run_scenario(_scenario(**changes))
        for name, changes in (
            ("zero", {}),
            ("stuck", {"mode": "stuck", "duration": 0.9}),
            ("no_switch", {"switch": False}),
        )
    }


def _designed_error(run) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t - t_f, |e(t)| designed, |e(t)| measured) of the motion outputs (the left arm's
    joints, rad) from the switch sample on: the designed third-order error dynamics (the
    outer loop's gains) started from the error state there, y, y', y'' from the normal
    coordinates z = T(x), the desired outputs from the controller's reference."""
    scenario, result = run.scenario, run.result
    controller = scenario.controller()
    k = int(np.argmax(result.time >= scenario.actuator_failure.time - 1e-9))
    x = np.concatenate([result.theta[k], result.theta_dot[k], result.torque[k]])
    y = controller.linearization.normal_coordinates(x)[controller.linearization.layout.third]
    reference = controller.reference.sample(result.time[k]).third  # (4, 2)
    state = reference[0:3].T - y  # (2, 3): e, e', e''
    state[:, 0] = np.angle(np.exp(1j * state[:, 0]))
    gains = controller.gains
    closed = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-gains.k0[0], -gains.k1[0], -gains.k2[0]]])
    step = expm(closed * scenario.control_period)
    designed, measured = [], []
    for j in range(k, len(result.time)):
        designed.append(np.linalg.norm(state[:, 0]))
        state = state @ step.T
        desired = controller.reference.sample(result.time[j]).third[0]
        measured.append(np.linalg.norm(np.angle(np.exp(1j * (desired - result.theta[j, 0:2])))))
    return result.time[k:] - result.time[k], np.array(designed), np.array(measured)


@pytest.mark.parametrize("name", ["zero", "stuck"])
def test_switched_run_tracks_its_designed_error_dynamics(runs, name):
    run = runs[name]
    result = run.result
    times, predicted, measured = _designed_error(run)
    later = times >= SETTLE_S - 1e-12
    if later.any():
        assert np.max(measured[later]) <= 1.1 * np.max(predicted[later]) + 1e-6
    assert np.max(measured) <= 1.1 * np.max(predicted) + 1e-6
    if name == "zero":  # the transient is the torque jump's response, not a coincidence
        assert np.max(measured) >= 0.7 * np.max(predicted)
        assert np.max(predicted) > 10 * predicted[0]
    assert result.success, result.message
    lost = run.metrics["actuator_failure"]
    assert lost["kept_internal"] == ["FIx"] and lost["dropped_internal"] == ["FIy"]
    # the kept coordinate tracks its set-point; the dropped one is no longer counted
    after = result.time >= min(0.8 + SETTLE_S, result.time[-1]) - 1e-12
    assert np.max(np.abs(result.internal[after, 0] - result.internal_desired[after, 0])) < 1e-2
    assert not result.internal_controlled[after, 1].any()
    assert result.internal_controlled[result.time < 0.8 - 1e-9].all()


def test_without_the_switch_the_run_does_not_track(runs):
    switched, kept = runs["zero"].result, runs["no_switch"].result
    after = switched.time >= 0.8 + SETTLE_S - 1e-12
    bound = np.max(switched.position_error[after])
    assert np.max(kept.position_error[after]) > 100 * bound
    assert np.max(kept.position_error[after]) > 5e-3  # out of its tolerance
    assert kept.status == "out_of_tolerance"
    assert np.max(kept.force_error[after]) > 10.0  # N: the squeeze is lost
    assert runs["no_switch"].metrics["actuator_failure"]["switch"] is False


def test_the_dead_joint_torque_is_zero_or_stuck_in_the_plant(runs):
    for name in ("zero", "stuck", "no_switch"):
        result = runs[name].result
        at = result.time >= 0.8 - 1e-9
        k = int(np.argmax(at))
        torque = result.torque[:, DEAD]
        expected = (
            0.0 if name != "stuck" else torque[k - 1] + result.torque_rate[k - 1, DEAD] * 1e-3
        )  # the integration up to the failure, then held
        assert abs(torque[k - 1]) > 10.0  # it was working before
        if name == "stuck":
            assert torque[k] == pytest.approx(expected, abs=1e-12)
            assert np.all(torque[at] == torque[k])  # held exactly
        else:
            assert np.all(torque[at] == 0.0)  # exactly zero


def test_a_failure_inside_a_period_splits_it_and_a_written_torque_is_overridden():
    """Stuck at 2.5 ms with a 1 ms period: held at tau(2 ms) + u(2 ms) x 0.5 ms; a
    torque-commanding controller's write to the dead joint keeps the failed value."""
    scenario = load_scenario(SCENARIOS / "paper_circle.toml")
    controller = scenario.controller()
    failure = ActuatorFailure(0.0025, "right.1", "stuck", switch=False)
    plant = FailingPlant(ReducedPlant(scenario.mechanism), failure)
    result = simulate(
        plant,
        FailoverController(controller, failure),
        duration=0.005,
        initial_position=scenario.initial_position,
    )
    held = result.torque[2, DEAD] + result.torque_rate[2, DEAD] * 0.0005
    assert np.all(result.torque[3:, DEAD] == pytest.approx(held, abs=1e-12))
    assert result.torque[3, DEAD] != result.torque[2, DEAD]
    data = plant.reset(*[np.asarray(v) for v in (result.theta[0], result.pose[0])], result.torque[0])
    plant.step(data, np.zeros(4), 0.003)
    data.tau = np.full(4, 99.0)
    assert data.tau[DEAD] == data.held and data.tau[0] == 99.0


def _path_phi(scenario, step: int = 10) -> np.ndarray:
    """Phi at rest at every ``step``-th control sample of the desired path from the failure
    on (through assemble and the controller's Phi: not the selection's mapped function)."""
    controller = scenario.controller()
    times = np.arange(0.8, scenario.duration + 1e-9, step * scenario.control_period)
    phis = []
    for t in times:
        pose = scenario.trajectory.sample(t).pose_jet(2)[0]
        q, _ = assemble(controller.system.mechanism, pose, ())
        phis.append(controller.linearization.Phi(np.concatenate([q, np.zeros(8)])))
    return np.array(phis)


def test_the_chosen_subset_is_the_best_conditioned_and_full_rank():
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    selection = failure_selection(scenario)
    phis = _path_phi(scenario)
    worst = {}
    for subset in itertools.combinations((2, 3), 1):  # FIx, FIy rows
        rows = [0, 1, *subset]
        reduced = np.delete(phis[:, rows, :], DEAD, axis=2)
        assert np.all(np.linalg.matrix_rank(reduced) == 3)
        worst[subset] = np.max(np.linalg.cond(reduced))
    best = min(worst, key=worst.get)
    assert selection.rows == (0, 1, *best) and selection.columns == (0, 1, 3)
    assert selection.kept == ("FIx",) == tuple("FIx FIy".split()[i - 2] for i in best)
    # every 10th sample here, every sample there: the worst case can only be larger there
    conds = dict(selection.worst_cond)
    for subset, cond in worst.items():
        every = conds[tuple(("FIx", "FIy")[i - 2] for i in subset)]
        assert 0.95 * every <= cond <= every * (1 + 1e-9)
    assert selection.cond < 1e3


def test_the_box_keeps_the_best_two_of_its_three_internal_coordinates():
    """Any mechanism: the dual-arm box (six joints, three internal coordinates) without
    left.2 keeps two; at rest at its start and end poses, enumerated here independently."""
    scenario = load_scenario(SCENARIOS / "dual_arm_box.toml")
    controller = scenario.controller()
    mechanism = controller.system.mechanism
    phis = []
    for t in (0.0, 1.0, 2.0):
        q, _ = assemble(mechanism, scenario.trajectory.sample(t).pose_jet(3)[0], ())
        phis.append(controller.linearization.Phi(np.concatenate([q, np.zeros(12)])))
    phis = np.array(phis)
    selection = select_internal(controller, ActuatorFailure(0.5, "left.2"), phis)
    dead = mechanism.joint_index("left.2")
    worst = {
        subset: np.max(np.linalg.cond(np.delete(phis[:, [0, 1, 2, *subset], :], dead, axis=2)))
        for subset in itertools.combinations((3, 4, 5), 2)
    }
    best = min(worst, key=worst.get)
    assert selection.rows == (0, 1, 2, *best)
    assert len(selection.kept) == 2 and len(selection.dropped) == 1
    assert max(worst.values()) > 10 * min(worst.values())  # the choice matters here


def test_reduced_phi_and_drift_are_the_reduced_systems_own_linearization():
    """io_linearize of f, g without the dead column, h with the kept rows: the same Phi and
    drift as the rows and column the controller takes of its own (random state)."""
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    controller = scenario.controller()
    rows, columns = failure_selection(scenario).rows, failure_selection(scenario).columns
    system = controller.system
    x = ca.SX.sym("x", system.layout.size)
    f, g, h = system.dynamics(x)
    reduced = io_linearize(f, g[:, list(columns)], h[list(rows)], x)
    assert reduced.relative_degrees == (3, 3, 1)
    evaluate = ca.Function("reduced", [x], [reduced.Phi, reduced.drift])
    rng = np.random.default_rng(3)
    q, _ = assemble(system.mechanism, (0.6, 1.5), ())
    state = np.concatenate([q, rng.normal(0, 0.5, 4), rng.normal(0, 30, 4)])
    phi_r, drift_r = (np.asarray(v, dtype=float) for v in evaluate(state))
    phi, drift, _ = controller.linearization.evaluate(state)
    assert np.allclose(phi_r, phi[list(rows)][:, list(columns)], rtol=1e-12, atol=1e-12)
    assert np.allclose(drift_r.ravel(), drift[list(rows)], rtol=1e-10, atol=1e-9)


def test_no_regular_subset_is_refused_with_one_line():
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    base = scenario.controller()
    strict = TrajectoryForceController(
        base.model,
        base.trajectory,
        outer_loop=base.outer_loop,
        force_setpoint=base.force_setpoint,
        cond_limit=50.0,
    )
    with pytest.raises(
        ParameterError,
        match=r"no subset of 1 internal coordinates .*"
        r"best worst-case cond \d+.* > 50",
    ):
        select_internal(strict, scenario.actuator_failure, _path_phi(scenario, 50))


def test_the_scenario_round_trips_with_its_failure():
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    again = parse_scenario(scenario_document(scenario))
    assert again.actuator_failure == scenario.actuator_failure == ActuatorFailure(0.8, "right.1", "zero")


def _edit(old: str, new: str) -> str:
    assert old in TEXT, old
    return TEXT.replace(old, new)


BAD = [
    (
        "no such joint",
        _edit('joint = "right.1"', 'joint = "right.3"'),
        ["[actuator_failure] joint = 'right.3'", "left.1, left.2, right.1, right.2"],
    ),
    (
        "joint syntax",
        _edit('joint = "right.1"', 'joint = "3"'),
        ["[actuator_failure] joint = '3'", "'arm.k'"],
    ),
    (
        "time at the end",
        _edit("time = 0.8 ", "time = 2.0 "),
        ["[actuator_failure] time = 2 s", "0 <= time < duration 2 s"],
    ),
    (
        "negative time",
        _edit("time = 0.8 ", "time = -0.1 "),
        ["[actuator_failure] time = -0.1", "non-negative", "(s)"],
    ),
    (
        "mode",
        _edit('mode = "zero"', 'mode = "off"'),
        ["[actuator_failure] mode = 'off'", "'zero' or 'stuck'"],
    ),
    ("switch not a bool", _edit("switch = true", "switch = 1"), ["[actuator_failure] switch = 1", "boolean"]),
    (
        "keep names",
        _edit("switch = true", 'switch = true\nkeep = ["FIz"]'),
        ["[actuator_failure] keep = ['FIz']", "1 distinct internal coordinates of FIx, FIy"],
    ),
    ("missing joint", _edit('joint = "right.1"', ""), ["[actuator_failure] joint: missing"]),
]


@pytest.mark.parametrize("text, words", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_failure_gets_one_line_and_exit_2(tmp_path, capsys, text, words):
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["scenario.toml"]


def test_the_sweep_refuses_a_failure(tmp_path, capsys):
    text = (SCENARIOS / "sweep_line.toml").read_text() + TEXT[TEXT.index("[actuator_failure]") :]
    path = tmp_path / "sweep.toml"
    path.write_text(text.replace("time = 0.8 ", "time = 0.5 "))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--n", "2", "--out", str(out), "--scheduler", "none"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[actuator_failure]" in err and "sweep" in err, err
    assert not out.exists()


@pytest.mark.parametrize("engine", ["pinocchio", "mujoco"])
def test_the_engines_fail_the_same_torque_state(engine):
    """Through the same Plant protocol: the engines' torque state after the failure (stuck
    inside the second period) is held at the ramp's value there, the others integrate."""
    pytest.importorskip("pinocchio" if engine == "pinocchio" else "mujoco")
    scenario = load_scenario(SCENARIOS / "paper_circle.toml")
    failure = ActuatorFailure(0.0015, "right.1", "stuck")
    plant = FailingPlant(scenario.build(plant=engine)[0], failure)
    q, pose = assemble(plant.model, scenario.initial_position, ())
    tau0 = np.array([10.0, 20.0, -30.0, 40.0])
    data = plant.reset(np.asarray(q), np.asarray(pose), tau0)
    u = np.array([100.0, -100.0, 100.0, -100.0])
    for _ in range(3):
        plant.step(data, u, 1e-3)
    seen = plant.observe(data)
    np.testing.assert_allclose(seen.torque, tau0 + u * 3e-3 * np.array([1, 1, 0.5, 1]), rtol=0, atol=1e-12)
