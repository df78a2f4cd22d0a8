"""Documented array shapes are the shapes returned, for the actuator failure, integral
action, the mass and inertial estimators, the augmented controller's memory and the
remedies' studies (issue 12; the numpydoc reader is tests/test_documented_shapes.py's).

Every function of :data:`MODULES` with a documented ``Returns`` shape, and the array
attributes of the augmented controller and its memory, are evaluated at valid inputs: the
failure on the paper's circle (n_q = 4, after the failure time: the reduced law); integral
action on two motion channels with per-channel poles (n_channels = 2, n_q = 4 torques);
the mass law on the paper's line (n_third = 2, n_z = 8); the inertial law on the dual-arm
box (n_q = 6, pose_size = 3, n_int = 3, p = 2) and its first-moment law on the box with
its centre of mass off the frame (p = 4), the memories stepped until every estimator's
array is set. A documented shape that is not the returned one, a symbol the test cannot
resolve, a documented function no case evaluates, a documented parameter that is not in
the signature, or a public name without the sections it needs fails.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from importlib import resources

import numpy as np
import pytest
from test_documented_shapes import _documented, check_attributes, check_returns, sizes_of
from test_documented_shapes import test_documented_parameters_are_in_the_signature as parameters_in_signature

from closedchain.analysis import first_moment
from closedchain.analysis.config import load_scenario
from closedchain.control import inertial, integral
from closedchain.control.actuator_loss import FailoverController, reduced_rate
from closedchain.control.adaptive import MassAdaptation
from closedchain.control.augmented import AugmentedController, integral_channel_gains
from closedchain.control.outer_loop import PAPER_POSITION_POLES, OuterLoop
from closedchain.simulation import simulate as _simulate  # noqa: F401 - the package's init

simulate_module = importlib.import_module("closedchain.simulation.simulate")
#: The modules of this pass whose docstrings are numpydoc; each of their functions with a
#: documented Returns shape is evaluated below.
MODULES = (
    "control.actuator_loss",
    "control.integral",
    "control.inertial",
    "control.augmented",
    "control.adaptive",
    "analysis.mass_remedies",
    "analysis.actuator_loss",
    "analysis.config",
    "interfaces.mass_remedies",
)
SCENARIOS = resources.files("closedchain") / "scenarios"
PERIOD = 1e-3  # s
STEPS = 4  # samples: the estimators' memories hold every array from the second on


def _at_rest(scenario):
    """(plant, controller, x at rest at the start)."""
    plant, controller = scenario.build()
    q, _, tau = simulate_module.start_state(plant, controller, scenario.initial_position)
    return plant, controller, np.concatenate([q, np.zeros_like(q), tau])


def _sizes(controller, **extra) -> dict:
    """The chain's sizes, n_third and the documented n_z = 3 n_third + n_int."""
    system = controller.system
    n_third = len(system.third_order)
    return sizes_of(system.mechanism, n_third=n_third, n_z=3 * n_third + len(system.internal), **extra)


def _stepped(controller, x) -> list:
    memories = [controller.initial_memory(x, torque_limit=150.0, control_period=PERIOD)]
    for k in range(STEPS):
        memories.append(controller.evaluate(PERIOD * k, x, memories[-1]).memory)
    return memories


# ------------------------------------------------------------------ the actuator failure
@functools.cache
def _failover():
    scenario = load_scenario(SCENARIOS / "paper_circle_actuator_loss.toml")
    _, controller, x = _at_rest(scenario)
    assert isinstance(controller, FailoverController) and controller.failure.switch  # the guard
    return controller, x


def failure_cases(checked: set):
    controller, x = _failover()
    t = controller.failure.time + PERIOD
    assert controller.switched(t)  # the guard: the reduced law is evaluated
    phi, drift, _ = controller.controller.linearization.evaluate(x)
    v = np.arange(1.0, len(drift) + 1.0)
    sizes = _sizes(controller.controller)
    check_returns(reduced_rate, reduced_rate(phi, drift, v, controller.selection), sizes, checked)
    check_returns(FailoverController.__call__, controller(t, x), sizes, checked)
    check_attributes(controller.selection, sizes)


def test_the_failover_returns_its_documented_shapes():
    failure_cases(set())


# ------------------------------------------------------------------ integral action
def integral_cases(checked: set):
    """Two motion channels with their own poles (n_channels = n_motion = 2, n_q = 4)."""
    sizes = {"n_channels": 2, "n_motion": 2, "n_q": 4}
    action = integral.IntegralAction(anti_windup="hold")
    poles = np.array([PAPER_POSITION_POLES, [-20.0, -25.0, -30.0]])
    check_returns(
        integral.quadruple_integrator_gains,
        integral.quadruple_integrator_gains([*PAPER_POSITION_POLES, -30.0]),
        sizes,
        checked,
    )
    gains = action.gains(poles)
    check_returns(integral.IntegralAction.gains, gains, sizes, checked)
    k0, k1, k2 = (gains[:, j] for j in range(3))  # stand-ins for the paper's gains
    e, e_dot, e_ddot, xi = (np.array([0.1, -0.2]) * (j + 1) for j in range(4))
    bumpless = integral.bumpless_integral(k0, k1, k2, e, e_dot, e_ddot)
    check_returns(integral.bumpless_integral, bumpless, sizes, checked)
    check_returns(
        integral.integral_input, integral.integral_input(gains.T, e, e, e_dot, e_ddot, xi), sizes, checked
    )
    used = integral.integral_in_use(xi, bumpless, started=True, saturated=True, anti_windup="hold")
    check_returns(integral.integral_in_use, used, sizes, checked)
    updated = integral.integral_update(xi, e, PERIOD, saturated=True, anti_windup="hold", bumpless=bumpless)
    check_returns(integral.integral_update, updated, sizes, checked)
    tau = np.array([150.0, 10.0, -150.0, 0.0])
    at_limit = integral.torques_at_limit(tau, 150.0)
    check_returns(integral.torques_at_limit, at_limit, sizes, checked)
    assert at_limit.tolist() == [True, False, True, False]  # |tau| = limit counts
    gains_2 = integral_channel_gains(action, OuterLoop(), 2)
    check_returns(integral_channel_gains, gains_2, sizes, checked)


def test_integral_action_returns_its_documented_shapes():
    integral_cases(set())


# ------------------------------------------------------------------ the estimators
@functools.cache
def _paper_line():
    """The mass law and integral action on the paper's line: (controller, x, memories)."""
    scenario = dataclasses.replace(
        load_scenario(SCENARIOS / "paper_line.toml"),
        integral=integral.IntegralAction(),
        adaptation=MassAdaptation(),
    )
    _, controller, x = _at_rest(scenario)
    return controller, x, _stepped(controller, x)


@functools.cache
def _box(parameters: tuple):
    """The inertial law on the dual-arm box ("first_moment": its com off the frame)."""
    if "first_moment" in parameters:
        scenario = first_moment.law_scenario(
            first_moment.com_offset_case("dual_arm_box", (0.04, 0.02), 1.5), "first_moment"
        )
    else:
        scenario = dataclasses.replace(
            load_scenario(SCENARIOS / "dual_arm_box.toml"), adaptation=MassAdaptation(parameters=parameters)
        )
    _, controller, x = _at_rest(scenario)
    assert controller.inertial is not None and controller.adaptation.parameters == parameters  # the guard
    return controller, x, _stepped(controller, x)


def estimator_cases(checked: set):
    controller, x, memories = _paper_line()
    sizes = _sizes(controller, n_motion=2, n_xi=2, n_rate=2)
    assert memories[-1].rate is not None and memories[-1].integral is not None  # the guard
    check_returns(
        type(controller.parametric).evaluate, controller.parametric.evaluate(x, 0.1), sizes, checked
    )
    check_attributes(controller, sizes)
    for memory in memories:
        check_attributes(memory, sizes)
    for parameters, p in ((("mass", "inertia"), 2), (("mass", "first_moment", "inertia"), 4)):
        controller, x, memories = _box(parameters)
        sizes = _sizes(controller, n_motion=len(controller.system.third_order), n_xi=0, n_rate=3, p=p)
        assert sizes["pose_size"] == 3 and memories[-1].parameters is not None  # the guard
        regression = controller.inertial
        theta = memories[-1].parameters
        check_returns(type(regression).linearize, regression.linearize(x, theta), sizes, checked)
        rate, rho0, y = regression.regression(x, np.zeros(3))
        check_returns(type(regression).regression, (rate, rho0, y), sizes, checked)
        check_returns(
            inertial.rls_step, inertial.rls_step(theta, memories[-1].covariance, y, -rho0), sizes, checked
        )
        check_attributes(controller, sizes)
        for memory in memories:
            check_attributes(memory, sizes)
        if p == 4:
            obj = controller.model.object
            pi = inertial.barycentric(obj)
            check_returns(inertial.barycentric, pi, sizes, checked)
            check_returns(inertial.physical, inertial.physical(pi), sizes, checked)
            used = inertial.estimate_in_use(pi, controller.inertial_range, controller.com_radius)
            check_returns(inertial.estimate_in_use, used, sizes, checked)


def test_the_estimators_and_the_memory_have_their_documented_shapes():
    estimator_cases(set())


# ------------------------------------------------------------------ nothing left out
def test_every_documented_shape_is_evaluated():
    evaluated: set = set()
    failure_cases(evaluated)
    integral_cases(evaluated)
    estimator_cases(evaluated)
    documented = {key for module in MODULES for key, _ in _documented(module)}
    assert len(documented) >= 15  # guards the scan against passing vacuously
    assert documented <= evaluated, f"documented shapes no test evaluates: {sorted(documented - evaluated)}"


@pytest.mark.parametrize("module_name", MODULES)
def test_documented_parameters_are_in_the_signature(module_name):
    parameters_in_signature(module_name)


def test_the_augmented_controller_is_the_one_documented():
    """The guard of the cases above: the scenarios' controllers carry the remedies."""
    assert isinstance(_paper_line()[0], AugmentedController)
    assert _paper_line()[0].integral_gains.shape == (2, 4)  # two motion channels, k0..k3
