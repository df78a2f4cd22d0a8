"""The adaptive law on a rigid object's mass and inertia (issue 11, part 1;
closedchain.control.inertial).

Checked against things independent of the estimator: the regressor against the model's
own constrained dynamics (the Newton-Euler residual vanishes at the acceleration
chain_dynamics gives, for any (m, I)), against central differences of the residual and,
with the frame at the centre of mass, against the rigid body's textbook Newton-Euler
regressor; the least-squares step against its closed form e_k = P_k P_0^-1 e_0; the runs
against the issue's bounds (1 mm after 1 s, 2 x the exact model's force error, 2 %).
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config import dump_scenario, load_scenario, parse_scenario, scenario_document
from closedchain.analysis.scenario import run_scenario
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.inertial import InertialRegression, rls_step
from closedchain.control.outputs import ExtendedSystem
from closedchain.errors import ConfigError, ParameterError
from closedchain.model.dynamics import chain_dynamics, object_residual
from closedchain.model.fivebar import FiveBar

BOTH = MassAdaptation(parameters=("mass", "inertia"))


def _file(name: str):
    return load_scenario(resources.files("closedchain") / "scenarios" / f"{name}.toml")


def _with_object(scenario, **changes):
    obj = scenario.mechanism.object
    return dataclasses.replace(scenario.mechanism, object=dataclasses.replace(obj, **changes))


def _off(scenario, mass_factor: float, inertia_factor: float, duration: float):
    """The plant's mass and inertia times the factors; the controller keeps the file's."""
    obj = scenario.mechanism.object
    plant = _with_object(scenario, mass=obj.mass * mass_factor, inertia=obj.inertia * inertia_factor)
    return dataclasses.replace(
        scenario, mechanism=plant, nominal_mass=obj.mass, nominal_inertia=obj.inertia, duration=duration
    )


@pytest.fixture(scope="module")
def box_states():
    """Consistent states (theta, theta', tau) of the box: 60 samples of the paper's law's
    start transient (which turns and accelerates the box), and the file's scenario."""
    scenario = _file("dual_arm_box")
    result = run_scenario(dataclasses.replace(scenario, duration=0.06)).result
    states = np.hstack([result.theta, result.theta_dot, result.torque])
    return scenario, states[::6]


def _model_acceleration(mechanism, x, n):
    """The object's pose acceleration by the model's constrained dynamics (chain_dynamics)."""
    from closedchain.model.closure import pose_from_joints, pose_rates_from_joints

    q, q_dot, tau = x[:n], x[n : 2 * n], x[2 * n :]
    pose = np.asarray(pose_from_joints(mechanism, q), float)
    pose_dot = np.asarray(pose_rates_from_joints(mechanism, q, q_dot, pose), float)
    return np.asarray(chain_dynamics(mechanism, q, q_dot, pose, pose_dot, tau).pose_ddot, float)


@pytest.mark.parametrize("com", [(0.0, 0.0), (0.03, -0.01)])
def test_regressor_reproduces_the_models_dynamics(box_states, com):
    """rho_0(x, a) + Y(x, a) theta = 0 at the acceleration the model gives for theta, for
    masses and inertias off by factors 0.5..2 and a centre of mass off the frame; and Y
    equals central differences of the numeric residual (affine: exact up to rounding)."""
    scenario, states = box_states
    scenario = dataclasses.replace(scenario, mechanism=_with_object(scenario, com=com), adaptation=BOTH)
    regression = scenario.controller().inertial
    obj, n = scenario.mechanism.object, scenario.mechanism.joint_count
    for k, x in enumerate(states):
        theta = np.array([obj.mass * (0.5 + 0.25 * (k % 7)), obj.inertia * (2.0 - 0.25 * (k % 5))])
        plant = _with_object(scenario, mass=theta[0], inertia=theta[1])
        a = _model_acceleration(plant, x, n)
        _, rho0, y = regression.regression(x, a)
        forces = np.abs(rho0).max()
        # rounding of a 3x3 solve and a sum of terms of size |rho0| (~ 30 N): 1e-10 relative
        assert np.abs(rho0 + y @ theta).max() <= 1e-10 * forces
        q, q_dot, tau = x[:n], x[n : 2 * n], x[2 * n :]
        for j, name in enumerate(("mass", "inertia")):
            step = 1e-3 * theta[j]
            ends = [
                object_residual(_with_object(scenario, **{name: theta[j] + s}), q, q_dot, tau, a)
                for s in (step, -step)
            ]
            difference = (np.asarray(ends[0], float) - np.asarray(ends[1], float)) / (2 * step)
            # the residual is affine in theta: central differences carry rounding only
            # (1e-12 relative of |rho| / step), far below 1e-7 of the column
            assert np.allclose(difference.ravel(), y[:, j], rtol=1e-7, atol=1e-7 * forces / theta[j])


def test_regressor_is_the_rigid_bodys_newton_euler_at_its_centre(box_states):
    """Frame at the centre of mass: rho = (m (a_x, a_y + g), I phi'') - (grasp forces), so
    Y = [[a_x, 0], [a_y + g, 0], [0, phi'']] (Newton and Euler; Featherstone 2008, 2.13)."""
    scenario, states = box_states
    regression = dataclasses.replace(scenario, adaptation=BOTH).controller().inertial
    gravity = scenario.mechanism.gravity
    rng = np.random.default_rng(3)
    for x in states:
        a = rng.normal(scale=5.0, size=3)
        y = regression.regression(x, a)[2]
        expected = np.array([[a[0], 0.0], [a[1] + gravity, 0.0], [0.0, a[2]]])
        assert np.allclose(y, expected, rtol=0.0, atol=1e-12)  # exact terms: rounding only


def test_least_squares_error_is_its_closed_form():
    """On exact rows the error after k steps is P_k P_0^-1 e_0 (the module's identity),
    and a parameter with zero prior variance keeps its value."""
    rng = np.random.default_rng(7)
    truth, start = np.array([3.0, 0.014]), np.array([2.0, 0.028])
    p0 = np.diag([4.0, 1e-2])
    theta, cov = start, p0
    for _ in range(20):
        rows = rng.normal(size=(3, 2)) * [10.0, 0.5]
        theta, cov = rls_step(theta, cov, rows, rows @ truth)
    expected = cov @ np.linalg.solve(p0, start - truth)
    assert np.allclose(theta - truth, expected, rtol=1e-8, atol=1e-12)
    frozen, _ = rls_step(start, np.diag([4.0, 0.0]), rows, rows @ truth)
    assert frozen[1] == start[1]


# ------------------------------------------------------------------ closed-loop runs
@pytest.fixture(scope="module")
def off_runs():
    """Box (mass x1.5, inertia x0.5) and disc (x0.5, x1.5) for 1.2 s: adaptive and exact."""
    runs = {}
    for name, factors in (("dual_arm_box", (1.5, 0.5)), ("three_finger_disc", (0.5, 1.5))):
        scenario = _off(_file(name), *factors, duration=1.2)
        obj = scenario.mechanism.object
        exact = dataclasses.replace(scenario, nominal_mass=obj.mass, nominal_inertia=obj.inertia)
        runs[name] = (obj, run_scenario(dataclasses.replace(scenario, adaptation=BOTH)), run_scenario(exact))
    return runs


@pytest.mark.parametrize("name", ["dual_arm_box", "three_finger_disc"])
def test_estimates_converge_on_an_exciting_run(off_runs, name):
    """Start transient and rotation excite both columns: mass and inertia within the
    issue's 2 % by the end (the residual's O(h^2) bias is far below)."""
    obj, adaptive, _ = off_runs[name]
    memory = adaptive.result.controller_memory[-1]
    assert memory.mass == pytest.approx(obj.mass, rel=0.02)
    assert memory.inertia == pytest.approx(obj.inertia, rel=0.02)


@pytest.mark.parametrize("name", ["dual_arm_box", "three_finger_disc"])
def test_information_is_the_measured_excitation(off_runs, name):
    """The excitation the docstring names: with the frame at the centre of mass, P^-1 - P_0^-1
    is diagonal with sum (a_x^2 + (a_y + g)^2) for the mass and sum phi''^2 for the inertia,
    a = the plant's recorded pose rates differenced over each period (no period skipped:
    no torque reaches its limit in these runs)."""
    adaptive = off_runs[name][1]
    result = adaptive.result
    memory = result.controller_memory
    assert not any(m.saturated for m in memory)
    nominal = adaptive.scenario.controller_model().object  # the estimate's start
    start = np.array([nominal.mass, nominal.inertia])
    prior = np.diag(1.0 / (BOTH.prior_spread * start) ** 2)
    a = np.diff(result.pose_rate, axis=0) / result.control_period
    gravity = adaptive.scenario.mechanism.gravity
    expected = np.diag([np.sum(a[:, 0] ** 2 + (a[:, 1] + gravity) ** 2), np.sum(a[:, 2] ** 2)])
    information = np.linalg.inv(memory[-1].covariance) - prior
    # sums of ~1e3-1e5 positive terms and a 2x2 inverse: rounding far below 1e-8 relative
    assert np.allclose(information, expected, rtol=1e-8, atol=1e-8 * expected.max())


@pytest.mark.parametrize("name", ["dual_arm_box", "three_finger_disc"])
def test_no_offset_after_one_second(off_runs, name):
    """The issue's targets: max tracking error after 1 s <= 1 mm; internal-force error
    after 0.1 s no worse than twice the exact-model run's."""
    adaptive, exact = (run.result for run in off_runs[name][1:])
    late = adaptive.time >= 1.0 - 1e-12
    assert str(adaptive.status) == "success"
    assert adaptive.position_error[late].max() <= 1e-3
    after = adaptive.time >= 0.1 - 1e-12
    assert adaptive.force_error[after].max() <= 2.0 * exact.force_error[after].max()


def test_planar_table_and_figure(off_runs, tmp_path):
    """The study's table (ratio to the exact run, estimates relative to the plant's) and
    the estimates' figure, from the fixture's runs (the full study: ``python -m
    closedchain.interfaces.mass_remedies --planar``, README's table)."""
    from closedchain.analysis.mass_remedies import MassRemedies
    from closedchain.interfaces.mass_remedies import inertial_estimate_figure, render_planar

    runs, keys = {}, {}
    for name, (_, adaptive, exact) in off_runs.items():
        for law, run in (("inertial", adaptive), ("exact", exact)):
            runs[f"{name}_{law}"], keys[f"{name}_{law}"] = run, (name, "both", law)
    remedies = MassRemedies(runs, keys)
    rows = {(r["path"], r["law"]): r for r in remedies.rows()}
    box = rows["dual_arm_box", "inertial"]
    assert box["final_inertia_estimate_kg_m2"] == pytest.approx(box["plant_inertia_kg_m2"], rel=0.02)
    assert rows["dual_arm_box", "exact"]["final_inertia_estimate_kg_m2"] is None
    table = render_planar(remedies)
    assert "| dual_arm_box | both | inertial |" in table and "| 1 |" in table  # exact / exact
    inertial_estimate_figure(remedies, tmp_path / "inertial.png")
    assert (tmp_path / "inertial.png").stat().st_size > 1000


# ------------------------------------------------------------------ the file's keys
def _adaptation_error(name: str, table: dict) -> str:
    import tomllib

    document = tomllib.loads((resources.files("closedchain") / "scenarios" / f"{name}.toml").read_text())
    document["adaptation"] = table
    with pytest.raises(ConfigError) as caught:
        parse_scenario(document, source="x.toml")
    return str(caught.value)


@pytest.mark.parametrize(
    "name, table, expected",
    [
        ("paper_line", {"parameters": ["mass", "inertia"]}, "point mass"),
        ("dual_arm_box", {"parameters": ["mass", "mass"]}, "distinct"),
        ("dual_arm_box", {"parameters": ["volume"]}, "'mass', 'first_moment' or 'inertia'"),
        ("dual_arm_box", {"parameters": ["inertia"], "inertia_bounds": [1.0, 0.5]}, "min < max"),
        (
            "dual_arm_box",
            {"parameters": ["inertia"], "initial_inertia": 5.0, "inertia_bounds": [0.01, 0.1]},
            "within inertia_bounds",
        ),
    ],
)
def test_bad_adaptation_keys_are_one_line(name, table, expected):
    message = _adaptation_error(name, table)
    assert "\n" not in message and "[adaptation]" in message and expected in message


def test_inertial_regression_on_a_point_object_is_one_line():
    """The public regression on a point mass (no inertia): one ParameterError line naming
    the object, not a TypeError from inside dataclasses.replace."""
    with pytest.raises(ParameterError) as caught:
        InertialRegression(ExtendedSystem(FiveBar()))
    message = str(caught.value)
    assert "\n" not in message and "PointObject" in message and "RigidObject" in message


def test_adaptation_keys_round_trip():
    adaptation = MassAdaptation(
        parameters=("inertia",), initial_inertia=0.03, inertia_bounds=(0.01, 0.1), prior_spread=50.0
    )
    scenario = dataclasses.replace(_file("dual_arm_box"), adaptation=adaptation)
    again = parse_scenario(scenario_document(scenario), source="again")
    assert again.adaptation == adaptation
    assert "parameters = [" in dump_scenario(scenario)
    spread = dataclasses.replace(scenario, adaptation=MassAdaptation(prior_spread=20.0))
    assert parse_scenario(scenario_document(spread), source="again").adaptation.prior_spread == 20.0
    with pytest.raises(ParameterError, match="prior_spread"):
        MassAdaptation(prior_spread=0.0)
