"""The CasADi graphs of :class:`~closedchain.control.inertial.InertialRegression` (private:
:mod:`closedchain.control.inertial` is the API, and its docstring the derivation): the
linearization at theta and the object's Newton-Euler regression, built from the model's own
functions with theta as symbols."""

from __future__ import annotations

import dataclasses

import casadi as ca

from ..model.closure import pose_from_joints, pose_rates_from_joints
from ..model.dynamics import object_residual
from ..model.mechanism import RigidObject
from .lie import io_linearize
from .outputs import ExtendedSystem


def inertial_functions(
    system: ExtendedSystem, count: int, first_moment: bool
) -> tuple[ca.Function, ca.Function]:
    """(linearize(x, theta) -> (Phi, drift, z), regression(x, a) -> (rate, rho0, Y)) of
    ``system`` (its object rigid) with theta's ``count`` entries as symbols: pi (m, m c,
    I_o) where ``first_moment``, else (m, I_c)."""
    from .inertial import barycentric, rigid_object

    mech = system.mechanism
    obj = mech.object
    assert isinstance(obj, RigidObject)  # InertialRegression refused a point object before
    theta = ca.SX.sym("theta", count)
    if first_moment:
        body = rigid_object(obj, theta)
    else:  # (the fields are typed as numbers; the model accepts CasADi symbols, RigidObject's doc)
        body = dataclasses.replace(obj, mass=theta[0], inertia=theta[1])  # type: ignore[arg-type]
    model = dataclasses.replace(mech, object=body)
    symbolic = ExtendedSystem(model, system.motion, system.internal_forces)
    x = ca.SX.sym("x", symbolic.layout.size)
    derived = io_linearize(*symbolic.dynamics(x), x)
    linearize = ca.Function(
        "inertial_linearization",
        [x, theta],
        [derived.Phi, derived.drift, derived.normal_coordinates],
        ["x", "theta"],
        ["Phi", "drift", "z"],
        {"cse": True},
    )
    layout = symbolic.layout
    q, q_dot, tau = x[layout.q], x[layout.q_dot], x[layout.tau]
    a = ca.SX.sym("a", model.object.pose_size)
    rate = ca.vertcat(*pose_rates_from_joints(model, q, q_dot, pose_from_joints(model, q)))
    residual = object_residual(model, q, q_dot, tau, a)
    regressor = ca.jacobian(residual, theta)
    if first_moment:  # rational graph, affine value: Y at pi_ref (docstring)
        reference = ca.DM(barycentric(obj))
        regressor = ca.substitute(regressor, theta, reference)
        at_zero = ca.substitute(residual, theta, reference) - ca.mtimes(regressor, reference)
    else:
        at_zero = ca.substitute(residual, theta, ca.SX.zeros(2))
    regression = ca.Function(
        "inertial_regression",
        [x, a],
        [rate, at_zero, regressor],
        ["x", "a"],
        ["rate", "rho0", "Y"],
        {"cse": True},
    )
    return linearize, regression
