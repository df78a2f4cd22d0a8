"""The compiled closed loop of the torque-commanding baselines
(:mod:`closedchain.simulation.compiled_torque`) against :func:`closedchain.simulate`, the
reference: the same law code on numpy (``evaluate``) and on CasADi (``torque_graph``),
the same clip of the commanded torque, the same RK4 plant.

Tolerances. The two loops differ only by rounding: the compiled law solves by Householder
QR where numpy uses LAPACK's LU and SVD (agreement ~ cond * 1e-16, cond(A), cond(Phi) <
~1e2 on the paper's line) and the generated C orders its sums differently. Through a stable
loop that stays ~1e-14 relative (measured: <= 5e-14 for every baseline on the line, 1.2e-13
on a failing run); RTOL_LOOP = 1e-10 (the paper's compiled loop's, test_compiled.py)
leaves four orders for the 1000 samples and the clip at the limit. Failing runs: the
last FAILURE_TAIL samples before the failure are left out of the array comparison (the
plant heads through a stretched pose, where every rounding difference grows ~10x per
period), the status, message and failing sample must be identical.

Runs here are on the paper's five-bar line (1 s, the torque limit is reached) and short
lines that fail (0.5 s); compiled with -O0 (_compile_env).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from closedchain import simulate
from closedchain.analysis.comparison.study import Case, build_controller, compiles, paths
from closedchain.errors import ParameterError
from closedchain.model._linalg import householder_least_norm
from closedchain.simulation.compiled_torque import (
    CompiledTorqueLoop,
    compiles_torque_law,
    simulate_torque_compiled,
)
from closedchain.simulation.plants import make_plant
from closedchain.trajectories import Line

from _compile_env import compile_settings  # noqa: F401  (-O0, one cache per session)

RTOL_LOOP = 1e-10  # compiled vs simulate, largest deviation / largest value (docstring)
FAILURE_TAIL = 5  # samples before a failure left out of the array comparison
LAWS = ("minimum_norm", "algebraic_force", "lqr", "leader_follower")
UNREACHABLE = Line((0.5, 1.2), (0.5, 2.3), 0.5)  # the desired point leaves the reach
STRETCHED = Line((-0.5, 0.5), (-1.1, 0.2), 0.5)  # the right arm dragged through stretched
FIELDS = (
    "pose",
    "pose_rate",
    "pose_desired",
    "pose_rate_desired",
    "theta",
    "theta_dot",
    "torque",
    "torque_rate",
    "wrenches",
    "internal",
    "internal_desired",
    "condition_number",
)


def _relative(a, b, scale=0.0) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), scale, 1e-300))


def _scenario(line=None):
    base = paths()["line"]
    if line is None:
        return base
    return dataclasses.replace(base, trajectory=line, initial_position=line.start, duration=0.5)


def _compare(name, scenario, *, input_delay=0.0, tail=0, controller=None):
    controller = controller or build_controller(name, scenario)
    plant = make_plant(
        "reduced", scenario.mechanism, torque_limit=scenario.torque_limit, substeps=4, method=scenario.method
    )
    run = dict(
        initial_position=scenario.initial_position,
        duration=scenario.duration,
        control_period=1e-3,
        initial_torques=scenario.initial_torques,
        self_motion=scenario.initial_self_motion,
        limits=scenario.limits,
        input_delay=input_delay,
    )
    reference = simulate(plant, controller, **run)
    fast = simulate_torque_compiled(plant, controller, **run)
    assert (fast.status, fast.message) == (reference.status, reference.message)
    if reference.failure is not None:  # the same criterion and sample; its value rounds
        assert (fast.failure.criterion, fast.failure.time_s) == (
            reference.failure.criterion,
            reference.failure.time_s,
        )
        if reference.failure.value is not None:
            assert np.isclose(fast.failure.value, reference.failure.value, rtol=RTOL_LOOP, atol=0)
    assert fast.time.shape == reference.time.shape
    keep = slice(0, len(reference.time) - tail)
    # internal coordinates: differences of ~100 N wrenches, rounded relative to those
    scales = {"internal": np.max(np.abs(reference.wrenches[keep]))}
    for field in FIELDS:
        assert (
            _relative(getattr(fast, field)[keep], getattr(reference, field)[keep], scales.get(field, 0.0))
            <= RTOL_LOOP
        ), field
    assert not np.any(fast.torque_rate)  # a torque command: no torque rate
    return reference


@pytest.mark.parametrize("name", LAWS)
def test_compiled_torque_loop_matches_simulate(name):
    """The nominal line (1 s): every array, the status and the message; the torques reach
    the 150 N m limit, so the clip is exercised."""
    reference = _compare(name, _scenario())
    assert np.max(np.abs(reference.torque)) == 150.0


@pytest.mark.parametrize(
    ("name", "line", "what"),
    [
        ("algebraic_force", UNREACHABLE, "desired pose"),  # the reference refused
        ("leader_follower", UNREACHABLE, "diverged"),  # a run limit
        ("minimum_norm", STRETCHED, "non-finite"),  # the plant
    ],
    ids=["desired-unreachable", "divergence", "plant-non-finite"],
)
def test_failures_are_reported_like_simulate(name, line, what):
    """A failing run stops at the same sample, with the same status and message."""
    reference = _compare(name, _scenario(line), tail=FAILURE_TAIL)
    assert reference.status == "failed" and what in reference.message


def test_singular_law_is_reported_like_simulate():
    """The law's own singularity check (cond(A) over its limit: the reference's SVD
    decides at the suspect sample): on the line that leaves the left arm's reach cond(A)
    rises from 2.4 to ~50 before the reference refuses the path, so a cond_limit of 10
    makes the law refuse mid-run."""
    scenario = _scenario(UNREACHABLE)
    controller = dataclasses.replace(build_controller("minimum_norm", scenario), cond_limit=10.0)
    reference = _compare("minimum_norm", scenario, controller=controller)
    assert reference.status == "failed" and "A is singular" in reference.message
    assert 0.1 < reference.time[-1] < 0.3


def test_input_delay_of_a_period_and_a_half():
    """1.5 ms of delay at 1 ms: the queue of pending torque commands (the start torques
    held until the first arrives) and the split period."""
    _compare("leader_follower", _scenario(Line((0.5, 1.2), (0.6, 1.4), 0.5)), input_delay=1.5e-3)


def test_qps_have_no_graph_and_the_study_routes_the_rest():
    scenario = _scenario()
    plant = make_plant("reduced", scenario.mechanism, torque_limit=scenario.torque_limit)
    qp = build_controller("optimal_load", scenario)
    assert not compiles_torque_law(qp) and not compiles_torque_law(build_controller("paper", scenario))
    with pytest.raises(ParameterError, match="OptimalLoadController: the compiled torque loop"):
        CompiledTorqueLoop(plant, qp)
    for name in LAWS:
        assert compiles(Case(name, "circle", "timing", input_delay=2e-3))
        assert not compiles(Case(name, "circle", plant="mujoco"))
    assert not compiles(Case("optimal_load", "line"))


def test_a_failover_is_refused_not_ignored():
    """The torque loop has no failure switch (its baselines keep their law): a failover
    (CompiledClosedLoop's field, which this loop inherits) is one line at construction,
    before anything compiles."""
    from importlib import resources

    from closedchain.analysis.config import load_scenario

    failing = load_scenario(resources.files("closedchain") / "scenarios" / "paper_circle_actuator_loss.toml")
    _, failover = failing.build()
    scenario = _scenario()
    plant = make_plant("reduced", scenario.mechanism, torque_limit=scenario.torque_limit)
    with pytest.raises(ParameterError, match="failover = FailoverController: .*torque loop") as error:
        CompiledTorqueLoop(plant, build_controller("minimum_norm", scenario), failover=failover)
    assert len(str(error.value).splitlines()) == 1


def test_householder_least_norm_is_the_minimum_norm_solution():
    """x solves A x = b and lies in the row space of A (x = A^T y: the normality condition
    of the least-norm problem), for random full-row-rank A (m <= n)."""
    rng = np.random.default_rng(3)
    for m, n in ((1, 3), (2, 4), (3, 3), (3, 6)):
        a, b = rng.normal(size=(m, n)), rng.normal(size=m)
        sa, sb = ca.SX.sym("a", m, n), ca.SX.sym("b", m)
        x = np.ravel(ca.Function("f", [sa, sb], [householder_least_norm(sa, sb)])(a, b))
        np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-13)  # ~ cond(a) * 1e-16
        y = np.linalg.lstsq(a.T, x, rcond=None)[0]
        np.testing.assert_allclose(a.T @ y, x, rtol=0, atol=1e-13)
