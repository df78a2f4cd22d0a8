"""A declared actuator failure ([actuator_failure], closedchain.control.actuator_loss) in
the compiled closed loop (issue 11, "Everywhere"): the healthy loop up to the failure
sample, then the loop whose plant applies no rate to the dead joint and whose law is the
reduced one (FailoverController's, on CasADi symbols). Checked against
:func:`closedchain.simulate` on the scenario's FailingPlant and FailoverController (the
numpy loop: its own failure rule, split, torque hold and switch) and against what the
failure means whatever the implementation (the dead joint's torque is zero, or its value
at the failure, from then on; the reduced law commands nothing there)."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
import pytest

from closedchain import simulate
from closedchain.analysis.config import load_scenario
from closedchain.errors import ParameterError
from closedchain.simulation.compiled_loop import simulate_compiled

FIELDS = ("pose", "pose_rate", "theta", "theta_dot", "torque", "torque_rate", "wrenches", "internal")
#: compiled loop vs simulate, largest deviation / largest value: the same graphs evaluated
#: in another order (CSE, the step's Householder QR against numpy's LU, in the full and
#: the reduced law), ~1e-15 per step (measured <= 4.8e-14 on the runs below, the
#: 44 N internal-force jump at the failure included); a failure applied one sample off,
#: or a rate leaking into the dead joint, moves the torques by 1e-3 relative or more
RTOL = 1e-10
DEAD = 2  # "right.1", the paper's joint 3: index 2 in q


def _circle(duration: float, **failure):
    scenario = load_scenario(resources.files("closedchain") / "scenarios" / "paper_circle_actuator_loss.toml")
    return dataclasses.replace(
        scenario,
        duration=duration,
        actuator_failure=dataclasses.replace(scenario.actuator_failure, **failure),
    )


def _relative(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _agree(scenario, input_delay: float = 0.0):
    """(reference, compiled) runs of the scenario: same status and message, the fields,
    the controlled-coordinate mask and the force error it weighs within RTOL. The "vm"
    backend evaluates the step's own graph without a C compilation (one per law)."""
    plant, controller = scenario.build()
    kwargs = dict(
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=scenario.control_period,
        input_delay=input_delay,
    )
    reference = simulate(plant, controller, **kwargs)
    fast = simulate_compiled(plant, controller, backend="vm", **kwargs)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    assert fast.time.shape == reference.time.shape
    errors = {name: _relative(getattr(fast, name), getattr(reference, name)) for name in FIELDS}
    assert max(errors.values()) <= RTOL, errors
    assert np.array_equal(fast.internal_controlled, reference.internal_controlled)
    assert _relative(fast.force_error, reference.force_error) <= RTOL
    return reference, fast


@pytest.mark.parametrize("mode, switch", [("zero", True), ("stuck", True), ("zero", False)])
def test_declared_failure_runs_compiled(mode, switch):
    """The paper's circle, joint 3 lost at 0.8 s (1.0 s run): each mode, with and without
    the switch to the reduced outputs, agrees with simulate; from the failure sample on
    the dead joint's torque is what the mode says and (switched) the law commands no rate
    there."""
    reference, fast = _agree(_circle(1.0, mode=mode, switch=switch))
    k = int(round(0.8 / 1e-3))
    torque = fast.torque[k:, DEAD]
    held = 0.0 if mode == "zero" else torque[0]  # held exactly from then on
    assert np.all(torque == held) and (mode == "zero" or abs(held) > 10.0)
    if switch:
        assert np.all(fast.torque_rate[k:, DEAD] == 0.0)
        assert not fast.internal_controlled[k:].all() and fast.internal_controlled[:k].all()
    else:  # the full law keeps commanding the dead joint
        assert np.abs(fast.torque_rate[k:, DEAD]).max() > 1.0


def test_failure_at_the_start_with_an_input_delay():
    """A joint dead from t = 0 (the reduced law only) and a 1.5 ms input delay (each period
    split, the pending commands of the dead joint dropped by the plant)."""
    reference, fast = _agree(_circle(0.3, time=0.0), input_delay=0.0015)
    assert np.all(fast.torque[:, DEAD] == 0.0)


def test_what_the_compiled_loop_does_not_run_is_one_line():
    """A failure inside a control period, the residual detector, a failing plant without
    its failover controller and integral action with a failure are refused, one line each
    (before anything is compiled)."""
    from closedchain.control.failure_detection import ResidualDetection
    from closedchain.control.integral import IntegralAction

    messages = []
    for scenario, swap in (
        (_circle(1.0, time=0.8005), False),
        (dataclasses.replace(_circle(1.0), failure_detection=ResidualDetection()), False),
        (_circle(1.0), True),
        (dataclasses.replace(_circle(1.0), integral=IntegralAction()), False),
    ):
        plant, controller = scenario.build()
        if swap:
            controller = controller.controller
        with pytest.raises(ParameterError) as caught:
            simulate_compiled(plant, controller, initial_position=scenario.initial_position, duration=1.0)
        messages.append(str(caught.value))
    assert all("\n" not in m for m in messages)
    assert "a control sample" in messages[0] and "residual detector" in messages[1]
    assert "FailingPlant and the FailoverController" in messages[2]
    assert "integral action" in messages[3]
