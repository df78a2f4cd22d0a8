"""The inertial least squares (closedchain.control.inertial) in the compiled step and the
sweep (issue 11, "Everywhere"): theta and its covariance ride in the step's state and
are updated by the estimator's own ``rls_step`` on CasADi symbols, with the regression
of ``InertialRegression``'s graph. Checked against :func:`closedchain.simulate` (the numpy
loop with ``AugmentedController``'s ControllerMemory: an independent evaluation of the
same laws, LAPACK's solve against the graph's Householder QR) and against the plant's
true mass and inertia (which the estimate must approach, a fact of the physics, not of
either implementation)."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain import simulate
from closedchain.analysis.config import load_scenario
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.integral import IntegralAction
from closedchain.simulation.compiled_loop import CompiledClosedLoop
from closedchain.simulation.compiled_step import StepLayout

BOTH = MassAdaptation(parameters=("mass", "inertia"))
FIELDS = ("pose", "pose_rate", "theta", "theta_dot", "torque", "torque_rate", "wrenches")
#: compiled loop vs simulate, largest deviation / largest value: the same graphs evaluated
#: in another order (CSE; the step's Householder QR against numpy's LU in the RLS gain and
#: the law), ~1e-13 per step in a contracting loop (measured <= 2.1e-13 on the runs
#: below); a retyped or misordered update (another average, a missed skip) moves theta by
#: 1e-6 relative or more, so 1e-10 separates the two by four orders
RTOL = 1e-10


def _relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _box(**changes):
    """The dual-arm box with the plant's mass x1.5 and inertia x0.5 under the file's model."""
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml")
    obj = scenario.mechanism.object
    plant = dataclasses.replace(
        scenario.mechanism, object=dataclasses.replace(obj, mass=1.5 * obj.mass, inertia=0.5 * obj.inertia)
    )
    return dataclasses.replace(
        scenario,
        **{
            "mechanism": plant,
            "nominal_mass": obj.mass,
            "nominal_inertia": obj.inertia,
            "adaptation": BOTH,
            **changes,
        },
    )


def _agree(scenario, duration: float, backend: str = "vm"):
    """(reference, compiled loop, its rollout's states): both runs, their fields within
    RTOL, and theta and P of the step's state against ControllerMemory sample by sample.
    ``backend`` "vm" evaluates the step's own graph without a C compilation (the C one
    is the sweep test's, below: its summary fold inlines the same step)."""
    plant, controller = scenario.build()
    reference = simulate(
        plant,
        controller,
        initial_position=scenario.initial_position,
        duration=duration,
        control_period=scenario.control_period,
    )
    loop = CompiledClosedLoop(plant, controller, scenario.control_period, backend=backend)
    fast = loop.simulate(initial_position=scenario.initial_position, duration=duration)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    errors = {name: _relative(getattr(fast, name), getattr(reference, name)) for name in FIELDS}
    assert max(errors.values()) <= RTOL, errors
    n = len(reference.time)
    run = loop.rollout(loop.initial_state(scenario.initial_position), loop.table(n)[0], loop.parameters(n))
    memory = reference.controller_memory[:-1]  # the memory after each sample but the last
    theta = np.array([m.parameters for m in memory])
    covariance = np.array([np.ravel(m.covariance, order="F") for m in memory])
    layout = loop.layout
    for j in range(theta.shape[1]):
        assert _relative(run.states[1:, layout.theta][:, j], theta[:, j]) <= RTOL
    # P falls from its prior (spread 1e3) by orders of magnitude in the first updates, by
    # subtraction: both loops keep it to ~1e-16 of the prior, so entry (i, j) is measured
    # against sqrt(P_ii P_jj) of the prior (the largest over the run): measured 2e-16 on
    # (m, I_c), 1.7e-12 with the first moment (its regression's four columns coupled)
    p = theta.shape[1]
    diagonal = np.max(covariance[:, :: p + 1], axis=0)
    scale = np.sqrt(np.outer(diagonal, diagonal)).ravel(order="F")
    deviation = np.max(np.abs(run.states[1:, layout.covariance] - covariance), axis=0)
    assert np.all(deviation <= RTOL * scale), deviation / scale
    # the result's memories read back from the states (step_memories): the estimate in use
    # (clipped: m, I_c and the com) as the numpy law's, sample by sample
    read = fast.controller_memory
    assert len(read) == len(reference.controller_memory)
    for name in ("mass", "inertia"):
        assert (
            _relative(
                [getattr(m, name) for m in read], [getattr(m, name) for m in reference.controller_memory]
            )
            <= RTOL
        )
    for name in ("rate", "state"):  # what the next update differences against
        assert (
            _relative(
                [getattr(m, name) for m in read], [getattr(m, name) for m in reference.controller_memory]
            )
            <= RTOL
        )
    if reference.controller_memory[-1].com is not None:
        assert _relative([m.com for m in read], [m.com for m in reference.controller_memory]) <= RTOL
    # the exact cond(Phi): Phi of the law at the estimate in use, as the reference reports
    exact = loop.simulate(initial_position=scenario.initial_position, duration=duration, exact_condition=True)
    assert _relative(exact.condition_number, reference.condition_number) <= RTOL
    return reference, loop, run


def test_inertial_least_squares_runs_compiled():
    """0.3 s of the box's start transient (which accelerates and turns it): the loop, theta
    and P agree with simulate, and the estimate reaches the plant's mass and inertia
    within the issue's 2 % (the start is 33 % and 100 % off)."""
    scenario = _box()
    reference, loop, run = _agree(scenario, 0.3)
    layout = loop.layout
    assert layout.inertial == 2 and layout.adaptation == 0
    assert layout.state == StepLayout.of(loop.plant).state + 2 * 3 + 1 + 3 + 4 * 6
    obj = scenario.mechanism.object
    mass, inertia = run.states[-1, layout.theta]
    assert mass == pytest.approx(obj.mass, rel=0.02)
    assert inertia == pytest.approx(obj.inertia, rel=0.02)


def test_first_moment_runs_compiled():
    """parameters = ["mass", "first_moment", "inertia"] (theta = pi, p = 4) on the box with
    the plant's centre of mass 3 cm and -1 cm off the model's: the in-use estimate
    (estimate_in_use, barycentric) on symbols, the loop, pi and P agree with simulate,
    and the estimate's mass and centre of mass reach the plant's within 2 %."""
    from closedchain.control.inertial import physical

    scenario = _box(adaptation=MassAdaptation(parameters=("mass", "first_moment", "inertia")))
    obj = scenario.mechanism.object
    com = np.array([0.03, -0.01])
    scenario = dataclasses.replace(
        scenario,
        nominal_com=(0.0, 0.0),
        mechanism=dataclasses.replace(scenario.mechanism, object=dataclasses.replace(obj, com=tuple(com))),
    )
    _, loop, run = _agree(scenario, 0.3)
    assert loop.layout.inertial == 4
    mass, estimate, _ = physical(run.states[-1, loop.layout.theta])
    assert mass == pytest.approx(obj.mass, rel=0.02)
    assert np.linalg.norm(np.array(estimate) - com) <= 0.02 * np.linalg.norm(com)


def test_inertial_least_squares_skips_a_period_entering_the_limit():
    """With integral action and a 16 N m limit a torque enters its limit during the run:
    that period's update is skipped (numpy's memory holds theta over it) in both loops
    (integral action and the least squares together)."""
    reference, _, _ = _agree(_box(torque_limit=16.0, integral=IntegralAction()), 0.3)
    memory = reference.controller_memory
    at_limit = np.array([m.at_limit for m in memory])
    entered = np.flatnonzero(np.any(at_limit[1:] & ~at_limit[:-1], axis=1)) + 1
    assert len(entered)  # the rule acts in this run
    theta = np.array([m.parameters for m in memory])
    assert all(np.array_equal(theta[k], theta[k - 1]) for k in entered)


def _box_sweep(sweep: dict, adaptation: dict | None = None):
    """(scenario, spec) of a 0.6 s sweep of the box file with the [sweep] table given."""
    from closedchain.analysis.config import read_toml
    from closedchain.analysis.sweep_spec import parse_sweep

    document = read_toml(resources.files("closedchain") / "scenarios" / "dual_arm_box.toml", "sweep file")
    document["simulation"]["duration"] = 0.6
    if adaptation is not None:
        document["adaptation"] = adaptation
    document["sweep"] = sweep
    return parse_sweep(document, source="box.toml")


def test_sweep_samples_the_inertia_and_runs_the_inertial_least_squares():
    """[adaptation] parameters = ["mass", "inertia"] (refused before) and the plant's
    object_inertia drawn per run (a runtime input of the step, like the mass): two rows
    of the summary rollout (the step compiled to C) against simulate() of the same run,
    the plant's mass and inertia the drawn ones, the controller's the file's."""
    from closedchain.analysis.sweep_engine import run_one
    from closedchain.analysis.sweep_spec import sample_run
    from closedchain.simulation.result import tracking_error

    scenario, spec = _box_sweep(
        {"object_mass": {"uniform": [1.5, 3.0]}, "object_inertia": {"uniform": [0.014, 0.042]}},
        {"parameters": ["mass", "inertia"]},
    )
    obj = scenario.mechanism.object
    for index in range(2):
        row, params = run_one(scenario, spec, 1, index), sample_run(spec, scenario, 1, index)
        assert row["object_inertia_kg_m2"] == params.object_inertia
        assert 0.014 <= params.object_inertia <= 0.042
        plant = dataclasses.replace(
            scenario.mechanism,
            object=dataclasses.replace(obj, mass=params.object_mass, inertia=params.object_inertia),
        )
        run = dataclasses.replace(
            scenario,
            mechanism=plant,
            nominal_mass=obj.mass,
            nominal_inertia=obj.inertia,
            initial_position=tuple(params.initial_position),
            force_setpoint=tuple(params.force_setpoint),
        )
        built, controller = run.build()
        result = simulate(
            built,
            controller,
            initial_position=run.initial_position,
            duration=run.duration,
            control_period=run.control_period,
        )
        assert row["status"] == result.status.value, (row, result.message)
        after = result.time >= 0.5 - 1e-12
        tracking = tracking_error(result.pose[after, 0:2], result.pose_desired[after, 0:2])
        # the summary's fold and simulate evaluate the same loop in another order (~1e-13
        # per step); 1e-8 of a 0.1 mm error is far below any modelling effect (the
        # inertia's: at the file's inertia these runs' tracking differs by >= 7e-6 and
        # their peak torque by >= 2e-3 relative, measured)
        assert row["tracking_max_after_0.5s_m"] == pytest.approx(np.max(tracking), rel=1e-8)
        assert row["peak_torque_Nm"] == pytest.approx(np.max(np.abs(result.torque)), rel=1e-10)


def test_the_inertia_is_drawn_last_and_is_a_column():
    """Adding object_inertia to a file keeps every other draw of a run (it is drawn after
    the input delay); its column follows the mass, in kg m^2, and a point object has none."""
    from closedchain.analysis.sweep_spec import columns, parameter_columns, sample_run

    base = {
        "object_mass": {"uniform": [1.5, 3.0]},
        "input_delay": {"uniform": [0.0, 0.002]},
        "initial_position": {"normal": [[-0.01, 0.59, 0.02], 0.005]},
    }
    scenario, plain = _box_sweep(base)
    _, drawn = _box_sweep({**base, "object_inertia": {"uniform": [0.014, 0.042]}})
    for index in range(3):
        a, b = sample_run(plain, scenario, 4, index), sample_run(drawn, scenario, 4, index)
        assert (a.object_mass, a.input_delay) == (b.object_mass, b.input_delay)
        assert np.array_equal(a.initial_position, b.initial_position)
        assert a.object_inertia == scenario.mechanism.object.inertia != b.object_inertia
    names = parameter_columns(scenario)
    assert names[:2] == ("object_mass_kg", "object_inertia_kg_m2")
    assert "(kg m^2)" in columns(scenario)["object_inertia_kg_m2"]
    line = load_scenario(resources.files("closedchain") / "scenarios" / "paper_line.toml")
    assert "object_inertia_kg_m2" not in columns(line)


@pytest.mark.parametrize(
    "value, fragment",
    [
        ({"normal": [0.03, 0.01]}, "non-positive"),
        ({"choice": [0.03, -0.01]}, "expected positive values (kg m^2)"),
        ({"uniform": [0.04, 0.01]}, "low <= high"),
        ("heavy", "expected a finite number"),
    ],
)
def test_bad_inertia_draws_are_one_line(value, fragment):
    from closedchain.errors import ConfigError

    with pytest.raises(ConfigError) as caught:
        _box_sweep({"object_inertia": value})
    message = str(caught.value)
    assert "\n" not in message and "[sweep] object_inertia" in message and fragment in message


def test_inertia_of_a_point_object_is_one_line():
    from closedchain.analysis.config import read_toml
    from closedchain.analysis.sweep_spec import parse_sweep
    from closedchain.errors import ConfigError

    document = read_toml(resources.files("closedchain") / "scenarios" / "sweep_line.toml", "x")
    document["sweep"]["object_inertia"] = 0.1
    with pytest.raises(ConfigError, match=r"object_inertia = 0.1: the object is a point mass") as caught:
        parse_sweep(document, source="line.toml")
    assert "\n" not in str(caught.value)
