"""Private parts of :mod:`.fivebar`: field checks, the 2x2 inverse, the shape check."""

from __future__ import annotations

import numpy as np

from .._checks import as_vector, non_negative, positive
from ..errors import ParameterError
from ._ops import is_symbolic, ops_for
from .arm import TwoLinkArm


def _inv2(matrix):
    """Inverse of a 2x2 matrix by the adjugate (same code for all back-ends)."""
    ops = ops_for(matrix)
    a, b, c, d = matrix[0, 0], matrix[0, 1], matrix[1, 0], matrix[1, 1]
    det = a * d - b * c
    return ops.matrix([[d / det, -b / det], [-c / det, a / det]])


def _vec(value, size, name):
    return value if is_symbolic(value) else as_vector(value, size, name)


def _check_fields(bar) -> None:
    """Check and normalize a FiveBar's fields in place (ParameterError naming the key)."""
    l0 = positive(bar.base_separation, "base_separation", "m")
    mass = bar.object_mass
    if not is_symbolic(mass):
        mass = positive(mass, "object_mass", "kg")
    elif mass.is_constant():  # SX(3.0), sympy.Integer(3): a number in disguise
        positive(float(mass), "object_mass", "kg")
    gravity = non_negative(bar.gravity, "gravity", "m/s^2")
    signs = bar.elbow_signs
    if isinstance(signs, (str, bytes)) or np.ndim(signs) != 1 or len(signs) != 2:
        raise ParameterError(f"elbow_signs = {signs!r}: expected two signs, each -1 or 1")
    for sign in signs:
        if isinstance(sign, bool) or sign not in (-1, 1):
            raise ParameterError(f"elbow_signs = {list(signs)!r}: expected each to be -1 or 1")
    names = {"left_links": ("l1", "l2"), "right_links": ("l3", "l4")}
    links = {}
    for key, symbols in names.items():
        value = getattr(bar, key)
        if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 2:
            raise ParameterError(f"{key} = {value!r}: expected two positive lengths (m)")
        links[key] = tuple(
            positive(length, f"{key} ({symbol})", "m") for length, symbol in zip(value, symbols)
        )
    for name, value in (
        ("base_separation", l0),
        ("object_mass", mass),
        ("gravity", gravity),
        ("elbow_signs", (int(signs[0]), int(signs[1]))),
        *links.items(),
    ):
        object.__setattr__(bar, name, value)
    object.__setattr__(
        bar, "left_arm", TwoLinkArm((0.0, 0.0), bar.left_links, bar.elbow_signs[0], name="left arm")
    )
    object.__setattr__(
        bar, "right_arm", TwoLinkArm((l0, 0.0), bar.right_links, bar.elbow_signs[1], name="right arm")
    )


def _is_fivebar(mechanism) -> bool:
    """Whether a Mechanism is the paper's five-bar (see :meth:`FiveBar.from_mechanism`)."""
    arms = mechanism.arms
    simple = (
        len(arms) == 2
        and all(
            a.joint_count == 2 and a.base_angle == 0.0 and a.joint_offsets == (0.0, 0.0) and a.base[1] == 0.0
            for a in arms
        )
        and arms[0].base == (0.0, 0.0)
        and all(g.kind.value == "pin" for g in mechanism.grasps)
        and type(mechanism.object).__name__ == "PointObject"
        and all(k.mass == 0.0 and k.inertia == 0.0 for a in arms for k in a.links)
    )
    return simple
