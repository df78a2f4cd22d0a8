"""Checks of a scenario before anything runs: the start, every sample of the desired
path (reach, the reference, cond(Phi) at rest), joint limits, the start's torques.

Split from :mod:`.scenario` (which re-exports the public checks): the run itself does
not need them, :func:`~.scenario.run_scenario` calls :func:`check_scenario` first.
"""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca
import numpy as np

from ..control.controller import DEFAULT_COND_LIMIT, condition_number, rank_loss
from ..errors import ParameterError, SingularConfigurationError, UnreachableError
from ..model.closure import Chart
from ..model.statics import assemble
from ..control.friction import FrictionSetpoint
from .friction import check_friction_path
from .scenario import Scenario

__all__ = [
    "check_joint_limits",
    "check_path",
    "check_scenario",
    "check_start",
    "check_start_torques",
    "unstack",
]


def _path_times(scenario: Scenario) -> np.ndarray:
    steps = int(round(scenario.duration / scenario.control_period))
    return np.linspace(0.0, steps * scenario.control_period, steps + 1)


def check_scenario(scenario: Scenario, *, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise before running if the start or any desired point is unreachable or singular.

    Every control sample of the desired path is checked: every arm reaches its grasp, the
    controller's reference exists (an arm whose joints are the motion outputs is not
    singular there), and cond(Phi) at rest (a property of the configuration) stays below
    ``cond_limit``. Messages name the time and the point.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    cond_limit : float
        The largest cond(Phi) at rest accepted.

    Raises
    ------
    UnreachableError
        An arm cannot reach its grasp at the start or at a sample of the path.
    SingularConfigurationError
        cond(Phi) at rest reaches ``cond_limit`` there, or the reference is singular.
    ParameterError
        A joint leaves its ``joint_limits``, or the friction or actuator-failure set-up
        does not fit the path.
    """
    controller = scenario.controller()
    check_start(scenario, scenario.initial_position, controller=controller, cond_limit=cond_limit)
    check_path(scenario, controller=controller, cond_limit=cond_limit)
    if isinstance(controller.force_setpoint, FrictionSetpoint):
        check_friction_path(controller.force_setpoint, _path_times(scenario))
    if scenario.actuator_failure is not None:  # the reduced outputs along the rest of it
        from .actuator_loss import failure_selection

        failure_selection(scenario)


def check_start(
    scenario: Scenario, position, *, controller=None, cond_limit: float = DEFAULT_COND_LIMIT
) -> None:
    """Raise if the start pose ``position`` is unreachable or singular at rest.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    position : array_like, shape (pose_size,)
        The start pose, m [, rad].
    controller : Controller, optional
        The scenario's controller (built if not given).
    cond_limit : float
        The largest cond(Phi) at rest accepted.

    Raises
    ------
    UnreachableError
        An arm cannot reach its grasp.
    SingularConfigurationError
        cond(Phi) at rest reaches ``cond_limit`` (the message names the mass where a
        nominal mass causes it).
    ParameterError
        A joint leaves its ``joint_limits``.
    """
    controller = controller or scenario.controller()
    q, pose = assemble(
        scenario.controller_model(), position, scenario.initial_self_motion, what="initial_position"
    )
    name = (
        "nominal_mass"
        if scenario.nominal_mass is not None and scenario.nominal_mass != scenario.mechanism.object.mass
        else "object_mass"
    )
    _check_conditioning(controller, q, pose, "initial_position", cond_limit, name)
    check_joint_limits(scenario.mechanism, q)


def check_start_torques(scenario: Scenario) -> None:
    """Raise if the start torques (``initial_torques``, on the plant's model) exceed the
    torque limit: the check :func:`~closedchain.simulation.simulate` makes when a run
    starts, made before one is built (the CLI's one line before any progress bar).

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Raises
    ------
    ParameterError
        A start torque exceeds the torque limit (or the initial torques have the wrong
        size).
    """
    from types import SimpleNamespace

    from ..simulation.simulate import start_state

    plant = SimpleNamespace(model=scenario.mechanism, torque_limit=scenario.torque_limit)
    start_state(
        plant,
        scenario.controller(),
        scenario.initial_position,
        self_motion=scenario.initial_self_motion,
        initial_torques=scenario.initial_torques,
    )


def check_path(scenario: Scenario, *, controller=None, cond_limit: float = DEFAULT_COND_LIMIT) -> None:
    """Raise if a desired pose at a control sample is unreachable or singular at rest.

    Every sample is screened at once (:func:`_rest_function` mapped over the path: the
    closure and Phi at rest, then a stacked SVD); the first sample it flags is checked
    again one at a time, whose error (naming the arm, the point and the time) is raised.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    controller : Controller, optional
        The scenario's controller (built if not given).
    cond_limit : float
        The largest cond(Phi) at rest accepted.

    Raises
    ------
    UnreachableError
        An arm cannot reach its grasp at a sample.
    SingularConfigurationError
        cond(Phi) at rest, or the motion arm's reference, is singular at a sample.
    ParameterError
        A joint leaves its ``joint_limits`` along the path.
    """
    controller = controller or scenario.controller()
    model = controller.system.mechanism
    size = model.object.pose_size
    setpoint = controller.reference.self_motion_setpoint
    times = _path_times(scenario)
    poses = np.array([scenario.trajectory.sample(t).pose_jet(size)[0] for t in times])
    angles = (
        np.array([np.asarray(setpoint(t))[0] for t in times])
        if setpoint is not None
        else np.zeros((len(times), 0))
    )
    q, phi = _rest_function(controller).map(len(times))(poses.T, angles.T)
    q = np.asarray(q).T
    phi = unstack(phi, len(times))
    finite = np.isfinite(q).all(axis=1) & np.isfinite(phi).all(axis=(1, 2))
    cond = np.full(len(times), np.inf)
    cond[finite] = np.linalg.cond(phi[finite])
    flagged = np.flatnonzero(~(cond < 0.5 * cond_limit))
    for k in flagged:
        _check_sample(scenario, controller, times[k], poses[k], angles[k], cond_limit)
    check_joint_limits(model, q, times)
    if controller.system.motion != "object":  # the motion arm's own reference
        for t in times[np.flatnonzero(_reference_suspects(controller, times, cond_limit))]:
            _check_sample(scenario, controller, t, None, None, cond_limit)


def check_joint_limits(mechanism, q, times=None) -> None:
    """Raise ParameterError at the first configuration (rows of q (n, n_q), rad) where a joint
    leaves its ``joint_limits`` (angles compared modulo 2 pi, wrapped to (-pi, pi]).

    Parameters
    ----------
    mechanism : Mechanism
        The chain (its arms' ``joint_limits``, rad).
    q : array_like, shape (n, n_q)
        Joint angles, rad (one configuration (n_q,) too).
    times : array_like, shape (n,), optional
        The rows' times, s, for the message (None: the start).

    Raises
    ------
    ParameterError
        The first joint outside its limits (names it, its angle, the limits and the time).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    for arm in mechanism.arms:
        if arm.joint_limits is None:
            continue
        sl = mechanism.joint_slice(arm.name)
        angles = np.angle(np.exp(1j * q[:, sl]))
        low, high = np.array(arm.joint_limits).T
        outside = (angles < low) | (angles > high)
        if outside.any():
            k, j = np.argwhere(outside)[0]
            when = "at the start" if times is None else f"at t = {times[k]:.6g} s"
            raise ParameterError(
                f"desired path {when}: joint {arm.name}.{j + 1} = {angles[k, j]:.6g} rad "
                f"leaves its joint_limits [{low[j]:.6g}, {high[j]:.6g}] rad"
            )


def _check_sample(scenario, controller, t, pose, angles, cond_limit) -> None:
    """The one-sample check of the desired path at t (raises with the reference's message)."""
    model = controller.system.mechanism
    try:
        if pose is not None:
            q, pose = assemble(model, pose, angles, what="desired pose")
        controller.reference.sample(t)
    except UnreachableError as error:
        raise UnreachableError(f"desired path at t = {t:.6g} s: {error}") from None
    except SingularConfigurationError as error:
        raise SingularConfigurationError(f"desired path at t = {t:.6g} s: {error}") from None
    if pose is not None:
        _check_conditioning(controller, q, pose, f"desired path at t = {t:.6g} s", cond_limit)


def unstack(mapped, count: int) -> np.ndarray:
    """(count, r, c): the matrices of a CasADi ``map`` output (r, count c), which stacks its
    calls' (r, c) results side by side ([M_0, M_1, ...]: column k c + j is M_k[:, j]).

    Parameters
    ----------
    mapped : array_like, shape (r, count c)
        The map's output.
    count : int
        The number of calls.

    Returns
    -------
    ndarray, shape (count, r, c)
        Item k: the k-th call's matrix.
    """
    mapped = np.asarray(mapped, dtype=float)
    return mapped.reshape(mapped.shape[0], count, -1).transpose(1, 0, 2)


@functools.lru_cache(maxsize=64)
def _rest_function(controller) -> ca.Function:
    """``rest(pose, self_motion) -> (q, Phi at rest)`` of the controller's model: the closure
    by the object chart (every arm's closed-form inverse kinematics) and the decoupling
    matrix at zero rates and torques (at rest it depends on the configuration only)."""
    model = controller.system.mechanism
    pose = ca.SX.sym("pose", model.object.pose_size)
    angles = ca.SX.sym("self_motion", len(model.self_motion))
    chart = Chart(dataclasses.replace(model, coordinates=None))
    q, _ = chart.configuration(ca.vertcat(pose, angles))
    q = ca.vertcat(*q)
    n = model.joint_count
    symbolic = controller.linearization.symbolic
    phi = ca.Function("phi", [symbolic.x], [symbolic.Phi])(ca.vertcat(q, ca.SX.zeros(2 * n)))
    return ca.Function("rest", [pose, angles], [q, ca.densify(phi)])


def _reference_suspects(controller, times, cond_limit) -> np.ndarray:
    """Samples whose arm-joint reference is not finite or near singular (a cheap screen)."""
    from ..control.reference import arm_reference_function

    model = controller.system.mechanism
    size = model.object.pose_size
    jets = np.array([controller.trajectory.sample(t).pose_jet(size).ravel() for t in times])
    rows, jacobian = arm_reference_function(model, controller.system.motion).map(len(times))(jets.T)
    rows, jacobian = np.asarray(rows), np.asarray(jacobian)
    stacked = unstack(jacobian, len(times))
    finite = np.isfinite(unstack(rows, len(times))).all(axis=(1, 2)) & np.isfinite(stacked).all(axis=(1, 2))
    cond = np.full(len(times), np.inf)
    cond[finite] = np.linalg.cond(stacked[finite])
    return ~(cond < 0.5 * cond_limit)


def _check_conditioning(
    controller, q, pose, what: str, cond_limit: float, mass_name: str = "object_mass"
) -> None:
    n = len(q)
    state = np.concatenate([q, np.zeros(n), np.zeros(n)])
    phi = controller.linearization.Phi(state)
    cond = condition_number(phi)
    if not cond < cond_limit:
        names = [c.name for c in controller.system.channels]
        where = f"{what} ({', '.join(f'{v:.6g}' for v in pose)}) {'m' if len(pose) == 2 else 'm, rad'}"
        angles = f"theta = ({', '.join(f'{a:.6g}' for a in q)}) rad"
        note = controller.mass_note(state, name=mass_name)
        if note:
            raise SingularConfigurationError(
                f"{where}: cond(Phi) = {cond:.3g} > {cond_limit:.3g} at {angles}: {note}"
            )
        raise SingularConfigurationError(
            f"{where} is a singular configuration: {angles}, cond(Phi) = {cond:.3g} > "
            f"{cond_limit:.3g} (an arm is stretched or folded; outputs losing rank: "
            f"{', '.join(rank_loss(phi, names))})"
        )
