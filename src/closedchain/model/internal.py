"""The grasp matrix and the coordinates of the internal (squeezing) wrenches.

The grasp wrenches stacked grasp by grasp, ``w = (w_1, ..., w_N)`` (n_c,), act on the
object through the grasp matrix G (pose size x n_c): the generalized force is ``G w``
(:func:`grasp_matrix`; per grasp the transpose of ``d target / d x_o`` of
:func:`.planar.grasp_point_terms`). Wrenches in the null space of G squeeze the object
without moving it: the internal wrenches, n_c - pose size of them. Their coordinates
``t = E(x_o) w`` (:func:`internal_matrix`) depend on a chosen basis; two are offered,
:class:`InternalForces`:

``paper``
    Differences of consecutive grasp wrenches, ``t = (w_1 - w_2, w_2 - w_3, ...)``: for
    two pins on a point object exactly the paper's interaction force ``F_I = F1 - F2``
    (eq. (5)), in N. It needs grasps of one kind whose differences count the internal
    wrenches (pins on a point object, rigid grasps on a rigid one). Physically, for a
    point object ``F1 - F2`` is twice the squeeze (with equal shares of the load it is
    all squeeze); with separated rigid grasps the difference also carries the part of
    the load that the grasps share unequally.

``virtual_linkage`` (Williams & Khatib, "The virtual linkage", IROS 1993)
    The object is replaced by a triangulated linkage of virtual members between the
    grasp points ((0,1) for two grasps, a triangle for three, each further point tied
    to the two before it: 2N - 3 members). A member's *tension* (N) is positive when the
    arms pull its ends apart and negative when they squeeze; the tensions are the
    least-squares member forces of the grasp forces, ``t = (N_f^T N_f)^-1 N_f^T f``
    (N_f: the member patterns, unit forces -e at one end and +e at the other), so a pure
    squeeze along a member reads exactly. Each rigid grasp adds its *internal moment*
    (N m): the grasp's moment itself, so with zero internal coordinates the load is
    carried by forces alone. Needs distinct grasp points (a rigid object).

Both definitions are injective on the null space of G, so ``[G; E]`` is invertible and
:func:`internal_basis` gives the internal wrench of any coordinates t.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from .._types import Vector
from ..errors import ParameterError
from ._ops import NUMPY, ops_for
from .mechanism import GraspKind, Mechanism, PointObject
from .planar import grasp_point_terms, rotate

__all__ = [
    "InternalForces",
    "check_internal_definition",
    "grasp_matrix",
    "internal_basis",
    "internal_matrix",
    "internal_names",
    "members",
    "wrench_map",
]


class InternalForces(str, Enum):
    """Choice of internal-wrench coordinates (see the module docstring)."""

    PAPER = "paper"
    VIRTUAL_LINKAGE = "virtual_linkage"


def members(count: int) -> list[tuple[int, int]]:
    """The virtual linkage's members between grasp points.

    Parameters
    ----------
    count : int
        Number of grasp points (>= 2).

    Returns
    -------
    list of tuple of int
        2 count - 3 pairs (i, j) of 0-based grasp indices: (0, 1), then each further point
        tied to the two before it.
    """
    pairs = [(0, 1)]
    for k in range(2, count):
        pairs += [(k - 2, k), (k - 1, k)] if k > 2 else [(1, 2), (0, 2)]
    return pairs


def check_internal_definition(mechanism: Mechanism, definition) -> "InternalForces":
    """Check that an internal-force definition applies to a mechanism.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    definition : InternalForces or str
        ``"paper"`` or ``"virtual_linkage"``.

    Returns
    -------
    InternalForces
        The definition as an enum member.

    Raises
    ------
    ParameterError
        An unknown name, or a definition that does not fit the chain (says why and which
        one to use).
    """
    try:
        definition = InternalForces(definition)
    except ValueError:
        raise ParameterError(
            f"internal_forces = {definition!r}: expected one of "
            f"{', '.join(repr(d.value) for d in InternalForces)}"
        ) from None
    grasps = mechanism.grasps
    if definition is InternalForces.PAPER:
        kinds = {g.kind for g in grasps}
        width = grasps[0].kind.constraints
        if len(grasps) < 2 or len(kinds) != 1 or width * (len(grasps) - 1) != mechanism.internal_count:
            raise ParameterError(
                "internal_forces = 'paper': the differences of consecutive grasp wrenches "
                f"count {width * (len(grasps) - 1)}, but this chain has "
                f"{mechanism.internal_count} internal wrench coordinates (it needs grasps of "
                "one kind: pins on a point object or rigid grasps on a rigid one); use "
                "'virtual_linkage'"
            )
    else:
        points = [g.point for g in grasps]
        if isinstance(mechanism.object, PointObject) or len(set(points)) != len(points):
            raise ParameterError(
                "internal_forces = 'virtual_linkage': it needs distinct grasp points on a "
                f"rigid object (got "
                f"{'a point object' if isinstance(mechanism.object, PointObject) else points}); "
                "use 'paper'"
            )
    return definition


def internal_names(mechanism: Mechanism, definition) -> tuple[str, ...]:
    """Names of the internal coordinates (forces N, moments N m).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    definition : InternalForces or str
        The internal-wrench coordinates.

    Returns
    -------
    tuple of str, shape (n_int,)
        ``FIx``, ``FIy`` [, ``MI``] (numbered per pair beyond two grasps) for
        ``paper``; ``tension.a-b`` per member, then ``moment.a`` per rigid grasp for
        ``virtual_linkage``.

    Raises
    ------
    ParameterError
        The definition does not apply (:func:`check_internal_definition`).
    """
    definition = check_internal_definition(mechanism, definition)
    grasps = mechanism.grasps
    if definition is InternalForces.PAPER:
        axes = ("x", "y", "m")[: grasps[0].kind.constraints]
        if len(grasps) == 2:
            return tuple("FI" + a if a != "m" else "MI" for a in axes)
        return tuple(
            f"FI{k + 1}" + a if a != "m" else f"MI{k + 1}" for k in range(len(grasps) - 1) for a in axes
        )
    names = [f"tension.{grasps[i].arm}-{grasps[j].arm}" for i, j in members(len(grasps))]
    return tuple(names + [f"moment.{g.arm}" for g in grasps if g.kind is GraspKind.RIGID])


def grasp_matrix(mechanism: Mechanism, pose: Vector):
    """The grasp matrix G at an object pose: generalized force = G w. Any back-end.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].

    Returns
    -------
    ndarray, shape (pose_size, n_c)
        G: force rows (dimensionless) and, for a rigid object, the moment row (m).
    """
    ops = ops_for(pose)
    blocks = []
    for grasp in mechanism.grasps:
        _, g_t, _ = grasp_point_terms(mechanism.object, grasp, pose, [0.0] * mechanism.object.pose_size, ops)
        blocks.append(ops.matrix(g_t).T)
    return ops.hstack(blocks)


def grasp_offsets(mechanism: Mechanism) -> list[int]:
    """Index of each grasp's first row in the stacked grasp wrenches (n_c,), grasp order.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.

    Returns
    -------
    list of int
        One start per grasp.
    """
    starts, start = [], 0
    for grasp in mechanism.grasps:
        starts.append(start)
        start += grasp.kind.constraints
    return starts


def internal_matrix(mechanism: Mechanism, definition, pose: Vector):
    """The internal-coordinate matrix E at an object pose: t = E w. Any back-end.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    definition : InternalForces or str
        The internal-wrench coordinates (see the module docstring).
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].

    Returns
    -------
    ndarray, shape (n_int, n_c)
        E (dimensionless).

    Raises
    ------
    ParameterError
        The definition does not apply (:func:`check_internal_definition`).
    """
    definition = check_internal_definition(mechanism, definition)
    ops = ops_for(pose)
    n_c, grasps, starts = mechanism.constraint_count, mechanism.grasps, grasp_offsets(mechanism)
    rows = []
    if definition is InternalForces.PAPER:
        width = grasps[0].kind.constraints
        for k in range(len(grasps) - 1):
            for a in range(width):
                row = [0.0] * n_c
                row[starts[k] + a], row[starts[k + 1] + a] = 1.0, -1.0
                rows.append(row)
        return ops.matrix(rows)
    pairs = members(len(grasps))
    body = [_unit(grasps[j].point, grasps[i].point) for i, j in pairs]
    patterns = np.zeros((2 * len(grasps), len(pairs)))
    for m, ((i, j), e) in enumerate(zip(pairs, body)):
        patterns[2 * i : 2 * i + 2, m], patterns[2 * j : 2 * j + 2, m] = -e, e
    scale = np.linalg.inv(patterns.T @ patterns)  # rotation invariant: a constant
    c, s = ops.cos(pose[2]), ops.sin(pose[2])
    world = [rotate(ops, c, s, e) for e in body]
    for m in range(len(pairs)):
        row = [0.0] * n_c
        for k, (i, j) in enumerate(pairs):
            if scale[m, k] == 0.0:
                continue
            for end, sign in ((i, -1.0), (j, 1.0)):
                for a in range(2):
                    row[starts[end] + a] = row[starts[end] + a] + scale[m, k] * sign * world[k][a]
        rows.append(row)
    for k, grasp in enumerate(grasps):
        if grasp.kind is GraspKind.RIGID:
            row = [0.0] * n_c
            row[starts[k] + 2] = 1.0
            rows.append(row)
    return ops.matrix(rows)


def _unit(to_point, from_point) -> np.ndarray:
    d = np.subtract(to_point, from_point)
    return d / np.linalg.norm(d)


def _stacked(mechanism: Mechanism, definition, pose: Vector):
    """[G; E] (n_c x n_c) at ``pose``, any back-end."""
    ops = ops_for(pose)
    return ops.vstack([grasp_matrix(mechanism, pose), internal_matrix(mechanism, definition, pose)])


def wrench_map(mechanism: Mechanism, definition, pose: Vector):
    """[G; E]^-1 split by columns: the grasp wrenches of a generalized force and of t.

    The grasp wrenches that give the object the generalized force g (N [N m]) with internal
    coordinates t are ``w = W_g g + N t`` (G W_g = I, E W_g = 0: the particular solution
    carries no internal wrench; G N = 0, E N = I). Any back-end. Callers check [G; E]'s
    conditioning (:func:`internal_basis` does).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    definition : InternalForces or str
        The internal-wrench coordinates.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].

    Returns
    -------
    W_g : ndarray, shape (n_c, pose_size)
        Particular solution.
    N : ndarray, shape (n_c, n_int)
        Internal-wrench basis.
    """
    from ._linalg import solve_small

    stacked = _stacked(mechanism, definition, pose)
    ops = ops_for(pose)
    n_c = mechanism.constraint_count
    inverse = solve_small(stacked, ops.matrix(np.eye(n_c).tolist()) if ops is not NUMPY else np.eye(n_c))
    size = mechanism.object.pose_size
    return inverse[:, :size], inverse[:, size:]


def internal_basis(mechanism: Mechanism, definition, pose: Vector) -> np.ndarray:
    """The internal-wrench basis N (numeric): G N = 0 and E N = I.

    ``N t`` is the internal wrench with coordinates t.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    definition : InternalForces or str
        The internal-wrench coordinates.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].

    Returns
    -------
    ndarray, shape (n_c, n_int)
        N (dimensionless).

    Raises
    ------
    ParameterError
        [G; E] is singular (degenerate grasps, cond >= 1e12).
    """
    pose = np.asarray(pose, dtype=float)
    cond = np.linalg.cond(_stacked(mechanism, definition, pose))
    if not cond < 1e12:
        raise ParameterError(
            f"grasps: the grasp matrix and the internal coordinates are "
            f"degenerate at pose {pose.tolist()} (cond {cond:.3g})"
        )
    return np.asarray(wrench_map(mechanism, definition, pose)[1])
