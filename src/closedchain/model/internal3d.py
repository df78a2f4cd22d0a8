"""The 3-D grasp matrix and the coordinates of the internal (squeezing) wrenches.

The grasp wrenches stacked in grasp order, ``w = (w_1, ..., w_k)`` (n_c,; per grasp force
(3,) N [, moment (3,) N m] at the grasp point, world frame, exerted ON the object), give
the resultant wrench about the object's centre of mass ``G w`` (6,): force, then moment
(:func:`grasp_matrix_3d`; per grasp ``G_i = [[I, 0], [[r_i]x, I]]`` (rigid) or
``[[I], [[r_i]x]]`` (point), r_i from the centre of mass to the grasp point, world). The
null space of G (n_c - 6 wrenches) squeezes the object without moving it. Its
coordinates ``t = E(R) w`` (:func:`internal_matrix_3d`) carry the planar
``virtual_linkage`` definition (:mod:`.internal`, Williams & Khatib 1993) to 3-D:

*Two grasps* (a rigid pair: 1 + 5; a rigid and a point grasp: 1 + 2). Let e be the unit
vector from grasp 1's point to grasp 2's, and (e, b1, b2) a right-handed frame fixed in
the object: b1 is the object axis least aligned with e (z, then x, then y on ties) made
orthogonal to e, b2 = e x b1.

* ``tension.A-B`` (N): ``e . (f_2 - f_1) / 2`` - the virtual member's force, positive
  when the arms pull the grasp points apart, negative when they squeeze (the planar
  least-squares member force for one member);
* ``torsion.A-B`` (N m, two rigid grasps): ``e . (m_1 - m_2) / 2`` - the moment twisting
  the object about the grasp line (an internal wrench has ``m_1 . e = -m_2 . e``);
* ``bending.A.1``, ``bending.A.2`` (N m, each rigid grasp A): ``b1 . m_A``, ``b2 . m_A`` -
  the grasp's moment across the line. (Internal forces across the line are the couple
  of the bending moments, ``f_perp = (m_1,perp + m_2,perp) x e / L``, so they have no
  coordinate of their own.)

*Three or more grasps*: the virtual linkage's members (a triangle, each further point
tied to the three before it: 3k - 6 members) carry the least-squares tensions
``t = (N^T N)^-1 N^T f`` of the grasp forces (N the unit member patterns, -e at one
end, +e at the other), and each rigid grasp adds its moment ``moment.A.x|y|z`` in object
axes (N m), as each planar rigid grasp adds its moment. For three point grasps the
tensions are exact, not only least squares: the internal forces of three point contacts
(sum f = 0, sum r x f = 0) are the sums of pairwise squeezes along the three
contact-to-contact lines, one magnitude per pair, so ``tension.A-B = -s`` for s N
pushing A towards B and B towards A, and s N per contact towards the centre of an
equilateral triangle reads ``-s / sqrt(3)`` on every member.

With every internal coordinate zero the grasp wrenches are the load share alone; a pure
squeeze (f_1 = s e = -f_2, no moments) reads ``tension = -s`` and zero moments. E is
injective on the null space of G, so ``[G; E]`` is invertible and
:func:`internal_basis_3d` gives the internal wrench of any coordinates.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._types import Vector
from ..errors import ParameterError

__all__ = [
    "grasp_blocks",
    "grasp_matrix_3d",
    "internal_basis_3d",
    "internal_matrix_3d",
    "internal_names_3d",
    "line_frame",
    "members_3d",
]


def _rotation(rotation: Vector):
    """(CasADi matrix, was numeric) of a rotation (3, 3)."""
    if isinstance(rotation, (ca.SX, ca.MX, ca.DM)):
        return rotation, isinstance(rotation, ca.DM)
    array = np.asarray(rotation, dtype=float)
    if array.shape != (3, 3) or not np.all(np.isfinite(array)):
        raise ParameterError(f"rotation = {rotation!r}: expected a finite (3, 3) matrix")
    return ca.DM(array), True


def _out(matrix: Vector, numeric):
    return np.array(ca.DM(matrix).full()) if numeric else matrix


def grasp_blocks(mechanism, rotation: Vector) -> list:
    """Per grasp, its block of the grasp matrix and its lever, CasADi.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    rotation : casadi.SX or casadi.DM, shape (3, 3)
        The object's rotation R (object to world).

    Returns
    -------
    list of tuple
        Per grasp (G_i (6, c), r_i (3, 1)): r_i = R (p_i - c) the lever from the centre of
        mass to the grasp point (world, m).
    """
    com = np.array(mechanism.object.com)
    out = []
    for grasp in mechanism.grasps:
        lever = rotation @ ca.DM(np.array(grasp.position) - com)
        force = ca.vertcat(ca.DM.eye(3), ca.skew(lever))
        block = (
            force
            if grasp.kind.constraints == 3
            else ca.horzcat(force, ca.vertcat(ca.DM.zeros(3, 3), ca.DM.eye(3)))
        )
        out.append((block, lever))
    return out


def grasp_matrix_3d(mechanism, rotation: Vector):
    """The grasp matrix G: resultant about the centre of mass (force N; moment N m) = G w.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    rotation : array_like, shape (3, 3)
        The object's rotation; numpy or CasADi.

    Returns
    -------
    ndarray, shape (6, n_c)
        numpy in, numpy out; CasADi in, CasADi out.

    Raises
    ------
    ParameterError
        A numeric rotation that is not a finite (3, 3) matrix.
    """
    rotation, numeric = _rotation(rotation)
    return _out(ca.horzcat(*(b for b, _ in grasp_blocks(mechanism, rotation))), numeric)


def members_3d(count: int) -> list[tuple[int, int]]:
    """The 3-D virtual linkage's members between ``count`` grasp points: one for two, a
    triangle for three, each further point tied to the three before it (3 count - 6).

    Parameters
    ----------
    count : int
        The number of grasps (>= 2).

    Returns
    -------
    list of tuple of int
        (i, j) grasp index pairs.
    """
    if count == 2:
        return [(0, 1)]
    pairs = [(0, 1), (1, 2), (0, 2)]
    for k in range(3, count):
        pairs += [(k - 3, k), (k - 2, k), (k - 1, k)]
    return pairs


def line_frame(mechanism) -> np.ndarray:
    """(e, b1, b2) of two grasps (module docstring), object coordinates.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain (its first two grasps).

    Returns
    -------
    ndarray, shape (3, 3)
        The unit vectors as columns.
    """
    p1, p2 = (np.array(g.position) for g in mechanism.grasps[:2])
    e = (p2 - p1) / np.linalg.norm(p2 - p1)
    order = (2, 0, 1)
    alignment = [abs(e[i]) for i in order]
    axis = np.eye(3)[order[int(np.argmin(alignment))]]
    b1 = axis - axis.dot(e) * e
    b1 /= np.linalg.norm(b1)
    return np.column_stack([e, b1, np.cross(e, b1)])


def internal_names_3d(mechanism) -> tuple[str, ...]:
    """Names of the internal coordinates.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.

    Returns
    -------
    tuple of str
        n_int names in :func:`internal_matrix_3d`'s row order.
    """
    grasps = mechanism.grasps
    rigid = [g.arm for g in grasps if g.kind.constraints == 6]
    if len(grasps) == 2:
        a, b = grasps[0].arm, grasps[1].arm
        names = [f"tension.{a}-{b}"] + ([f"torsion.{a}-{b}"] if len(rigid) == 2 else [])
        return tuple(names + [f"bending.{r}.{k}" for r in rigid for k in (1, 2)])
    names = [f"tension.{grasps[i].arm}-{grasps[j].arm}" for i, j in members_3d(len(grasps))]
    return tuple(names + [f"moment.{r}.{axis}" for r in rigid for axis in "xyz"])


def internal_matrix_3d(mechanism, rotation: Vector):
    """E: the internal coordinates t = E w (module docstring).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    rotation : array_like, shape (3, 3)
        The object's rotation; numpy or CasADi.

    Returns
    -------
    ndarray, shape (n_int, n_c)
        Rows give N (tensions) or N m (moments) per unit wrench; numpy or CasADi, as given.

    Raises
    ------
    ParameterError
        A numeric rotation that is not a finite (3, 3) matrix.
    """
    rotation, numeric = _rotation(rotation)
    grasps, slices = mechanism.grasps, mechanism.constraint_slices()
    n_c = mechanism.constraint_count
    rows = []

    def row(entries):  # entries: (start index, (3, 1) coefficients)
        line = [ca.DM.zeros(1, 1)] * n_c
        for start, vector in entries:
            for a in range(3):
                line[start + a] = line[start + a] + vector[a]
        rows.append(ca.horzcat(*line))

    if len(grasps) == 2:
        frame = rotation @ ca.DM(line_frame(mechanism))
        e, b = frame[:, 0], (frame[:, 1], frame[:, 2])
        (s1, s2), rigid = slices, [g.kind.constraints == 6 for g in grasps]
        row([(s1.start, -0.5 * e), (s2.start, 0.5 * e)])
        if all(rigid):
            row([(s1.start + 3, 0.5 * e), (s2.start + 3, -0.5 * e)])
        for sl, is_rigid in zip(slices, rigid):
            if is_rigid:
                for axis in b:
                    row([(sl.start + 3, axis)])
    else:
        pairs = members_3d(len(grasps))
        points = [np.array(g.position) for g in grasps]
        body = [(points[j] - points[i]) / np.linalg.norm(points[j] - points[i]) for i, j in pairs]
        patterns = np.zeros((3 * len(grasps), len(pairs)))
        for m, ((i, j), e) in enumerate(zip(pairs, body)):
            patterns[3 * i : 3 * i + 3, m], patterns[3 * j : 3 * j + 3, m] = -e, e
        scale = np.linalg.inv(patterns.T @ patterns)  # rotation invariant: a constant
        world = [rotation @ ca.DM(e) for e in body]
        for m in range(len(pairs)):
            entries = []
            for k, (i, j) in enumerate(pairs):
                if scale[m, k] != 0.0:
                    entries += [
                        (slices[i].start, -scale[m, k] * world[k]),
                        (slices[j].start, scale[m, k] * world[k]),
                    ]
            row(entries)
        for sl, grasp in zip(slices, grasps):
            if grasp.kind.constraints == 6:
                for axis in range(3):
                    row([(sl.start + 3, rotation[:, axis])])
    return _out(ca.vertcat(*rows), numeric)


def internal_basis_3d(mechanism, rotation: Vector) -> np.ndarray:
    """N, numeric: G N = 0 and E N = I, so ``N t`` is the internal wrench of coordinates t.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    rotation : array_like, shape (3, 3)
        The object's rotation.

    Returns
    -------
    ndarray, shape (n_c, n_int)
        Wrench (N, N m) per unit coordinate.

    Raises
    ------
    ParameterError
        [G; E] is singular (degenerate grasps; gives its condition number).
    """
    rotation = np.asarray(rotation, dtype=float)
    stacked = np.vstack([grasp_matrix_3d(mechanism, rotation), internal_matrix_3d(mechanism, rotation)])
    cond = np.linalg.cond(stacked)
    if not cond < 1e12:
        raise ParameterError(
            f"grasps: the grasp matrix and the internal coordinates are degenerate (cond [G; E] = {cond:.3g})"
        )
    return np.linalg.inv(stacked)[:, 6:]
