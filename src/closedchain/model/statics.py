"""Static torques and the start configuration of a planar chain.

:func:`assemble` places the chain at an object pose: every arm's closed-form inverse
kinematics (:func:`.closure.arm_inverse_kinematics`) with its elbow sign, the
self-motion joints at given angles. :func:`static_torques` finds the torques that hold
the chain at rest there with given internal-wrench coordinates: at rest every
acceleration and the internal coordinates are affine in tau,

    [x_o''; t; q_self''] = S tau + s0,

so the torques solve ``S tau = [0; t_d; 0] - s0`` (the paper's ``[A; D] tau =
[-B(theta_L, 0); F_I]``, as :meth:`FiveBar.equilibrium_torques`). S is built column by
column from unit torques through :func:`.dynamics.chain_dynamics` (numeric, exact since
the map is affine).
"""

from __future__ import annotations

import numpy as np

import dataclasses

from .._types import Vector
from .._checks import as_vector, mass_scale_note
from ..errors import SingularConfigurationError
from .closure import Chart
from .dynamics import chain_dynamics
from .internal import internal_matrix
from ._ops import NUMPY, ops_for
from .mechanism import Mechanism

__all__ = ["STATIC_COND_LIMIT", "assemble", "static_system", "static_target", "static_torques"]

#: Largest condition number of S accepted (cf. FiveBar.equilibrium_torques).
STATIC_COND_LIMIT = 1e10


def assemble(mechanism: Mechanism, pose: Vector, self_motion=(), *, what: str = "initial pose"):
    """Place the chain with the object at a pose: every arm's closed-form inverse kinematics.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].
    self_motion : array_like, shape (n_self,)
        Self-motion joint angles (rad), in ``mechanism.self_motion`` order.
    what : str
        How the pose is named in error messages.

    Returns
    -------
    q : ndarray, shape (n_q,)
        Joint angles, rad.
    pose : ndarray, shape (pose_size,)
        The pose, as checked.

    Raises
    ------
    UnreachableError
        An arm cannot reach its grasp point (the message names the arm and the point).
    ShapeError
        ``pose`` or ``self_motion`` has the wrong size.
    """
    size = mechanism.object.pose_size
    pose = as_vector(pose, size, what)
    angles = as_vector(self_motion, len(mechanism.self_motion), "self_motion start")
    chart = Chart(mechanism)
    # an object chart takes the pose directly; an arm chart needs that arm solved first
    object_chart = Chart(_object_chart(mechanism)) if chart.arm is not None else chart
    q, _ = object_chart.configuration(np.concatenate([pose, angles]), what=what)
    return np.array(q, dtype=float), pose


def _object_chart(mechanism: Mechanism) -> Mechanism:
    import dataclasses

    return dataclasses.replace(mechanism, coordinates=None)


def static_system(mechanism: Mechanism, q: Vector, pose: Vector, definition):
    """The rest map ``[x_o''; t; q_self''] = S tau + s0`` at (q, pose), any back-end.

    CasADi differentiates the affine map, numpy evaluates it at unit torques (exact, the
    map being affine).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    q : array_like, shape (n_q,)
        Joint angles, rad.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].
    definition : InternalForces or str
        The internal-wrench coordinates (:class:`~.internal.InternalForces`).

    Returns
    -------
    S : ndarray, shape (n_q, n_q)
        Columns: the response to unit torques (m/s^2, rad/s^2 or N per N m).
    s0 : ndarray, shape (n_q,)
        The response at zero torque.
    """
    ops = ops_for(q, pose)
    n = mechanism.joint_count
    zero_q, zero_pose = ops.zeros(n), ops.zeros(mechanism.object.pose_size)
    matrix = internal_matrix(mechanism, definition, pose)
    motion_rows = [mechanism.joint_index(j) for j in mechanism.self_motion]

    def response(tau: Vector):
        motion = chain_dynamics(mechanism, q, zero_q, pose, zero_pose, tau)
        return ops.concat(
            [
                motion.pose_ddot,
                matrix @ ops.concat(list(motion.wrenches)),
                *[motion.q_ddot[k] for k in motion_rows],
            ]
        )

    if ops is NUMPY:
        offset = response(np.zeros(n))
        return np.column_stack([response(np.eye(n)[k]) - offset for k in range(n)]), offset
    import casadi as ca

    tau = ca.SX.sym("tau", n)
    value = response(tau)
    columns = ca.jacobian(value, tau)
    offset = ca.substitute(value, tau, ca.SX.zeros(n))
    return ca.substitute(columns, tau, ca.SX.zeros(n)), offset


def static_target(mechanism: Mechanism, internal: Vector):
    """The right side's target ``[0; t_d; 0]`` of :func:`static_system`, any back-end.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    internal : array_like, shape (n_int,)
        Internal-wrench set-point t_d, N [N m].

    Returns
    -------
    ndarray, shape (n_q,)
        Zero pose accelerations, t_d, zero self-motion accelerations.
    """
    ops = ops_for(internal)
    size = mechanism.object.pose_size
    rest = mechanism.joint_count - size - mechanism.internal_count
    return ops.concat([ops.zeros(size), internal, ops.zeros(rest)])


def static_torques(
    mechanism: Mechanism,
    q: Vector,
    pose: Vector,
    internal: Vector,
    definition,
    *,
    cond_limit: float = STATIC_COND_LIMIT,
) -> np.ndarray:
    """Torques holding the chain at rest at (q, pose) with given internal coordinates.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    q : array_like, shape (n_q,)
        Joint angles, rad.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].
    internal : array_like, shape (n_int,)
        Internal coordinates of ``definition``, N [N m].
    definition : InternalForces or str
        The internal-wrench coordinates.
    cond_limit : float
        Largest condition number of the static map accepted.

    Returns
    -------
    ndarray, shape (n_q,)
        Torques, N m (numeric).

    Raises
    ------
    SingularConfigurationError
        The static map is singular (cond over ``cond_limit``); names a mis-scaled mass.
    ShapeError
        An argument has the wrong size.
    """
    n = mechanism.joint_count
    q = as_vector(q, n, "q")
    pose = as_vector(pose, mechanism.object.pose_size, "pose")
    internal = as_vector(internal, mechanism.internal_count, "internal force set-point")
    columns, offset = static_system(mechanism, q, pose, definition)
    singular = np.linalg.svd(columns, compute_uv=False)
    cond = singular[0] / singular[-1] if singular[-1] > 0 else np.inf
    if not cond < cond_limit:
        size, count = mechanism.object.pose_size, mechanism.internal_count

        def at_mass(mass):
            model = dataclasses.replace(mechanism, object=dataclasses.replace(mechanism.object, mass=mass))
            return static_system(model, q, pose, definition)[0]

        note = (
            mass_scale_note(at_mass, float(mechanism.object.mass), cond_limit, split=(size, size + count))
            if np.all(np.isfinite(columns))
            else None
        )
        where = f"configuration theta = ({', '.join(f'{a:.6g}' for a in q)}) rad"
        raise SingularConfigurationError(
            f"{where}: cond of the static map = {cond:.3g}: {note}"
            if note
            else f"{where} is singular (cond of the static map = {cond:.3g}); no static torques exist"
        )
    return np.linalg.solve(columns, static_target(mechanism, internal) - offset)
