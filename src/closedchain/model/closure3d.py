"""The 3-D closed chain's kinematics: the object's pose and twist from the joints, the
grasp frames, the closure errors (CasADi graphs; numpy in, numpy out).

**State and chart.** The chain's state is the joint vector q (n,) and its rate q_dot
(n,), as in the planar model: the object has no coordinates of its own; its pose follows
from the *anchor* grasp, and the other grasps are closure constraints
(:func:`closure_errors_3d`), invariant under the dynamics. The anchor is

* the first rigid grasp, k: ``R_o = R_tip,k R_g,k^T``, ``p_o = p_tip,k - R_o r_k``
  (r_k, R_g,k: the grasp frame in object coordinates) - exact, no chart singularity;
* with point grasps only, the first three: the orthonormal frame of their triangle
  (u1 along P1 - P0, n along u1 x (P2 - P0), u2 = n x u1) in the world, F_w, and in the
  object, F_b: ``R_o = F_w F_b^T``, ``p_o = P0 - R_o r_0``. Singular only when the three
  grasp points are collinear (refused at construction: the grasp matrix loses rank).

The rotation is kept as a matrix (no Euler angles: the model has no chart singularity;
the controller's orientation error chart is step 3's choice). The object's twist is
``(v_c, w)``: the velocity of its centre of mass and its angular velocity, both world
frame (m/s, rad/s); from the anchor's tip twist ``J_k q_dot_k`` (rigid) or from the three
points' velocities (:func:`_spin`, exact for closure-consistent rates).
"""

from __future__ import annotations

import functools
from typing import Callable

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector
from . import urdf as _urdf
from ._ops import is_symbolic
from ._closure3d_records import ObjectState3D, TipTerms
from ._rigid3d import _spin, _triangle
from .mechanism3d import GraspKind3D, Mechanism3D

__all__ = [
    "ObjectState3D",
    "closure_errors_3d",
    "closure_rate_errors_3d",
    "object_state_3d",
    "tip_terms",
    "vee",
]


def vee(matrix: Vector):
    """The vector of the skew-symmetric part of a matrix:
    ``vee(S) = (S_32 - S_23, S_13 - S_31, S_21 - S_12) / 2``.

    Parameters
    ----------
    matrix : casadi.SX or ndarray, shape (3, 3)
        Any 3 x 3 matrix.

    Returns
    -------
    casadi.SX, shape (3, 1)
        (a DM for numeric input).
    """
    return 0.5 * ca.vertcat(
        matrix[2, 1] - matrix[1, 2], matrix[0, 2] - matrix[2, 0], matrix[1, 0] - matrix[0, 1]
    )


def tip_terms(mechanism: Mechanism3D, q: Vector, q_dot: Vector = None) -> list[TipTerms]:
    """Per arm, its :class:`TipTerms` from the arm's own graphs (:mod:`.urdf`).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q, q_dot : casadi.SX, shape (n_q, 1)
        The whole chain's joints (rad or m) and rates (optional).

    Returns
    -------
    list of TipTerms
        In arm order.
    """
    out = []
    for arm in mechanism.arms:
        sl = mechanism.joint_slice(arm.name)
        rates = None if q_dot is None else q_dot[sl]
        out.append(TipTerms(*_urdf._tip(arm, q[sl], rates)))
    return out


def _anchor(mechanism: Mechanism3D) -> int | None:
    """Index of the first rigid grasp, None when every grasp is a point."""
    for k, grasp in enumerate(mechanism.grasps):
        if grasp.kind is GraspKind3D.RIGID:
            return k
    return None


def _object_state(mechanism: Mechanism3D, q: Vector, q_dot: Vector, tips) -> ObjectState3D:
    """The chart of the module docstring, on CasADi columns."""
    grasps, body = mechanism.grasps, mechanism.object
    com = ca.DM(body.com)
    k = _anchor(mechanism)
    if k is not None:
        tip, grasp = tips[k], grasps[k]
        rotation = tip.rotation @ ca.DM(grasp.rotation).T
        position = tip.position - rotation @ ca.DM(grasp.position)
    else:
        points = [t.position for t in tips[:3]]
        local = [ca.DM(g.position) for g in grasps[:3]]
        rotation = _triangle(points) @ _triangle(local).T
        position = points[0] - rotation @ local[0]
    centre = position + rotation @ com
    if q_dot is None:
        return ObjectState3D(position, rotation, centre)
    if k is not None:
        sl = mechanism.joint_slice(mechanism.arms[k].name)
        twist = tips[k].jacobian @ q_dot[sl]
        omega, reference = twist[3:], twist[:3]
        point = tips[k].position
    else:
        rates = [
            t.jacobian[:3, :] @ q_dot[mechanism.joint_slice(a.name)] for a, t in zip(mechanism.arms[:3], tips)
        ]
        omega = _spin(points, rates)
        reference, point = rates[0], points[0]
    velocity = reference + ca.cross(omega, centre - point)
    return ObjectState3D(position, rotation, centre, velocity, omega)


def grasp_twists(mechanism: Mechanism3D, state: ObjectState3D) -> list:
    """Per grasp, the grasp frame's twist carried by the object.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    state : ObjectState3D
        With rates (CasADi).

    Returns
    -------
    list of casadi.SX
        Per grasp (c, 1): the grasp point's velocity (m/s) [, the angular velocity (rad/s)],
        world frame.
    """
    out = []
    for grasp in mechanism.grasps:
        arm_point = state.position + state.rotation @ ca.DM(grasp.position)
        linear = state.velocity + ca.cross(state.angular_velocity, arm_point - state.com)
        out.append(linear if grasp.kind is GraspKind3D.POINT else ca.vertcat(linear, state.angular_velocity))
    return out


def _closure(mechanism: Mechanism3D, state: ObjectState3D, tips):
    """Stacked pose mismatches (n_c, 1) (see :func:`closure_errors_3d`)."""
    errors = []
    for grasp, tip in zip(mechanism.grasps, tips):
        errors.append(tip.position - state.position - state.rotation @ ca.DM(grasp.position))
        if grasp.kind is GraspKind3D.RIGID:
            target = state.rotation @ ca.DM(grasp.rotation)
            errors.append(vee(tip.rotation @ target.T))
    return ca.vertcat(*errors)


def _closure_rates(mechanism: Mechanism3D, q_dot: Vector, state: ObjectState3D, tips):
    """Stacked twist mismatches (n_c, 1) (see :func:`closure_rate_errors_3d`)."""
    errors = []
    for arm, grasp, tip, target in zip(
        mechanism.arms, mechanism.grasps, tips, grasp_twists(mechanism, state)
    ):
        jacobian = tip.jacobian[: grasp.kind.constraints, :]
        errors.append(jacobian @ q_dot[mechanism.joint_slice(arm.name)] - target)
    return ca.vertcat(*errors)


# ------------------------------------------------------------------ numeric evaluation


@functools.lru_cache(maxsize=64)
def function_3d(mechanism: Mechanism3D, quantity: str) -> ca.Function:
    """The SX function of one quantity of :data:`QUANTITIES` (built once per mechanism).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    quantity : str
        "pose", "state", "closure" or "closure_rate".

    Returns
    -------
    casadi.Function
        Inputs: the quantity's joint vectors (n_q,).
    """
    inputs, build = QUANTITIES[quantity]
    n = mechanism.joint_count
    symbols = [ca.SX.sym(name, n) for name in inputs]
    outputs = build(mechanism, *symbols)
    return ca.Function(quantity, symbols, list(outputs))


def evaluate_3d(mechanism: Mechanism3D, quantity: str, args: dict) -> list:
    """Check numeric joint vectors by name and evaluate ``quantity``.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    quantity : str
        A key of :data:`QUANTITIES`.
    args : dict
        Input name -> array (n_q,).

    Returns
    -------
    list of ndarray
        Vectors (k,) and matrices (r, c).

    Raises
    ------
    ShapeError
        A vector of the wrong size.
    """
    n = mechanism.joint_count
    values = [as_vector(args[name], n, name) for name in QUANTITIES[quantity][0]]
    result = function_3d(mechanism, quantity)(*values)
    result = [result] if isinstance(result, ca.DM) else result
    arrays = [np.array(value.full()) for value in result]
    return [a[:, 0] if a.shape[1] == 1 else a for a in arrays]


def check_symbolic(mechanism: Mechanism3D, values: dict) -> None:
    """Symbolic joint vectors must have n_q entries.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    values : dict
        Name -> CasADi vector.

    Raises
    ------
    ShapeError
        One line naming the vector and its shape.
    """
    from ..errors import ShapeError

    n = mechanism.joint_count
    for name, value in values.items():
        if value.shape not in ((n, 1), (1, n)):
            raise ShapeError(f"{name}: expected {n} entries, got shape {value.shape}")


def _state_outputs(mechanism, q: Vector, q_dot: Vector = None):
    state = _object_state(mechanism, q, q_dot, tip_terms(mechanism, q, q_dot))
    return tuple(x for x in state if x is not None)


def _closure_outputs(mechanism, q: Vector):
    tips = tip_terms(mechanism, q)
    return (_closure(mechanism, _object_state(mechanism, q, None, tips), tips),)


def _rate_outputs(mechanism, q: Vector, q_dot: Vector):
    tips = tip_terms(mechanism, q, None)
    state = _object_state(mechanism, q, q_dot, tips)
    return (_closure_rates(mechanism, q_dot, state, tips),)


#: quantity -> (input names, builder on SX columns).
QUANTITIES: dict[str, tuple[tuple[str, ...], Callable[..., tuple]]] = {
    "pose": (("q",), _state_outputs),
    "state": (("q", "q_dot"), _state_outputs),
    "closure": (("q",), _closure_outputs),
    "closure_rate": (("q", "q_dot"), _rate_outputs),
}


def _dispatch(mechanism, quantity, args):
    symbolic = [v for v in args.values() if is_symbolic(v)]
    if symbolic:
        check_symbolic(mechanism, args)
        columns = [
            ca.vec(v) if is_symbolic(v) else ca.DM(as_vector(v, mechanism.joint_count, k))
            for k, v in args.items()
        ]
        return list(QUANTITIES[quantity][1](mechanism, *columns))
    return evaluate_3d(mechanism, quantity, args)


def object_state_3d(mechanism: Mechanism3D, q: Vector, q_dot: Vector = None) -> ObjectState3D:
    """The object's pose (and with ``q_dot`` its twist) by the chart of the module docstring.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q : array_like, shape (n_q,)
        Joints, rad or m; numpy or CasADi.
    q_dot : array_like, shape (n_q,), optional
        Rates, rad/s or m/s.

    Returns
    -------
    ObjectState3D
        numpy or CasADi, as given.

    Raises
    ------
    ShapeError
        A vector of the wrong size.
    """
    if q_dot is None:
        return ObjectState3D(*_dispatch(mechanism, "pose", {"q": q}))
    return ObjectState3D(*_dispatch(mechanism, "state", {"q": q, "q_dot": q_dot}))


def closure_errors_3d(mechanism: Mechanism3D, q: Vector):
    """The grasps' pose mismatches, stacked in grasp order.

    Per grasp the tip point minus the grasp point (3,) m, world frame, and for a rigid grasp
    the orientation error ``vee(R_tip R_g^T)`` (3,) (its skew part: sin of the angle times
    the axis that turns the grasp frame onto the tip frame, world frame). Zero on the
    closure; the anchor grasp's entries are zero by construction of the chart.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q : array_like, shape (n_q,)
        Joints, rad or m; numpy or CasADi.

    Returns
    -------
    ndarray, shape (n_c,)
        m (and the dimensionless sines).
    """
    return _dispatch(mechanism, "closure", {"q": q})[0]


def closure_rate_errors_3d(mechanism: Mechanism3D, q: Vector, q_dot: Vector):
    """The grasps' twist mismatches: per grasp ``J_i q_dot_i`` (its first c rows) minus the
    grasp frame's twist carried by the object. Zero for closure-consistent rates.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    q, q_dot : array_like, shape (n_q,)
        Joints (rad or m) and rates (rad/s or m/s); numpy or CasADi.

    Returns
    -------
    ndarray, shape (n_c,)
        m/s [, rad/s], world frame.
    """
    return _dispatch(mechanism, "closure_rate", {"q": q, "q_dot": q_dot})[0]
