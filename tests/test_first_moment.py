"""The first moment in the inertial law (issue 11, part 1; closedchain.control.inertial with
``first_moment=True``, closedchain.analysis.first_moment).

Checked against things independent of the estimator: the regressor against the model's
numeric Newton-Euler residual (numpy back-end) of objects with any (m, c, I_c), against
itself from another reference pi (linearity), and against the planar rigid body's
textbook regressor in (m, m c, I_o) (Atkeson, An & Hollerbach 1986); pi against the
parallel-axis theorem; the runs against the issue's bounds (2 %, 1 mm after 1 s, 2 x the
exact model's force error after 0.1 s), with a law that leaves the com wrong as the
control that the plant does carry the com offset.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config import dump_scenario, parse_scenario, scenario_document
from closedchain.analysis.first_moment import (
    STUDY_COMS,
    com_offset_case,
    first_moment_rows,
    law_scenario,
    render_table,
)
from closedchain.analysis.scenario import run_scenario
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.inertial import InertialRegression, barycentric, physical
from closedchain.errors import ConfigError, ParameterError
from closedchain.model.closure import pose_from_joints, pose_rates_from_joints
from closedchain.model.dynamics import object_residual
from closedchain.model.mechanism import RigidObject

BOX = "dual_arm_box"


def _textbook_pi(mass, com, inertia):
    """(m, m c_x, m c_y, I_c + m |c|^2): the parallel-axis theorem, written out here."""
    return np.array([mass, mass * com[0], mass * com[1], inertia + mass * (com[0] ** 2 + com[1] ** 2)])


@pytest.fixture(scope="module")
def regressions():
    """Consistent (q, q') of the box (60 ms of the paper's law on a model x1.5 off, which
    turns and accelerates it), and the first-moment regressions of two controllers: the
    wrong model's and the exact one's (two references pi_ref)."""
    case = com_offset_case(BOX, STUDY_COMS[BOX], 1.5, duration=0.06)
    result = run_scenario(case).result
    states = np.hstack([result.theta, result.theta_dot, result.torque])[::6]
    exact = law_scenario(case, "exact")
    built = [InertialRegression(s.controller().system, first_moment=True) for s in (case, exact)]
    return case, states, built


def test_regressor_times_pi_is_the_models_residual(regressions):
    """rho_0(x, a) + Y(x, a) pi = object_residual of an object of any (m, c, I_c) (numpy
    path), at the run's (q, q'), random torques and random pose accelerations; and Y is the
    same from either reference pi (the residual is affine in pi: checked, not assumed)."""
    case, states, (wrong, exact) = regressions
    n, rng = case.mechanism.joint_count, np.random.default_rng(11)
    for x in states:
        x = x.copy()
        x[2 * n :] = rng.normal(scale=20.0, size=n)  # any torques, N m
        a = rng.normal(scale=5.0, size=3)
        mass, com, inertia = rng.uniform(0.5, 5.0), rng.uniform(-0.1, 0.1, 2), rng.uniform(0.005, 0.1)
        plant = dataclasses.replace(case.mechanism, object=RigidObject(mass, inertia, tuple(com)))
        residual = np.asarray(object_residual(plant, x[:n], x[n : 2 * n], x[2 * n :], a), float)
        pi = _textbook_pi(mass, com, inertia)
        _, rho0, y = wrong.regression(x, a)
        _, rho0_exact, y_exact = exact.regression(x, a)
        scale = np.abs(rho0).max() + np.abs(y @ pi).max()  # ~10-100 N
        # a finite identity: rounding of sums of terms of size `scale` (1e-15 relative)
        assert np.abs(rho0 + y @ pi - residual).max() <= 1e-12 * scale
        assert np.abs(y - y_exact).max() <= 1e-12 * np.abs(y).max()
        assert np.abs(rho0 - rho0_exact).max() <= 1e-12 * scale


def test_regressor_is_the_planar_rigid_bodys(regressions):
    """Y in pi = (m, h, I_o), u = R h (world), a the frame origin's acceleration:
    force m (a + g e_y) - phi'' perp(u) - phi'^2 u, moment u x (a + g e_y) + I_o phi''
    (Atkeson, An & Hollerbach 1986, the Newton-Euler equations about the frame origin, in
    the plane), so dY/du and Y_h = dY/du R."""
    case, states, (wrong, _) = regressions
    mech, n, g = case.mechanism, case.mechanism.joint_count, case.mechanism.gravity
    rng = np.random.default_rng(5)
    for x in states:
        pose = np.asarray(pose_from_joints(mech, x[:n]), float)
        rate = np.asarray(pose_rates_from_joints(mech, x[:n], x[n : 2 * n], pose), float)
        a = rng.normal(scale=5.0, size=3)
        ax, ay, alpha, w2 = a[0], a[1] + g, a[2], rate[2] ** 2
        c, s = np.cos(pose[2]), np.sin(pose[2])
        by_u = np.array([[-w2, -alpha], [alpha, -w2], [ay, -ax]])
        expected = np.column_stack([[ax, ay, 0.0], by_u @ np.array([[c, -s], [s, c]]), [0.0, 0.0, alpha]])
        assert np.allclose(wrong.regression(x, a)[2], expected, rtol=0.0, atol=1e-12)  # rounding


def test_pi_is_the_parallel_axis_theorem():
    """barycentric reads pi off the model's M_o; physical is its inverse."""
    obj = RigidObject(3.0, 0.0141665, (0.04, -0.02))
    pi = barycentric(obj)
    assert np.allclose(pi, _textbook_pi(3.0, (0.04, -0.02), 0.0141665), rtol=1e-15, atol=0.0)
    mass, com, inertia = physical(pi)
    assert (mass, inertia) == pytest.approx((3.0, 0.0141665), rel=1e-14)
    assert com == pytest.approx((0.04, -0.02), rel=1e-14)


def test_linearization_at_pi_is_the_models(regressions):
    """The first-moment law's linearization at the exact pi equals the exact model's
    controller (its own graph, com a number): the substitution m, h / m, I_o - |h|^2 / m
    is the plant's object."""
    case, states, (wrong, _) = regressions
    exact = law_scenario(case, "exact").controller()
    pi = barycentric(case.mechanism.object)
    for x in states:
        phi, drift, _ = wrong.linearize(x, pi)
        phi_exact, drift_exact, _ = (
            np.atleast_2d(v) if k == 0 else np.atleast_1d(v)
            for k, v in enumerate(exact.linearization.evaluate(x)[:3])
        )
        # the same model through two graphs (rational vs numeric com): rounding only
        assert np.allclose(phi, phi_exact, rtol=1e-9, atol=1e-9 * np.abs(phi_exact).max())
        assert np.allclose(drift, drift_exact, rtol=1e-9, atol=1e-9 * np.abs(drift_exact).max())


# ------------------------------------------------------------------ closed-loop runs
@pytest.fixture(scope="module")
def box_runs():
    """The box with its com at (0.04, 0.02) m, the controller's m, c and I_c all x1.5 and
    all x0.5 (1.1 s): the first-moment law, and the exact model (one run: the plant is the
    same in both cases); the (m, I_c) law on x1.5 for 0.3 s (the force target's control)."""
    runs = {}
    for factor in (1.5, 0.5):
        case = com_offset_case(BOX, STUDY_COMS[BOX], factor, duration=1.1)
        runs[BOX, factor, "first_moment"] = run_scenario(law_scenario(case, "first_moment"))
    runs[BOX, 0.5, "exact"] = runs[BOX, 1.5, "exact"] = run_scenario(law_scenario(case, "exact"))
    short = dataclasses.replace(com_offset_case(BOX, STUDY_COMS[BOX], 1.5), duration=0.3)
    return runs, run_scenario(law_scenario(short, "mass_inertia"))


@pytest.mark.parametrize("factor", [1.5, 0.5])
def test_estimates_converge(box_runs, factor):
    """The start transient, the translation and the turn excite all four columns: m, c and
    I_c in use within the issue's 2 % by the end (|c_hat - c| within 2 % of |c|), and the
    raw pi as well (the trapezoid rule's O(h^2) bias is far below)."""
    run = box_runs[0][BOX, factor, "first_moment"]
    obj, memory = run.scenario.mechanism.object, run.result.controller_memory[-1]
    assert memory.mass == pytest.approx(obj.mass, rel=0.02)
    assert memory.inertia == pytest.approx(obj.inertia, rel=0.02)
    assert np.hypot(*np.subtract(memory.com, obj.com)) <= 0.02 * np.hypot(*obj.com)
    assert np.allclose(memory.parameters, _textbook_pi(obj.mass, obj.com, obj.inertia), rtol=0.02)


@pytest.mark.parametrize("factor", [1.5, 0.5])
def test_issue_targets_with_the_first_moment(box_runs, factor):
    """Tracking after 1 s within 1 mm (no torque at its 60 N m limit: the limit permits it)
    and the internal-force error after 0.1 s within 2 x the exact model's."""
    result = box_runs[0][BOX, factor, "first_moment"].result
    exact = box_runs[0][BOX, factor, "exact"].result
    assert str(result.status) == "success"
    assert not any(m.saturated for m in result.controller_memory)
    assert result.position_error[result.time >= 1.0 - 1e-12].max() <= 1e-3
    after = result.time >= 0.1 - 1e-12
    assert result.force_error[after].max() <= 2.0 * exact.force_error[after].max()


def test_a_wrong_com_is_seen_without_the_first_moment(box_runs):
    """The control: (m, I_c) adapted with the com left wrong misses the force target (the
    plant does carry its own com) already over 0.1-0.3 s (a lower bound of its max after
    0.1 s); the table's rows of the full runs."""
    runs, control = box_runs
    exact = runs[BOX, 1.5, "exact"].result
    reference = exact.force_error[exact.time >= 0.1 - 1e-12].max()
    assert control.result.controller_memory[-1].com is None  # com not estimated
    assert control.result.force_error[control.result.time >= 0.1 - 1e-12].max() > 2.0 * reference
    rows = first_moment_rows(runs)
    assert {(r["factor"], r["law"]): r["force_ratio"] for r in rows}[1.5, "exact"] == 1.0
    assert all(r["force_ratio"] <= 2.0 for r in rows)
    assert "| `dual_arm_box` | x1.5 | + first moment |" in render_table(rows)


# ------------------------------------------------------------------ the file's keys
def _document(name: str, controller=None, adaptation=None) -> dict:
    import tomllib

    document = tomllib.loads((resources.files("closedchain") / "scenarios" / f"{name}.toml").read_text())
    document.setdefault("controller", {}).update(controller or {})
    if adaptation is not None:
        document["adaptation"] = adaptation
    return document


@pytest.mark.parametrize(
    "name, controller, adaptation, expected",
    [
        (
            "paper_line",
            None,
            {"parameters": ["mass", "first_moment", "inertia"]},
            "[adaptation] parameters = ['mass', 'first_moment', 'inertia']: the object is a point mass",
        ),
        (
            "dual_arm_box",
            None,
            {"parameters": ["mass", "first_moment"]},
            "expected 'inertia' with 'first_moment'",
        ),
        (
            "dual_arm_box",
            {"nominal_com": [0.04, 0.0]},
            {"parameters": ["first_moment", "inertia"], "com_radius": 0.01},
            "com_radius = 0.01",
        ),
        ("dual_arm_box", None, {"parameters": ["inertia"], "com_radius": -1.0}, "com_radius"),
        ("paper_line", {"nominal_com": [0.01, 0.0]}, None, "[controller] nominal_com = [0.01, 0.0]"),
        ("dual_arm_box", {"nominal_com": [0.01]}, None, "nominal_com"),
    ],
)
def test_bad_first_moment_keys_are_one_line(name, controller, adaptation, expected):
    with pytest.raises(ConfigError) as caught:
        parse_scenario(_document(name, controller, adaptation), source="x.toml")
    message = str(caught.value)
    assert "\n" not in message and message.startswith("x.toml: ") and expected in message


def test_first_moment_keys_round_trip():
    adaptation = MassAdaptation(parameters=("mass", "first_moment", "inertia"), com_radius=0.1)
    scenario = dataclasses.replace(com_offset_case(BOX, (0.03, -0.01), 0.5), adaptation=adaptation)
    again = parse_scenario(scenario_document(scenario), source="again")
    assert again == scenario
    assert again.controller_model().object.com == pytest.approx((0.015, -0.005))
    assert "nominal_com = [" in dump_scenario(scenario)
    with pytest.raises(ParameterError, match="com_radius = 0.0"):
        MassAdaptation(parameters=("first_moment", "inertia"), com_radius=0.0)


def test_estimates_converge_on_an_independent_engine():
    """Against Pinocchio's rigid-body dynamics (the object's com in its pin.Inertia, the
    closure by its constraint solver), not the model's: m, c and I_c within 2 % after 0.3 s
    of the x1.5 case (about 1e-4 when measured over 1.2 s: the engine's closure tolerance)."""
    pytest.importorskip("pinocchio")
    case = com_offset_case(BOX, STUDY_COMS[BOX], 1.5, duration=0.3)
    run = run_scenario(law_scenario(case, "first_moment"), plant="pinocchio")
    obj, memory = case.mechanism.object, run.result.controller_memory[-1]
    assert memory.mass == pytest.approx(obj.mass, rel=0.02)
    assert memory.inertia == pytest.approx(obj.inertia, rel=0.02)
    assert np.hypot(*np.subtract(memory.com, obj.com)) <= 0.02 * np.hypot(*obj.com)
