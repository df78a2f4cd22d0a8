"""Remedies for a wrong load mass (issue 11, part 1): integral action with anti-windup
(closedchain.control.integral) and the mass estimator (closedchain.control.adaptive).

Each claim is checked against something independent of the code under test: the placed
gains against prod (s - p_i), the closed loop at the exact mass against the designed
fourth-order error system (scipy's expm), the estimator's step against its contraction
factor, and the remedies
against the issue's bounds (1 mm, 2 %). Runs are short (0.2-1 s) on the reduced plant.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest
import scipy.linalg

from closedchain.analysis.config import dump_scenario, load_scenario, parse_scenario, scenario_document
from closedchain.analysis.scenario import run_scenario
from closedchain.control.adaptive import MassAdaptation, nlms_step
from closedchain.control.augmented import AugmentedController
from closedchain.control.compiled import law_function
from closedchain.control.integral import (
    IntegralAction,
    QUADRUPLE_INTEGRATOR_A,
    QUADRUPLE_INTEGRATOR_B,
    quadruple_integrator_gains,
)
from closedchain.control.outer_loop import (
    PAPER_POSITION_POLES,
    TRIPLE_INTEGRATOR_A,
    TRIPLE_INTEGRATOR_B,
    triple_integrator_gains,
)
from closedchain.errors import ConfigError, ParameterError

UNLIMITED = 1e9  # N m


def _paper(path: str):
    return load_scenario(resources.files("closedchain") / "scenarios" / f"paper_{path}.toml")


def _run(scenario, **changes):
    return run_scenario(dataclasses.replace(scenario, **changes))


# ------------------------------------------------------------------ the designs
def test_quadruple_integrator_gains_place_the_poles():
    poles = [*PAPER_POSITION_POLES, -30.0]
    k = quadruple_integrator_gains(poles)
    closed = QUADRUPLE_INTEGRATOR_A - QUADRUPLE_INTEGRATOR_B @ k[None, :]
    assert np.allclose(np.sort_complex(np.linalg.eigvals(closed)), np.sort_complex(poles), rtol=1e-9)
    # the paper's three poles are kept: k0 = 30 * (paper's k0), k3 = 30 + (paper's k2)
    paper = triple_integrator_gains(PAPER_POSITION_POLES)
    assert k[0] == pytest.approx(30.0 * paper[0], rel=1e-12)
    assert k[3] == pytest.approx(30.0 + paper[2], rel=1e-12)
    assert np.allclose(quadruple_integrator_gains([-5.0] * 4), [625.0, 500.0, 150.0, 20.0])


def test_nlms_step_contracts_by_its_factor():
    """On an exact linear regression the error shrinks by 1 - gain |W|^2 / (mu + |W|^2)."""
    regressor = np.array([120.0, -40.0])
    truth, start = 1.0 / 20.0, 1.0 / 10.0
    for gain in (0.2, 0.5, 1.0, 1.5):
        after = nlms_step(start, regressor * truth, regressor * start, regressor, gain, (1e-3, 1.0))
        assert (after - truth) / (start - truth) == pytest.approx(1.0 - gain, abs=1e-9)
    assert (
        nlms_step(start, regressor * 5.0, regressor * start, regressor, 1.0, (1e-3, 0.5)) == 0.5
    )  # projected onto the bounds


# ------------------------------------------------------- the offset under a wrong mass
@pytest.fixture(scope="module")
def line_20kg():
    """The paper's line (1 s) with a 20 kg plant against the nominal 10 kg, by each remedy
    (the paper's law ends it 20 mm off: test_reproduction holds that offset)."""
    scenario = _paper("line").with_plant_mass(20.0, "line_20kg")
    return {
        "integral": _run(scenario, integral=IntegralAction()),
        "adaptive": _run(scenario, adaptation=MassAdaptation()),
    }


@pytest.mark.parametrize("law", ["integral", "adaptive"])
def test_remedies_remove_the_offset(line_20kg, law):
    result = line_20kg[law].result
    assert result.position_error[-1] < 1e-3  # the 1 mm, at 1 s
    assert result.position_error[result.time >= 0.5].max() < 5e-3
    assert result.force_error[result.time >= 0.3].max() < 2e-2  # once saturation is over


def test_adaptive_estimate_converges_on_the_line(line_20kg):
    assert line_20kg["adaptive"].result.controller_memory[-1].mass == pytest.approx(20.0, rel=0.02)


def test_estimate_converges_on_the_circle():
    """The circle (persistent excitation), started on the path, 20 kg against 10 kg: the
    estimate within 2 % after 0.3 s and to the end (the full 2 s runs: README's table)."""
    scenario = _paper("circle").with_plant_mass(20.0, "circle_20kg")
    run = _run(scenario, adaptation=MassAdaptation(), duration=0.4, initial_position=(0.75, 1.55))
    time, memory = run.result.time, run.result.controller_memory
    masses = np.array([m.mass for m in memory])
    assert np.all(np.abs(masses[time >= 0.3] / 20.0 - 1.0) < 0.02)
    assert abs(masses[0] / 10.0 - 1.0) < 1e-12  # it started at the nominal


# ---------------------------------------------------------------------- anti-windup
def test_anti_windup_freezes_the_integrator_while_saturated():
    """The line's start (20 kg against 10 kg) saturates the torques for ~0.08 s. Conditional
    integration keeps xi unchanged over every saturated sample; integrating through the
    saturation winds xi up, which keeps the torques at their limit longer and costs
    the internal force after 0.1 s (the issue's window) tens of newtons."""
    scenario = dataclasses.replace(_paper("line").with_plant_mass(20.0, "w"), duration=0.2)
    runs = {
        mode: _run(scenario, integral=IntegralAction(anti_windup=mode)).result
        for mode in ("conditional", "none")
    }
    held = runs["conditional"]
    saturated = np.array([m.saturated for m in held.controller_memory[1:]])
    xi = np.array([m.integral for m in held.controller_memory])
    assert saturated.sum() > 50
    assert np.all(xi[1:][saturated] == xi[:-1][saturated])  # frozen (memory after update)
    wound = runs["none"]
    assert sum(m.saturated for m in wound.controller_memory) > saturated.sum() + 20
    assert held.force_error[held.time >= 0.1].max() < 1.0
    assert wound.force_error[wound.time >= 0.1].max() > 10.0


# --------------------------------------------------- the exact mass: the designed loop
def test_integral_action_at_exact_mass_is_the_designed_fourth_order_system():
    """No mass error, no torque limit: the joint errors follow xi'''' + k3 xi''' + ... = 0
    from the run's initial errors (as the reproduction's third-order check) and the
    bumpless xi(0) = -(e'' + k2 e' + k1 e) / k0 (closedchain.control.integral)."""
    scenario = dataclasses.replace(
        _paper("circle"), torque_limit=UNLIMITED, duration=0.2, integral=IntegralAction()
    )
    run = run_scenario(scenario)
    controller = scenario.controller()
    result = run.result
    k = controller.integral_gains[0]
    closed = QUADRUPLE_INTEGRATOR_A - QUADRUPLE_INTEGRATOR_B @ k[None, :]
    reference0 = controller.reference.sample(0.0).third
    errors = np.array([reference0[0] - result.theta[0, :2], reference0[1], reference0[2]])
    paper = triple_integrator_gains(PAPER_POSITION_POLES)
    bumpless = -(errors[2] + paper[2] * errors[1] + paper[1] * errors[0]) / paper[0]
    assert np.allclose(
        result.controller_memory[0].integral, bumpless + 1e-3 * errors[0], rtol=1e-9, atol=1e-15
    )  # xi_b, then one step of e
    initial = np.vstack([bumpless, errors])
    simulated = np.array(
        [
            controller.reference.sample(t).third[0] - theta
            for t, theta in zip(result.time, result.theta[:, :2])
        ]
    )
    linear = np.array([(scipy.linalg.expm(closed * t) @ initial)[1] for t in result.time])
    assert np.linalg.norm(simulated - linear) / np.linalg.norm(linear) < 0.02
    # from xi_b the added mode is not excited: the designed response is the paper's
    third = TRIPLE_INTEGRATOR_A - TRIPLE_INTEGRATOR_B @ paper[None, :]
    for t in (0.05, 0.15):
        assert np.allclose(
            (scipy.linalg.expm(closed * t) @ initial)[1],
            (scipy.linalg.expm(third * t) @ errors)[0],
            rtol=1e-8,
            atol=1e-12,
        )


def test_adaptive_law_at_exact_mass_is_the_papers_law():
    scenario = dataclasses.replace(_paper("circle"), duration=0.2)
    paper = run_scenario(scenario).result
    adaptive = _run(scenario, adaptation=MassAdaptation()).result
    masses = np.array([m.mass for m in adaptive.controller_memory])
    assert np.abs(masses / 10.0 - 1.0).max() < 1e-4
    assert np.abs(adaptive.pose - paper.pose).max() < 1e-6


# ------------------------------------------------------------------ options, bad input
def test_scenario_options_round_trip():
    document = scenario_document(_paper("line"))
    document["controller"].update(integral=True, integral_pole=-25.0, anti_windup="none")
    document["adaptation"] = {"gain": 0.3, "initial_mass": 12.0, "mass_bounds": [2.0, 40.0]}
    scenario = parse_scenario(document)
    assert scenario.integral == IntegralAction(integral_pole=-25.0, anti_windup="none")
    assert scenario.adaptation == MassAdaptation(gain=0.3, initial_mass=12.0, mass_bounds=(2.0, 40.0))
    assert isinstance(scenario.controller(), AugmentedController)
    import tomllib

    assert parse_scenario(tomllib.loads(dump_scenario(scenario))) == scenario


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda d: d["controller"].update(integral_pole=-20.0),
            "integral_pole, anti_windup: expected integral = true",
        ),
        (
            lambda d: d["controller"].update(integral=True, integral_pole=5.0),
            "integral_pole = 5.0: expected a negative number",
        ),
        (lambda d: d["controller"].update(integral="yes"), "integral"),
        (lambda d: d.update(adaptation={"gain": 2.5}), "gain = 2.5: expected a number in (0, 2)"),
        (lambda d: d.update(adaptation={"gain": -1.0}), "gain"),
        (lambda d: d.update(adaptation={"rate": 1.0}), "rate"),
        (lambda d: d.update(adaptation={"mass_bounds": [5.0, 2.0]}), "expected min < max"),
        (
            lambda d: d.update(adaptation={"initial_mass": 50.0, "mass_bounds": [1.0, 20.0]}),
            "initial_mass = 50.0: expected within mass_bounds",
        ),
    ],
)
def test_bad_options_give_one_line(change, message):
    document = scenario_document(_paper("line"))
    change(document)
    with pytest.raises(ConfigError) as error:
        parse_scenario(document, source="bad.toml")
    text = str(error.value)
    assert "\n" not in text and message in text and text.startswith("bad.toml: ")


def test_api_options_are_checked():
    with pytest.raises(ParameterError, match="anti_windup = 'clamp': expected one of"):
        IntegralAction(anti_windup="clamp")
    with pytest.raises(ParameterError, match="initial_mass = -1: expected a positive number"):
        MassAdaptation(initial_mass=-1)


def test_an_unknown_remedy_law_is_a_one_line_parameter_error():
    from closedchain.analysis.mass_remedies import LAWS, PLANAR_LAWS, remedy_scenario

    with pytest.raises(ParameterError, match="law = 'magic': expected one of") as error:
        remedy_scenario(_paper("line"), "magic")
    text = str(error.value)
    assert "\n" not in text and all(repr(law) in text for law in (*LAWS, *PLANAR_LAWS))


def test_planar_remedies_take_the_laws_and_refuse_masses_and_paths(monkeypatch):
    """With ``planar``, ``laws`` choose the planar plan's laws; ``masses`` and ``paths`` (the
    reproduction's) have no meaning there: one line each, before anything runs (run_many is
    replaced by a stub that runs nothing)."""
    from closedchain.analysis import mass_remedies

    planned = {}
    monkeypatch.setattr(mass_remedies, "run_many", lambda plan, **_: planned.update(plan) or {})
    remedies = mass_remedies.run_mass_remedies(planar=True, laws=("paper", "inertial"))
    assert planned and {key[2] for key in remedies.keys.values()} == {"paper", "inertial"}
    assert set(remedies.keys) == set(mass_remedies.planar_plan(laws=("paper", "inertial")))
    for option in ({"masses": (1.0,)}, {"paths": ("line",)}):
        planned.clear()
        (name,) = option
        with pytest.raises(ParameterError, match=f"{name} = .*planar") as error:
            mass_remedies.run_mass_remedies(planar=True, **option)
        assert len(str(error.value).splitlines()) == 1 and not planned


def test_the_stateless_compiled_law_refuses_a_controller_state():
    """CompiledLaw / law_function (u of the state alone) cannot hold integrators: one line
    (the compiled loop and the sweep carry the memory: tests/test_compiled_memory.py,
    tests/test_compiled_inertial.py, whose sweep test parses an inertial [adaptation])."""
    scenario = dataclasses.replace(_paper("line"), integral=IntegralAction())
    with pytest.raises(ParameterError, match="compiled law .* carries no controller state") as error:
        law_function(scenario.controller())
    assert len(str(error.value).splitlines()) == 1


def test_remedies_table_and_figure(line_20kg, tmp_path):
    """The study's rows, table and figure from the fixture's runs (the full study is
    ``python -m closedchain.interfaces.mass_remedies``, README's table)."""
    from closedchain.analysis.mass_remedies import MassRemedies
    from closedchain.interfaces.mass_remedies import main, mass_estimate_figure, render_remedies

    remedies = MassRemedies(
        dict(line_20kg), {"integral": ("line", 20.0, "integral"), "adaptive": ("line", 20.0, "adaptive")}
    )
    rows = {r["law"]: r for r in remedies.rows()}
    assert rows["adaptive"]["final_mass_estimate_kg"] == pytest.approx(20.0, rel=0.02)
    assert rows["integral"]["final_mass_estimate_kg"] is None
    assert rows["integral"]["tracking_max_after_1s_m"] < 1e-3
    table = render_remedies(remedies)
    assert "| line | 20 | adaptive |" in table and "| line | 20 | integral |" in table
    mass_estimate_figure(remedies, tmp_path / "estimates.png")
    assert (tmp_path / "estimates.png").stat().st_size > 1000
    assert main(["--out", ""]) == 2  # refused before any run
