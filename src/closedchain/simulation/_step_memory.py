"""The controller memory's update inside the compiled step (see :mod:`.compiled_step`):
the integrators (:mod:`closedchain.control.integral`'s rules), the mass estimator
(:func:`closedchain.control.adaptive.nlms_step`) and the inertial least squares
(:func:`closedchain.control.inertial.rls_step` on the regression of
:class:`~closedchain.control.inertial.InertialRegression`), with the skip rule of
:class:`~closedchain.control.augmented.AugmentedController`, on CasADi symbols."""

from __future__ import annotations

import dataclasses

import casadi as ca

from ..control.adaptive import nlms_step
from ..control.inertial import barycentric, estimate_in_use, rls_step
from ..control.integral import integral_update, torques_at_limit
from ._step_layout import StepLayout

__all__ = ["law_memory", "next_memory"]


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
        mass, inertia, com = estimate_in_use(x[layout.theta], controller.inertial_range,
                                             controller.com_radius)
        parts.append(ca.vertcat(mass, inertia) if com is None else barycentric(
            dataclasses.replace(controller.model.object, mass=mass, inertia=inertia, com=com)))
    return ca.vertcat(*parts)


def next_memory(controller, layout: StepLayout, x, tau, limits, period, out: dict) -> list:
    """The memory part of x_next (a list of SX pieces): from the law's outputs ``out``
    (xi used, xi_b, motion error e, z and dz/dphi at phi_hat, the measured state x) and
    the torque state tau (N m) against ``limits`` (N m), over ``period`` (s), as
    ``AugmentedController._next_memory``."""
    at_limit = torques_at_limit(tau, ca.DM(limits))
    saturated = ca.mmax(at_limit)
    pieces = []
    if layout.integral:
        pieces += [integral_update(out["xi"], out["error"], period, saturated=saturated,
                                   anti_windup=controller.integral.anti_windup,
                                   bumpless=out["xi_b"]),
                   ca.SX(1.0), saturated]
    if layout.adaptation:
        n3, n = layout.adaptation, layout.joints
        est = x[layout.estimator]
        estimate, estimate_then, started = est[0], est[1], est[2]
        rate_then, acc_then, reg_then = (est[3 + k * n3:3 + (k + 1) * n3] for k in range(3))
        limit_then = est[3 + 3 * n3:3 + 3 * n3 + n]
        third = controller.linearization.layout.third
        zs = out["z"]
        size = zs.shape[0] // 2
        z, dz = zs[0:size], zs[size:]
        rate, acc = (ca.vertcat(*[z[int(i)] for i in third[:, k]]) for k in (1, 2))
        regressor = ca.vertcat(*[dz[int(i)] for i in third[:, 2]])
        entered = ca.mmax(at_limit * (1 - limit_then)) > 0    # a torque reached its limit
        earlier = acc_then + reg_then * (estimate - estimate_then)
        low, high = controller.mass_range[1:]
        candidate = nlms_step(estimate, (rate - rate_then) / period, 0.5 * (acc + earlier),
                              0.5 * (regressor + reg_then), controller.adaptation.gain,
                              (1.0 / high, 1.0 / low))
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
    p, pose, n = layout.inertial, layout.pose, layout.joints
    memory = x[layout.least_squares]
    theta, covariance = memory[0:p], ca.reshape(memory[p:p + p * p], p, p)
    started = memory[p * (p + 1)]
    rest = p * (p + 1) + 1
    rate_then, state_then = memory[rest:rest + pose], memory[rest + pose:rest + pose + 3 * n]
    limit_then = memory[rest + pose + 3 * n:]
    regression = controller.inertial.functions[1]
    rate = regression(measured, ca.SX.zeros(pose))[0]
    mean = (rate - rate_then) / period
    _, rho_now, y_now = regression(measured, mean)
    _, rho_then, y_then = regression(state_then, mean)
    new_theta, new_covariance = rls_step(theta, covariance, 0.5 * (y_now + y_then),
                                         -0.5 * (rho_now + rho_then))
    entered = ca.mmax(at_limit * (1 - limit_then)) > 0    # a torque reached its limit
    update = ca.logic_and(started, ca.logic_not(entered))
    return [ca.if_else(update, new_theta, theta),
            ca.vec(ca.if_else(update, new_covariance, covariance)), ca.SX(1.0), rate,
            measured, at_limit]
