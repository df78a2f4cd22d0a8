"""Frictional contacts and the online squeeze (issue 11, section 3).

The shipped run (dual_arm_box_friction.toml) is checked on the plant's own grasp wrenches:
every contact inside its cone and under its crush limit at every sample with the online
squeeze, out of its cone with the constant one. The QP's optimum is checked against a
brute-force scan of the one free squeeze written here from the box's Newton-Euler
equations (not the model's grasp matrix), and its rate against finite differences.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from closedchain.analysis.config import dump_scenario, load_scenario, parse_scenario
from closedchain.analysis.friction import check_friction_path, friction_report, infeasible_samples
from closedchain.analysis.scenario import run_scenario
from closedchain.control.friction import FrictionSetpoint
from closedchain.errors import ConfigError, ParameterError
from closedchain.interfaces.cli import main
from closedchain.model.contact import Contact, check_contacts, cone_rows, friction_margin, planar_tangents
from closedchain.model.internal import internal_basis

SHIPPED = resources.files("closedchain") / "scenarios" / "dual_arm_box_friction.toml"
TEXT = SHIPPED.read_text()


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SHIPPED)


def _mode(scenario, mode, **changes):
    return dataclasses.replace(
        scenario, friction=dataclasses.replace(scenario.friction, setpoint=mode, **changes)
    )


@pytest.fixture(scope="module")
def runs(scenario):
    """The shipped run, and the constant set-point's run up to 0.3 s (it slips at 0.13 s)."""
    return {
        "online": run_scenario(scenario),
        "constant": run_scenario(dataclasses.replace(_mode(scenario, "constant"), duration=0.3)),
    }


# ----------------------------------------------------------------------------- the cone
def test_the_planar_cone_rows_are_the_coulomb_cone_exactly():
    """C f <= c (two friction rows and the crush row) holds exactly when the angle between
    f and the normal is at most atan(mu) and n . f <= crush limit (margin 0), at random
    forces and normals; and friction_margin is the slack of the tighter friction row."""
    rng = np.random.default_rng(3)
    for _ in range(400):
        angle = rng.uniform(-np.pi, np.pi)
        normal = np.array([math.cos(angle), math.sin(angle)])
        mu, crush = rng.uniform(0.1, 1.5), rng.uniform(5.0, 50.0)
        force = rng.normal(0.0, 20.0, 2)
        rows, bounds = cone_rows(normal, planar_tangents(normal), mu, crush)
        inside = bool(np.all(np.array(rows) @ force <= np.array(bounds)))
        between = math.acos(np.clip(force @ normal / np.linalg.norm(force), -1.0, 1.0))
        assert inside == (between <= math.atan(mu) and force @ normal <= crush)
        slack = -(np.array(rows[:2]) @ force).max()
        assert friction_margin(force[None], normal[None], mu)[0] == pytest.approx(slack, abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"normal": (0.0, 0.0)}, ["contact of 'left' normal", "nonzero"]),
        ({"normal": (1.0,)}, ["normal", "2 numbers"]),
        ({"mu": 0.0}, ["contact of 'left' mu = 0.0", "positive"]),
        ({"crush_limit": -5.0}, ["crush_limit = -5.0", "positive", "N"]),
    ],
)
def test_bad_contacts_are_one_line(kwargs, words):
    arguments = {"grasp": "left", "normal": (2.0, 0.0), "mu": 0.5, "crush_limit": 40.0, **kwargs}
    with pytest.raises(ParameterError) as error:
        Contact(**arguments)
    message = str(error.value)
    assert "\n" not in message and all(w in message for w in words), message


def test_contacts_are_normalized_and_one_per_grasp(scenario):
    contact = Contact("left", (3.0, 4.0), 0.5, 10.0)
    assert contact.normal == pytest.approx((0.6, 0.8))
    mechanism = scenario.mechanism
    right = Contact("right", (-1.0, 0.0), 0.5, 10.0)
    assert [c.grasp for c in check_contacts(mechanism, (right, contact))] == ["left", "right"]
    for contacts, word in (
        ((contact,), "missing"),
        ((contact, contact, right), "twice"),
        ((contact, Contact("middle", (1, 0), 0.5, 1.0)), "no such grasp"),
    ):
        with pytest.raises(ParameterError, match=word):
            check_contacts(mechanism, contacts)


# --------------------------------------------------------------------- the QP itself
def _brute_force(scenario, t, squeezes):
    """Contact forces of the best squeeze on a grid, from the box's own Newton-Euler
    equations (com at the frame origin): F = m (a + g e_y), M = I alpha, two point
    contacts at r_L, r_R with no moment. The forces that give (F, M) form a line
    f_L = f0_L + s e, f_R = f0_R - s e (e the unit vector from left to right, s the
    squeeze); every s is checked against the cones and crush limits and the least
    |f_L|^2 + |f_R|^2 wins."""
    box, setpoint = scenario.mechanism, scenario.controller().force_setpoint
    jet = scenario.trajectory.sample(t).pose_jet(3)
    phi, (ax, ay, alpha) = jet[0][2], jet[2]
    force = box.object.mass * np.array([ax, ay + box.gravity])
    moment = box.object.inertia * alpha
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    r_l, r_r = (rot @ np.array(g.point) for g in box.grasps)
    # unknowns (fLx, fLy, fRx, fRy): force balance and moment balance about the origin
    matrix = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [-r_l[1], r_l[0], -r_r[1], r_r[0]]], dtype=float)
    particular = np.linalg.lstsq(matrix, np.array([*force, moment]), rcond=None)[0]
    e = (r_r - r_l) / np.linalg.norm(r_r - r_l)
    normals = [rot @ np.array(c.normal) for c in setpoint.contacts]
    forces = [particular[0:2] + squeezes[:, None] * e, particular[2:4] - squeezes[:, None] * e]
    ok = np.ones(len(squeezes), dtype=bool)
    for f, n, c in zip(forces, normals, setpoint.contacts):
        ok &= (friction_margin(f, np.broadcast_to(n, f.shape), c.mu) >= setpoint.margin) & (
            f @ n <= c.crush_limit
        )
    if not ok.any():
        return None
    cost = np.where(ok, sum(np.sum(f * f, axis=1) for f in forces), np.inf)
    k = int(np.argmin(cost))
    return np.array([forces[0][k], forces[1][k]])


@pytest.mark.parametrize("t", [0.0, 0.1, 0.25, 0.4, 0.55, 0.7])
def test_the_squeeze_is_the_least_one_a_brute_force_scan_finds(scenario, t):
    """Against 40 001 squeezes 1 mN apart: the QP's contact forces are the scan's best to
    the grid's resolution, and its moments are zero (point contacts)."""
    solution = scenario.controller().force_setpoint.solve(t)
    assert solution.feasible
    best = _brute_force(scenario, t, np.linspace(0.0, 40.0, 40_001))
    assert best is not None
    assert np.abs(solution.forces - best).max() < 2e-3
    wrench = (
        internal_basis(scenario.mechanism, "virtual_linkage", scenario.trajectory.sample(t).pose_jet(3)[0])
        @ solution.internal
    )
    assert solution.internal[1:] == pytest.approx([0.0, 0.0], abs=1e-9)  # the moments
    assert np.isfinite(wrench).all()


@pytest.fixture(scope="module")
def five_bar_squeeze():
    """The paper's circle (10 kg point, two pins, F_I = F1 - F2: two free coordinates)
    held by point contacts pushing along +x and -x, mu = 0.6, crush limit 500 N."""
    circle = load_scenario(resources.files("closedchain") / "scenarios" / "paper_circle.toml")
    model = circle.controller_model()
    contacts = (Contact("left", (1.0, 0.0), 0.6, 500.0), Contact("right", (-1.0, 0.0), 0.6, 500.0))
    return circle, FrictionSetpoint(model, circle.trajectory, contacts, "paper", 1.0)


@pytest.mark.parametrize("t", [0.0, 0.3, 0.9, 1.4])
def test_the_squeeze_satisfies_the_kkt_conditions_on_a_point_mass(five_bar_squeeze, t):
    """KKT conditions written here in the left force f_L alone (f_R = F - f_L, F = m (a +
    g e_y) by Newton): the forces balance, every constraint holds, and minus the cost's
    gradient 2 f_L - 2 f_R is a non-negative combination of the active constraints'
    gradients (scipy's nnls, residual ~ 0)."""
    from scipy.optimize import nnls

    circle, setpoint = five_bar_squeeze
    solution = setpoint.solve(t)
    assert solution.feasible
    jet = circle.trajectory.sample(t).pose_jet(2)
    mass = circle.controller_model().object.mass
    total = mass * (jet[2] + np.array([0.0, circle.mechanism.gravity]))
    f_left, f_right = solution.forces
    assert f_left + f_right == pytest.approx(total, abs=1e-9)
    rows, values = [], []
    for sign, force, contact in ((1.0, f_left, setpoint.contacts[0]), (-1.0, f_right, setpoint.contacts[1])):
        n = np.array(contact.normal)
        tau = np.array([-n[1], n[0]])
        for gradient, bound in (
            (tau - contact.mu * n, -setpoint.margin),
            (-tau - contact.mu * n, -setpoint.margin),
            (n, contact.crush_limit),
        ):
            rows.append(sign * gradient)  # d(constraint)/d f_L
            values.append(gradient @ force - bound)
    values = np.array(values)
    assert values.max() <= 1e-9
    active = np.abs(values) <= 1e-7
    cost_gradient = 2.0 * f_left - 2.0 * f_right
    if not active.any():
        assert cost_gradient == pytest.approx([0.0, 0.0], abs=1e-9)
        return
    weights, residual = nnls(np.array(rows)[active].T, -cost_gradient)
    assert residual <= 1e-7 * max(1.0, np.linalg.norm(cost_gradient))


@pytest.mark.parametrize("t", [0.05, 0.2, 0.33, 0.5])
def test_the_rate_is_the_derivative_along_the_path(scenario, t):
    """t_d' from the KKT sensitivity against a central difference of t_d (1e-5 s)."""
    setpoint = scenario.controller().force_setpoint
    step = 1e-5
    ahead, behind = (setpoint.solve(t + d, cached=False).internal for d in (step, -step))
    difference = (ahead - behind) / (2 * step)
    assert setpoint.solve(t).rate == pytest.approx(difference, rel=1e-4, abs=1e-4)


# ----------------------------------------------------------------------- the shipped run
def test_the_online_squeeze_keeps_every_contact_in_its_cone_on_the_plant(scenario, runs):
    """On the plant's wrenches, every sample: margin >= the required 0.5 N less what the
    force loop's error can take off it. The contact force error from an internal error e
    is F_k N e, and mu f_n - |f_t| moves by at most (1 + mu) |delta f|, so the tolerance is
    (1 + mu) |F_k N|_2 max|t - t_d| (the motion's own error, microns from an on-path
    start, is far below it). Under the crush limit, moments (point contacts) at the force
    error, no infeasible sample."""
    run = runs["online"]
    assert run.result.success, run.result.message
    spec = scenario.friction
    report = friction_report(
        run.result, scenario.mechanism, spec, setpoint=scenario.controller().force_setpoint
    )
    error = float(run.result.force_error.max())
    gain = max(
        np.linalg.norm(internal_basis(scenario.mechanism, "virtual_linkage", p)[0:2], 2)
        for p in run.result.pose[::20]
    )
    mu = max(c.mu for c in spec.contacts)
    tolerance = (1 + mu) * gain * error
    assert tolerance < 0.1  # the bound means something
    assert report.margin.min() >= spec.margin - tolerance
    assert report.margin.min() > 0.0
    assert report.crush_margin.min() > 0.0
    assert np.abs(report.moment).max() <= error
    assert report.infeasible == ()
    assert run.metrics["friction"]["min_friction_margin_N"] == pytest.approx(report.margin.min())


def test_the_force_loop_follows_the_squeeze_with_its_rate(scenario, runs):
    """The first-order force loop lags a ramp t_d by |t_d'| / k_F without the rate; fed
    t_d' (the KKT sensitivity, the forward difference at the degenerate start) only a
    second-order remainder (about h |t_d''| / (2 k_F), ~2 mN here) is left: below 2 % of
    the lag it would have (0.39 N at the start, where |t_d'| = 118 N/s)."""
    run = runs["online"]
    setpoint = scenario.controller().force_setpoint
    lag = max(np.abs(setpoint.solve(t).rate).max() for t in run.result.time) / scenario.outer_loop.force_gain
    assert lag > 0.3
    assert run.result.force_error.max() < 0.02 * lag


def test_the_constant_squeeze_leaves_the_cone(scenario, runs):
    """The paper's constant set-point (-20 N) on the same motion: a contact slips (margin
    below zero by more than a newton) although it is inside the cones at rest."""
    run = runs["constant"]
    report = friction_report(run.result, scenario.mechanism, scenario.friction)
    assert report.margin[0].min() > 0.0
    assert report.margin.min() < -1.0


# ----------------------------------------------------------------------- infeasibility
@pytest.mark.parametrize(
    "changes, words",
    [
        ({"crush_limit": 22.0}, ["crush limit"]),
        ({"mu": 0.05}, ["friction cone (mu = 0.05"]),
    ],
)
def test_an_infeasible_request_is_refused_before_the_run(scenario, changes, words):
    """The pre-run check of every sample of the desired path (check_scenario calls it; the
    command line's case is below): one line with the time and the contacts."""
    contacts = tuple(dataclasses.replace(c, **changes) for c in scenario.friction.contacts)
    setpoint = FrictionSetpoint(
        scenario.controller_model(),
        scenario.trajectory,
        contacts,
        "virtual_linkage",
        scenario.friction.margin,
    )
    with pytest.raises(ParameterError) as error:
        check_friction_path(setpoint, np.linspace(0.0, 0.7, 701))
    message = str(error.value)
    assert "\n" not in message
    assert "[friction] desired path at t = " in message and "contact '" in message
    assert all(w in message for w in words), message


def test_an_infeasible_sample_is_flagged_not_a_crash(scenario):
    """Without the pre-run check the set-point still answers: the least-violation squeeze,
    finite, with the contacts and times flagged."""
    contacts = tuple(dataclasses.replace(c, crush_limit=22.0) for c in scenario.friction.contacts)
    setpoint = FrictionSetpoint(
        scenario.controller_model(),
        scenario.trajectory,
        contacts,
        "virtual_linkage",
        scenario.friction.margin,
    )
    times = np.linspace(0.0, 0.6, 61)
    flags = infeasible_samples(setpoint, times)
    assert flags and all(name in ("left", "right") and v > 0 for _, name, v in flags)
    for t in {f[0] for f in flags}:
        value, rate = setpoint(t)
        assert np.isfinite(value).all() and np.isfinite(rate).all()
    with pytest.raises(ParameterError, match=f"t = {flags[0][0]:.6g} s"):
        check_friction_path(setpoint, times)


# ------------------------------------------------------------------------ the file
def test_the_friction_table_round_trips(scenario):
    assert parse_scenario(tomllib.loads(dump_scenario(scenario))) == scenario


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("normal = [1.0, 0.0]", "normal = [0.0, 0.0]", ["[friction]", "normal", "nonzero"]),
        (
            "mu = 0.5\ncrush_limit = 40.0                     # N",
            "mu = -0.5\ncrush_limit = 40.0",
            ["[friction] contact 1 mu = -0.5", "positive"],
        ),
        ('grasp = "right"', 'grasp = "middle"', ["contact of 'middle'", "no such grasp"]),
        ('setpoint = "online"', 'setpoint = "always"', ["[friction] setpoint", "'online'"]),
        (
            "crush_limit = 40.0                     # N",
            "crush_limit = 20.0",
            ["desired path at t = ", "contact '", "crush limit"],
        ),
    ],
)
def test_bad_friction_tables_exit_2_with_nothing_written(tmp_path, capsys, old, new, words):
    assert old in TEXT, old
    path = tmp_path / "scenario.toml"
    path.write_text(TEXT.replace(old, new, 1))
    out = tmp_path / "out"
    code = main(["simulate", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_the_sweep_refuses_the_online_squeeze():
    from closedchain.analysis.sweep_spec import parse_sweep

    document = tomllib.loads(TEXT)
    document["sweep"] = {"object_mass": {"uniform": [1.5, 2.5]}}
    with pytest.raises(ConfigError) as error:
        parse_sweep(document, source="box.toml")
    assert "[friction] setpoint = 'online'" in str(error.value)
    assert "\n" not in str(error.value)


def test_the_friction_figure_shows_both_set_points_per_contact(scenario, runs, tmp_path):
    """friction.png's panels: per contact the margin of each set-point (with the cone's
    edge and the required margin) and its normal force (with the crush limit)."""
    from matplotlib.figure import Figure

    from closedchain.interfaces.friction_plots import plot_friction_margin

    reports = {
        mode: friction_report(run.result, scenario.mechanism, scenario.friction) for mode, run in runs.items()
    }
    ax = Figure().subplots()
    plot_friction_margin(ax, reports, 1, scenario.friction)
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert {"online squeeze (QP)", "constant set-point"} <= set(lines)
    assert min(lines["constant set-point"].get_ydata()) == pytest.approx(
        reports["constant"].margin[:, 1].min()
    )
    from closedchain.interfaces.friction_plots import friction_figure

    friction_figure(reports, scenario.friction, tmp_path / "friction.png", "test")
    assert (tmp_path / "friction.png").stat().st_size > 10_000
