"""Spatial-vector dynamics of a fixed-base serial chain, as CasADi graphs.

Featherstone, "Rigid Body Dynamics Algorithms" (Springer, 2008): the recursive
Newton-Euler algorithm (RNEA, Table 5.1) for inverse dynamics and the bias forces, the
composite-rigid-body algorithm (CRBA, Table 6.2) for the joint-space mass matrix, and
the tip's Jacobian and acceleration drift from the same forward pass (Sec. 4.1, 2.9).

Spatial vectors are kept as pairs of 3-vectors in the moving body's frame, in
Featherstone's order: a motion vector is (angular w, linear v of the frame's origin), a
force vector (moment n about the origin, force f); a spatial inertia is (mass m, first
moment h = m c (3,), rotational inertia I (3, 3) about the origin). Each 6x6 product of
the book is written out on these pairs, so that the fixed, numeric joint placements
multiply out in the graph (exact zeros and ones of a placement drop their operations).

Every function takes a :class:`._urdf_parse.SerialChain`, the base's rotation (3, 3)
and position (3,) in the world (numbers) and joint vectors as CasADi SX or MX columns
(n, 1); it returns CasADi expressions of the same type. Inside, 3-vectors are lists of
3 scalars and 3x3 matrices lists of rows, each entry a Python float or a CasADi scalar:
numbers multiply out in Python, and graph building indexes no CasADi matrix.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["bias_and_inverse_dynamics", "crba", "link_frames", "tip_kinematics"]


def _entries(x, shape):
    """Entries as nested lists: Python floats for numbers (numpy arrays, CasADi DM; a numpy
    scalar times a CasADi symbol would become a numpy object array), CasADi scalars else."""
    if isinstance(x, list):
        return x
    if isinstance(x, ca.DM):
        x = np.array(x.full())
    if isinstance(x, np.ndarray):
        return x.astype(float).reshape(shape).tolist()
    if len(shape) == 1:
        return [x[i] for i in range(shape[0])]
    return [[x[i, j] for j in range(shape[1])] for i in range(shape[0])]


def _product(x, y):
    """x * y, skipping the CasADi call where a factor is the number 0 or +-1 (graph
    building time: most entries of a URDF placement are exact zeros and ones)."""
    for a, b in ((x, y), (y, x)):
        if isinstance(a, float):
            if a == 0.0:
                return 0.0
            if a == 1.0:
                return b
            if a == -1.0:
                return -b
    return x * y


def _sum(terms):
    """The sum of ``terms``, number zeros dropped (0.0 when none is left)."""
    total = 0.0
    for term in terms:
        if isinstance(term, float) and term == 0.0:
            continue
        total = term if isinstance(total, float) and total == 0.0 else total + term
    return total


def _add(*vectors):
    return [_sum(items) for items in zip(*vectors)]


def _scale(factor, vector):
    return [_product(factor, x) for x in vector]


def _neg(vector):
    return [-x if not isinstance(x, float) else -x for x in vector]


def _cross(a, b):
    """a x b for 3-vectors, written out so that numbers multiply out."""
    return [
        _sum([_product(a[1], b[2]), -_product(a[2], b[1])]),
        _sum([_product(a[2], b[0]), -_product(a[0], b[2])]),
        _sum([_product(a[0], b[1]), -_product(a[1], b[0])]),
    ]


def _dot(a, b):
    return _sum([_product(a[i], b[i]) for i in range(3)])


def _mul(matrix, vector):
    """(3, 3) @ (3,)."""
    return [_dot(row, vector) for row in matrix]


def _transpose(matrix):
    return [list(column) for column in zip(*matrix)]


def _matmul(a, b):
    columns = _transpose(b)
    return [[_dot(row, column) for column in columns] for row in a]


def _skew(x):
    return [[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]]


def _column(vector):
    return ca.vertcat(*vector)


def _matrix(rows):
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def _axis_rotation(axis, q):
    """Rotation (3, 3) by q about the unit axis (numbers): the coordinate axes explicitly,
    any other axis by Rodrigues' formula (Featherstone eq. 2.49 for rx, ry, rz)."""
    c, s = ca.cos(q), ca.sin(q)
    for index in range(3):
        if abs(axis[index]) == 1.0:
            sign = float(axis[index])
            i, j = (index + 1) % 3, (index + 2) % 3
            rows = [[0.0] * 3 for _ in range(3)]
            rows[index][index] = 1.0
            rows[i][i], rows[j][j] = c, c
            rows[i][j], rows[j][i] = -sign * s, sign * s
            return rows
    outer = np.outer(axis, axis)
    k = _skew([float(a) for a in axis])
    return [
        [
            _sum([_product(c, 1.0 * (i == j) - float(outer[i, j])), _product(s, k[i][j]), float(outer[i, j])])
            for j in range(3)
        ]
        for i in range(3)
    ]


def _placements(chain, q):
    """Per body: its frame's rotation R (3, 3) and origin p (3,) in the previous body's
    frame at q (a URDF joint: the fixed placement, then the joint's motion)."""
    out = []
    for i, body in enumerate(chain.bodies):
        rotation, translation = _entries(body.rotation, (3, 3)), _entries(body.translation, (3,))
        if body.kind == "revolute":
            out.append((_matmul(rotation, _axis_rotation(body.axis, q[i])), translation))
        else:
            direction = _entries(body.rotation @ body.axis, (3,))
            out.append((rotation, _add(translation, _scale(q[i], direction))))
    return out


def _forward(chain, placements, q_dot, q_ddot, base_acceleration):
    """RNEA forward pass (Featherstone Table 5.1, lines 4-9): per body, its velocity (w,
    v) and spatial acceleration (w', a) in its own frame. ``q_ddot`` may be None (zero);
    ``base_acceleration`` is the base's spatial linear acceleration (3,) in its frame."""
    zero = [0.0, 0.0, 0.0]
    w, v, w_dot, a = zero, zero, zero, base_acceleration
    motion = []
    for i, (body, (rotation, p)) in enumerate(zip(chain.bodies, placements)):
        e = _transpose(rotation)
        s = _entries(body.axis, (3,))
        a_parent = _add(a, _cross(w_dot, p))
        v_parent = _add(v, _cross(w, p))
        w, v = _mul(e, w), _mul(e, v_parent)
        w_dot, a = _mul(e, w_dot), _mul(e, a_parent)
        rate = _scale(q_dot[i], s)
        if body.kind == "revolute":
            w = _add(w, rate)
            w_dot = _add(w_dot, _cross(w, rate))
            a = _add(a, _cross(v, rate))
            if q_ddot is not None:
                w_dot = _add(w_dot, _scale(q_ddot[i], s))
        else:
            v = _add(v, rate)
            a = _add(a, _cross(w, rate))
            if q_ddot is not None:
                a = _add(a, _scale(q_ddot[i], s))
        motion.append((w, v, w_dot, a))
    return motion


def _inertia_times(body, w, v):
    """Spatial inertia times the motion (w, v): (I w + h x v, m v - h x w)."""
    h = _entries(body.first_moment, (3,))
    return (
        _add(_mul(_entries(body.inertia, (3, 3)), w), _cross(h, v)),
        _add(_scale(float(body.mass), v), _neg(_cross(h, w))),
    )


def bias_and_inverse_dynamics(chain, base_rotation, q, q_dot, q_ddot, gravity):
    """Joint forces tau (n, 1) (N m or N) = M(q) q_ddot + C(q, q_dot) q_dot + g(q): the
    RNEA (Featherstone Table 5.1) with the base accelerating at -gravity (world, m/s^2);
    ``q_ddot = None`` gives the bias forces h = C q_dot + g."""
    placements = _placements(chain, q)
    base = _neg(_mul(_transpose(_entries(np.asarray(base_rotation), (3, 3))), _entries(gravity, (3,))))
    motion = _forward(chain, placements, q_dot, q_ddot, base)
    forces = []
    for body, (w, v, w_dot, a) in zip(chain.bodies, motion):
        n, f = _inertia_times(body, w_dot, a)
        hn, hf = _inertia_times(body, w, v)
        forces.append([_add(n, _cross(w, hn), _cross(v, hf)), _add(f, _cross(w, hf))])
    tau = [None] * len(chain.bodies)
    for i in range(len(chain.bodies) - 1, -1, -1):
        body, (n, f) = chain.bodies[i], forces[i]
        tau[i] = _dot(_entries(body.axis, (3,)), n if body.kind == "revolute" else f)
        if i > 0:
            rotation, p = placements[i]
            f_parent = _mul(rotation, f)
            forces[i - 1][0] = _add(forces[i - 1][0], _mul(rotation, n), _cross(p, f_parent))
            forces[i - 1][1] = _add(forces[i - 1][1], f_parent)
    return _column(tau)


def crba(chain, q):
    """Joint-space mass matrix M(q) (n, n) (kg m^2, kg m, kg): the composite-rigid-body
    algorithm (Featherstone Table 6.2) on a serial chain; symmetric by construction."""
    placements = _placements(chain, q)
    bodies = chain.bodies
    count = len(bodies)
    composite = []  # (m, h, I) of bodies i .. count - 1 about frame i, from the tip inwards
    m, h, inertia = 0.0, [0.0] * 3, [[0.0] * 3 for _ in range(3)]
    for i in range(count - 1, -1, -1):
        if i < count - 1:  # carry the outer composite into frame i
            rotation, p = placements[i + 1]
            h_rotated = _mul(rotation, h)
            p_skew, h_skew = _skew(p), _skew(h_rotated)
            turned = _matmul(_matmul(rotation, inertia), _transpose(rotation))
            cross_terms = [_add(x, y) for x, y in zip(_matmul(p_skew, h_skew), _matmul(h_skew, p_skew))]
            shift = [_scale(m, row) for row in _matmul(p_skew, p_skew)]
            inertia = [_add(a, _neg(b), _neg(c)) for a, b, c in zip(turned, cross_terms, shift)]
            h = _add(h_rotated, _scale(m, p))
        m = _sum([m, float(bodies[i].mass)])
        h = _add(h, _entries(bodies[i].first_moment, (3,)))
        inertia = [_add(a, b) for a, b in zip(inertia, _entries(bodies[i].inertia, (3, 3)))]
        composite.append((m, h, inertia))
    composite.reverse()  # composite[i] is body i's
    rows = [[None] * count for _ in range(count)]
    for i in range(count):
        m, h, inertia = composite[i]
        s = _entries(bodies[i].axis, (3,))
        if bodies[i].kind == "revolute":
            n, f = _mul(inertia, s), _cross(s, h)
        else:
            n, f = _cross(h, s), _scale(m, s)
        for j in range(i, -1, -1):
            if j < i:
                rotation, p = placements[j + 1]
                f_parent = _mul(rotation, f)
                n, f = _add(_mul(rotation, n), _cross(p, f_parent)), f_parent
            axis = _entries(bodies[j].axis, (3,))
            value = _dot(axis, n if bodies[j].kind == "revolute" else f)
            rows[i][j] = rows[j][i] = value
    return _matrix(rows)


def _body_frames(chain, base_rotation, base_position, placements):
    """Per body, its frame in the world after its joint's motion: (origin (3,) m, rotation
    (3, 3)), composing the placements from the base's pose (Murray, Li & Sastry 1994,
    Sec. 2.3: g_world,i = g_world,i-1 g_i-1,i)."""
    rotation = _entries(np.asarray(base_rotation), (3, 3))
    origin = _entries(np.asarray(base_position), (3,))
    frames = []
    for r, p in placements:
        origin = _add(origin, _mul(rotation, p))
        rotation = _matmul(rotation, r)
        frames.append((origin, rotation))
    return frames


def link_frames(chain, base_rotation, base_position, q):
    """Every frame of the chain in the world at q: the base's, each body's (its joint's
    frame after the joint's motion, the URDF child link's frame) and the tip's, base to
    tip: origins (3, n + 2) m as columns, rotations (3 (n + 2), 3) stacked (each block
    body coordinates to world coordinates), and the joint axes (3, n) in the world (the
    same composition as :func:`tip_kinematics`)."""
    frames = _body_frames(chain, base_rotation, base_position, _placements(chain, q))
    base = (_entries(np.asarray(base_position), (3,)), _entries(np.asarray(base_rotation), (3, 3)))
    origin, rotation = frames[-1]
    tip = (
        _add(origin, _mul(rotation, _entries(chain.tip_translation, (3,)))),
        _matmul(rotation, _entries(chain.tip_rotation, (3, 3))),
    )
    every = [base, *frames, tip]
    axes = [_mul(r, _entries(body.axis, (3,))) for body, (_, r) in zip(chain.bodies, frames)]
    return (
        ca.horzcat(*[_column(o) for o, _ in every]),
        ca.vertcat(*[_matrix(r) for _, r in every]),
        ca.horzcat(*[_column(a) for a in axes]),
    )


def tip_kinematics(chain, base_rotation, base_position, q, q_dot=None):
    """The tip frame in the world: position (3, 1) m, rotation (3, 3), the world-aligned
    Jacobian (6, n) at the tip point, rows (linear; angular) (Featherstone Sec. 4.1.4 on
    world-frame joint axes: a revolute column is (z x (p_tip - o_j), z), a prismatic one
    (z, 0)), and with ``q_dot`` the drift J_dot q_dot (6, 1): the tip point's classical
    acceleration (m/s^2) and the frame's angular acceleration (rad/s^2) at q_ddot = 0
    (from the RNEA forward pass, its spatial acceleration made classical, Sec. 2.9)."""
    placements = _placements(chain, q)
    frames = _body_frames(chain, base_rotation, base_position, placements)
    origin, rotation = frames[-1]
    axes = [_mul(r, _entries(body.axis, (3,))) for body, (_, r) in zip(chain.bodies, frames)]
    origins = [o for o, _ in frames]
    r_tip = _entries(chain.tip_translation, (3,))
    tip = _add(origin, _mul(rotation, r_tip))
    tip_rotation = _matmul(rotation, _entries(chain.tip_rotation, (3, 3)))
    columns = []
    for body, z, o in zip(chain.bodies, axes, origins):
        if body.kind == "revolute":
            columns.append(_column(_cross(z, _add(tip, _neg(o))) + z))
        else:
            columns.append(_column(z + [0.0, 0.0, 0.0]))
    outputs = [_column(tip), _matrix(tip_rotation), ca.horzcat(*columns)]
    if q_dot is None:
        return (*outputs, None)
    w, v, w_dot, a = _forward(chain, placements, q_dot, None, [0.0, 0.0, 0.0])[-1]
    linear = _add(a, _cross(w, v), _cross(w_dot, r_tip), _cross(w, _cross(w, r_tip)))
    return (*outputs, _column(_mul(rotation, linear) + _mul(rotation, w_dot)))
