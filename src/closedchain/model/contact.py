"""Frictional point contacts at the grasps: normals, Coulomb cones, crush limits.

A real grasp is a frictional contact, not a weld. :class:`Contact` declares, for one
grasp, the contact normal ``normal`` (object frame, pointing *into* the object, unit after
normalization), the friction coefficient ``mu`` and the crush limit ``crush_limit`` (the
largest normal force, N). The contact force ``f`` is the force the arm exerts on the
object at the grasp point (world frame, N: the force rows of the grasp wrench of
:mod:`.dynamics`), so pushing means ``f_n = n . f > 0``.

Coulomb's law with a margin ``m`` (N) and the crush limit,

    |f_t| <= mu f_n - m,        f_n <= crush_limit,

is, in the plane, *exactly* linear: the tangent space is one line, spanned by
``tau = perp(n)``, so ``|f_t| <= mu f_n - m`` is the pair ``(+tau - mu n) . f <= -m`` and
``(-tau - mu n) . f <= -m`` (no linearization; f_n >= m / mu > 0 follows). In 3-D the
tangent space is a plane and ``|f_t|`` a 2-norm: the cone is second-order (a clarabel
SOCP), or, linearized, the inscribed pyramid whose facets are the same rows with ``tau``
running over k unit tangents ``cos(2 pi j / k) t1 + sin(2 pi j / k) t2`` (conservative by
``cos(pi / k)``). :func:`cone_rows` therefore takes the tangents as an argument; only
the planar case is built (:func:`planar_tangents`).

Friction margin (N): ``mu f_n - |f_t|``, positive inside the cone
(:func:`friction_margin`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from .._checks import is_real
from ..errors import ParameterError
from ._ops import ops_for
from .mechanism import Mechanism, RigidObject
from .planar import rotate

__all__ = ["Contact", "check_contacts", "cone_rows", "contact_normal", "friction_margin", "planar_tangents"]


def _positive(value, name: str, unit: str) -> float:
    if not is_real(value) or not np.isfinite(float(value)) or not float(value) > 0.0:
        raise ParameterError(f"{name} = {value!r}: expected a positive number ({unit})")
    return float(value)


@dataclass(frozen=True)
class Contact:
    """A frictional point contact at a grasp's point.

    Parameters
    ----------
    grasp : str
        The grasp's arm name.
    normal : tuple of float, shape (2,)
        Direction in the object frame pointing into the object (normalized here).
    mu : float
        Friction coefficient (> 0, dimensionless).
    crush_limit : float
        Largest normal force, N (> 0).

    Raises
    ------
    ParameterError
        A zero or non-finite normal, a non-positive mu or crush limit.
    """

    grasp: str
    normal: tuple[float, float]
    mu: float
    crush_limit: float

    def __post_init__(self):
        where = f"contact of {self.grasp!r}"
        raw = self.normal
        values = list(raw) if isinstance(raw, (list, tuple, np.ndarray)) else None
        if values is None or len(values) != 2 or not all(is_real(v) for v in values):
            raise ParameterError(f"{where} normal = {raw!r}: expected 2 numbers (object frame)")
        vector = np.asarray(values, dtype=float)
        length = float(np.hypot(*vector)) if np.all(np.isfinite(vector)) else float("nan")
        if not length > 1e-12:
            raise ParameterError(
                f"{where} normal = {list(values)!r}: expected a nonzero, "
                "finite direction (object frame, pointing into the object)"
            )
        object.__setattr__(self, "normal", tuple((vector / length).tolist()))
        object.__setattr__(self, "mu", _positive(self.mu, f"{where} mu", "-"))
        object.__setattr__(self, "crush_limit", _positive(self.crush_limit, f"{where} crush_limit", "N"))


def check_contacts(mechanism: Mechanism, contacts) -> tuple[Contact, ...]:
    """The contacts in grasp order: exactly one per grasp of ``mechanism``.

    Parameters
    ----------
    mechanism : Mechanism
    contacts : iterable of Contact

    Returns
    -------
    tuple of Contact
        One per grasp, in grasp order.

    Raises
    ------
    ParameterError
        Not a Contact, an unknown grasp, a grasp declared twice or missing (names it).
    """
    contacts = tuple(contacts)
    names = [g.arm for g in mechanism.grasps]
    by_grasp = {}
    for contact in contacts:
        if not isinstance(contact, Contact):
            raise ParameterError(f"contacts: {contact!r}: expected a Contact")
        if contact.grasp not in names:
            raise ParameterError(f"contact of {contact.grasp!r}: no such grasp (grasps: {', '.join(names)})")
        if contact.grasp in by_grasp:
            raise ParameterError(f"contact of {contact.grasp!r}: declared twice")
        by_grasp[contact.grasp] = contact
    missing = [name for name in names if name not in by_grasp]
    if missing:
        raise ParameterError(
            f"contacts: missing for grasp(s) {', '.join(missing)}; expected one contact per grasp"
        )
    return tuple(by_grasp[name] for name in names)


def contact_normal(mechanism: Mechanism, contact: Contact, pose: Vector):
    """The unit normal in the world frame at an object pose. Any back-end.

    The object-frame normal turned by the object's angle (a point object has none: the
    normal is fixed).

    Parameters
    ----------
    mechanism : Mechanism
    contact : Contact
    pose : sequence, shape (pose_size,)
        m [, rad].

    Returns
    -------
    list, shape (2,)
        Unit normal (dimensionless).
    """
    ops = ops_for(pose)
    if not isinstance(mechanism.object, RigidObject):
        return list(contact.normal)
    return list(rotate(ops, ops.cos(pose[2]), ops.sin(pose[2]), contact.normal))


def planar_tangents(normal) -> list:
    """The planar tangent directions ``+perp(n), -perp(n)`` of a unit normal.

    With them :func:`cone_rows` is the exact planar cone.

    Parameters
    ----------
    normal : sequence, shape (2,)
        Unit normal.

    Returns
    -------
    list of list, shape (2, 2)
        The two unit tangents, as rows.
    """
    return [[-normal[1], normal[0]], [normal[1], -normal[0]]]


def cone_rows(normal, tangents, mu: float, crush_limit: float, margin: float = 0.0):
    """The contact's linear constraints ``C f <= c`` on its force f (d,), N.

    One row ``(tau - mu n) . f <= -margin`` per tangent direction tau (friction;
    :func:`planar_tangents` for the exact planar cone, a pyramid's facet directions in
    3-D) and the crush row ``n . f <= crush_limit``.

    Parameters
    ----------
    normal : sequence, shape (d,)
        Unit normal, into the object.
    tangents : sequence of sequence, shape (k, d)
        Unit tangent directions.
    mu : float
        Friction coefficient.
    crush_limit : float
        Largest normal force, N.
    margin : float
        Friction margin, N.

    Returns
    -------
    C : list of list, shape (k + 1, d)
        Rows of C (dimensionless), nested lists of back-end scalars.
    c : list, shape (k + 1,)
        Bounds, N.
    """
    rows = [[tau[i] - mu * normal[i] for i in range(len(normal))] for tau in tangents]
    bounds = [-margin] * len(tangents)
    rows.append(list(normal))
    bounds.append(crush_limit)
    return rows, bounds


def friction_margin(forces, normals, mu) -> np.ndarray:
    """The friction margin ``mu f_n - |f_t|`` of planar contact forces.

    Parameters
    ----------
    forces : array_like, shape (n, 2)
        Contact forces as rows, world frame, N.
    normals : array_like, shape (n, 2)
        Unit normals as rows, into the object.
    mu : float or array_like, shape (n,)
        Friction coefficients.

    Returns
    -------
    ndarray, shape (n,)
        N; positive inside the cone.
    """
    forces, normals = np.asarray(forces, dtype=float), np.asarray(normals, dtype=float)
    normal = np.sum(forces * normals, axis=-1)
    tangent = forces[..., 1] * normals[..., 0] - forces[..., 0] * normals[..., 1]
    return np.asarray(mu) * normal - np.abs(tangent)
