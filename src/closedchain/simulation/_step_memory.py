"""The controller memory's update inside the compiled step (see :mod:`.compiled_step`):
the integrators (:mod:`closedchain.control.integral`'s rules), the mass estimator
(:func:`closedchain.control.adaptive.nlms_step`) and the inertial least squares
(:func:`closedchain.control.inertial.rls_step` on the regression of
:class:`~closedchain.control.inertial.InertialRegression`), with the skip rule of
:class:`~closedchain.control.augmented.AugmentedController`, on CasADi symbols; and the
memories a compiled run's states hold, as the reference's
:attr:`~.result.SimulationResult.controller_memory` (:func:`step_memories`)."""

from __future__ import annotations

import dataclasses

import casadi as ca

from ..control.adaptive import nlms_step
from ..control.augmented import ControllerMemory
from ..control.inertial import barycentric, estimate_in_use, rls_step
from ..control.integral import integral_update, torques_at_limit
from ._step_layout import StepLayout

__all__ = ["law_memory", "next_memory", "step_memories"]


def law_memory(controller, layout: StepLayout, x) -> ca.SX:
    """The memory law's ``memory`` input at the step's state x: [xi, started, saturated]
    (integral action), then [phi_hat] (the mass estimator) or the theta the least squares'
    law linearizes with: its raw estimate's :func:`~closedchain.control.inertial.
    estimate_in_use` (clipped), as (m, I_c) or, with the first moment, as pi of the object
    it describes (:func:`~closedchain.control.inertial.barycentric`), as the numpy law."""
    parts = [x[layout.xi], x[layout.memory]]
    if layout.adaptation:
        parts.append(x[layout.estimator.start])
    if layout.inertial:
        parts.append(ca.vertcat(*theta_in_use(controller, x[layout.theta])[0]))
    return ca.vertcat(*parts)


def theta_in_use(controller, theta) -> tuple:
    """(the theta the least squares' law linearizes with, (m kg, I_c kg m^2, com (2,) m or
    None) in use) of the raw estimate ``theta`` (p,): numbers or a CasADi SX column (the
    same :func:`~closedchain.control.inertial.estimate_in_use` clips; with the first moment
    pi of the object the clipped estimate describes, :func:`~closedchain.control.inertial.
    barycentric`), as the numpy law's ``_in_use``."""
    mass, inertia, com = estimate_in_use(theta, controller.inertial_range, controller.com_radius)
    if com is None:
        return [mass, inertia], (mass, inertia, None)
    pi = barycentric(dataclasses.replace(controller.model.object, mass=mass, inertia=inertia, com=com))
    return [pi[i] for i in range(4)], (mass, inertia, com)


def next_memory(controller, layout: StepLayout, x, tau, limits, period, out: dict) -> list:
    """The memory part of x_next (a list of SX pieces): from the law's outputs ``out``
    (xi used, xi_b, motion error e, z and dz/dphi at phi_hat, the measured state x) and
    the torque state tau (N m) against ``limits`` (N m), over ``period`` (s), as
    ``AugmentedController._next_memory``."""
    at_limit = torques_at_limit(tau, ca.DM(limits))
    saturated = ca.mmax(at_limit)
    pieces = []
    if layout.integral:
        pieces += [
            integral_update(
                out["xi"],
                out["error"],
                period,
                saturated=saturated,
                anti_windup=controller.integral.anti_windup,
                bumpless=out["xi_b"],
            ),
            ca.SX(1.0),
            saturated,
        ]
    if layout.adaptation:
        n3, n = layout.adaptation, layout.joints
        est = x[layout.estimator]
        estimate, estimate_then, started = est[0], est[1], est[2]
        rate_then, acc_then, reg_then = (est[3 + k * n3 : 3 + (k + 1) * n3] for k in range(3))
        limit_then = est[3 + 3 * n3 : 3 + 3 * n3 + n]
        third = controller.linearization.layout.third
        zs = out["z"]
        size = zs.shape[0] // 2
        z, dz = zs[0:size], zs[size:]
        rate, acc = (ca.vertcat(*[z[int(i)] for i in third[:, k]]) for k in (1, 2))
        regressor = ca.vertcat(*[dz[int(i)] for i in third[:, 2]])
        entered = ca.mmax(at_limit * (1 - limit_then)) > 0  # a torque reached its limit
        earlier = acc_then + reg_then * (estimate - estimate_then)
        low, high = controller.mass_range[1:]
        candidate = nlms_step(
            estimate,
            (rate - rate_then) / period,
            0.5 * (acc + earlier),
            0.5 * (regressor + reg_then),
            controller.adaptation.gain,
            (1.0 / high, 1.0 / low),
        )
        updated = ca.if_else(ca.logic_and(started, ca.logic_not(entered)), candidate, estimate)
        pieces += [updated, estimate, ca.SX(1.0), rate, acc, regressor, at_limit]
    if layout.inertial:
        pieces += _least_squares(controller, layout, x, at_limit, period, out["measured"])
    return pieces


def _least_squares(controller, layout: StepLayout, x, at_limit, period, measured) -> list:
    """The least squares' memory after the sample at the measured state (as
    ``AugmentedController._inertial_update``): the regression averaged over both ends of
    the period at the measured mean pose acceleration, skipped at the first sample and
    where a torque entered its limit."""
    p, pose = layout.inertial, layout.pose
    theta, covariance = x[layout.theta], ca.reshape(x[layout.covariance], p, p)
    started = x[layout.least_squares_started]
    rate_then, state_then = x[layout.least_squares_rate], x[layout.least_squares_state]
    limit_then = x[layout.least_squares_at_limit]
    regression = controller.inertial.functions[1]
    rate = regression(measured, ca.SX.zeros(pose))[0]
    mean = (rate - rate_then) / period
    _, rho_now, y_now = regression(measured, mean)
    _, rho_then, y_then = regression(state_then, mean)
    new_theta, new_covariance = rls_step(
        theta, covariance, 0.5 * (y_now + y_then), -0.5 * (rho_now + rho_then)
    )
    entered = ca.mmax(at_limit * (1 - limit_then)) > 0  # a torque reached its limit
    update = ca.logic_and(started, ca.logic_not(entered))
    return [
        ca.if_else(update, new_theta, theta),
        ca.vec(ca.if_else(update, new_covariance, covariance)),
        ca.SX(1.0),
        rate,
        measured,
        at_limit,
    ]


def step_memories(controller, layout: StepLayout, states, after, torque_limit, period: float) -> tuple:
    """Per sample k, the :class:`~closedchain.control.augmented.ControllerMemory` after its
    update, read from the step's state: ``states`` (n, state) x at each sample and ``after``
    (n, state) the state one period later (its xi, phi_hat and the estimator's previous
    sample: what :func:`next_memory` wrote); ``at_limit`` from the torque state at k
    against ``torque_limit`` (N m), as the numpy law computes it; ``period`` s. Empty for
    a layout without memory (the reference's run of a controller without one)."""
    if not (layout.integral or layout.adaptation or layout.inertial):
        return ()
    start = controller.initial_memory(torque_limit=torque_limit, control_period=period)
    n3, limit = layout.adaptation, start.torque_limit
    at_limit = torques_at_limit(states[:, layout.tau], limit)  # (n, n_q)
    xi = after[:, layout.xi].copy() if layout.integral else None
    est = after[:, layout.estimator].copy() if n3 else None
    rows = []
    for k in range(len(states)):  # the constructor: dataclasses.replace costs ~10x more
        estimator = (
            {}
            if est is None
            else dict(
                inverse_mass=float(est[k, 0]),
                inverse_mass_then=float(est[k, 1]),
                rate=est[k, 3 : 3 + n3],
                acceleration=est[k, 3 + n3 : 3 + 2 * n3],
                regressor=est[k, 3 + 2 * n3 : 3 + 3 * n3],
            )
        )
        if layout.inertial:  # the raw estimate and P after the sample, and what is used
            theta = after[k, layout.theta]
            mass, inertia, com = theta_in_use(controller, theta)[1]
            estimator.update(
                parameters=theta.copy(),
                covariance=after[k, layout.covariance].reshape(layout.inertial, layout.inertial, order="F"),
                inverse_mass=1.0 / float(mass),
                inertia=float(inertia),
                com=com,
                rate=after[k, layout.least_squares_rate].copy(),
                state=after[k, layout.least_squares_state].copy(),
            )
        rows.append(
            ControllerMemory(
                **{
                    "integral": start.integral if xi is None else xi[k],
                    "inverse_mass": start.inverse_mass,
                    "torque_limit": limit,
                    "control_period": start.control_period,
                    "at_limit": at_limit[k],
                    **estimator,
                }
            )
        )
    return tuple(rows)
