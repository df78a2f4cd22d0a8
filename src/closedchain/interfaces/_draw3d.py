"""What a 3-D run looks like, as numbers: the scene that the GIF (:mod:`.animate3d`) and the
interactive viewer (:mod:`.viewer3d`) both draw, so that the two cannot disagree.

Per drawn sample: every arm's frames (base, each joint after its motion, tip) from the
model's own kinematics (:func:`closedchain.model.urdf.link_frames`); the object's box
(centre, rotation, edge lengths); each grasp's point and force on the object (or the
force's internal part N(R) t, :func:`closedchain.model.internal3d.internal_basis_3d`);
the centre of mass, its desired path and the internal coordinates. SI units, world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ..errors import ParameterError, ShapeError
from ..model.internal3d import internal_basis_3d, internal_names_3d
from ..model.mechanism3d import Mechanism3D
from ..model.urdf import link_frames

__all__ = ["ArrowKind", "Scene3D", "arrow_scale", "box_corners", "equivalent_box", "scene_3d"]

#: Fields of SimulationResult3D the scene reads, with their shapes (k samples).
_FIELDS = {
    "time": ("k",),
    "theta": ("k", "n"),
    "com": ("k", 3),
    "com_desired": ("k", 3),
    "rotation": ("k", 3, 3),
    "wrenches": ("k", "n_c"),
    "internal": ("k", "n_int"),
    "internal_desired": ("k", "n_int"),
}


class ArrowKind(str, Enum):
    """What the arrows at the grasp points show: ``FORCE``, the force each arm exerts on
    the object (N), or ``INTERNAL``, its internal (squeezing) part, the grasp's force rows
    of N(R) t (the part that does not move the object)."""

    FORCE = "force"
    INTERNAL = "internal"


@dataclass(frozen=True)
class Scene3D:
    """The drawn samples of a run (s of them), SI units, world frame: ``samples`` (s,)
    indices into the run's rows, ``time`` (s,) s; per arm (tuple, arm order)
    ``frame_positions`` (s, n_i + 2, 3) m and ``frame_rotations`` (s, n_i + 2, 3, 3);
    ``box_centre`` (s, 3) m, ``box_rotation`` (s, 3, 3), ``box_size`` (3,) m and
    ``box_source`` (a phrase for the legend); ``grasp_points`` (s, g, 3) m and
    ``arrows`` (s, g, 3) N (``arrow_kind``); ``com`` (s, 3) m of the drawn samples;
    ``path``, ``path_desired`` (k, 3) m of every row; ``internal``, ``internal_desired``
    (k, n_int) N or N m with ``internal_names`` (n_int,); ``all_time`` (k,) s.

    Attributes
    ----------
    samples : ndarray of int, shape (s,)
        The drawn rows of the run.
    time : ndarray, shape (s,)
        Their times, s.
    frame_positions : tuple of ndarray
        Per arm (arm order), shape (s, n_arm + 2, 3), m: base, each joint, tip.
    frame_rotations : tuple of ndarray
        Per arm, shape (s, n_arm + 2, 3, 3): those frames' rotations.
    box_centre : ndarray, shape (s, 3)
        The drawn box's centre, m.
    box_rotation : ndarray, shape (s, 3, 3)
        Its axes in the world.
    box_size : ndarray, shape (3,)
        Its edges, m.
    box_source : str
        A phrase for the legend (how the box was made).
    grasp_points : ndarray, shape (s, g, 3)
        Each grasp's point, m.
    arrows : ndarray, shape (s, g, 3)
        The force drawn there, N (``arrow_kind``).
    arrow_kind : ArrowKind
        What the arrows show.
    com : ndarray, shape (s, 3)
        The centre of mass at the drawn samples, m.
    path, path_desired : ndarray, shape (k, 3)
        The centre of mass and its desired path at every row, m.
    internal, internal_desired : ndarray, shape (k, n_int)
        The internal coordinates and their set-points at every row, N or N m.
    internal_names : tuple of str
        Their names (n_int).
    all_time : ndarray, shape (k,)
        Every row's time, s.
    """

    samples: np.ndarray
    time: np.ndarray
    frame_positions: tuple
    frame_rotations: tuple
    box_centre: np.ndarray
    box_rotation: np.ndarray
    box_size: np.ndarray
    box_source: str
    grasp_points: np.ndarray
    arrows: np.ndarray
    arrow_kind: ArrowKind
    com: np.ndarray
    path: np.ndarray
    path_desired: np.ndarray
    internal: np.ndarray
    internal_desired: np.ndarray
    internal_names: tuple
    all_time: np.ndarray

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low (3,), high (3,)) m enclosing the arms, the box, the grasp points and the
        paths over the drawn samples.

        Returns
        -------
        low : ndarray, shape (3,)
            m.
        high : ndarray, shape (3,)
            m.
        """
        points = [p.reshape(-1, 3) for p in self.frame_positions]
        corners = box_corners(self.box_centre, self.box_rotation, self.box_size)
        points += [corners.reshape(-1, 3), self.grasp_points.reshape(-1, 3), self.path, self.path_desired]
        stacked = np.concatenate(points)
        return stacked.min(axis=0), stacked.max(axis=0)


def _size(shape, sizes):
    return tuple(sizes[s] if isinstance(s, str) else s for s in shape)


def _checked(result, mechanism: Mechanism3D) -> dict:
    """The result's arrays, checked against the mechanism (one ShapeError line each)."""
    if not isinstance(mechanism, Mechanism3D):
        raise ParameterError(f"mechanism = {type(mechanism).__name__}: expected a Mechanism3D")
    missing = [k for k in _FIELDS if not hasattr(result, k)]
    if missing:
        raise ParameterError(
            f"result = {type(result).__name__}: expected a SimulationResult3D (missing {', '.join(missing)})"
        )
    rows = np.shape(result.time)
    sizes = {
        "k": rows[0] if rows else 0,
        "n": mechanism.joint_count,
        "n_c": mechanism.constraint_count,
        "n_int": mechanism.internal_count,
    }
    out = {}
    for key, shape in _FIELDS.items():
        value = np.asarray(getattr(result, key))
        expected = _size(shape, sizes)
        if value.dtype.kind not in "iuf" or value.shape != expected:
            raise ShapeError(
                f"result.{key}: expected shape {expected} for this mechanism "
                f"({mechanism.joint_count} joints, {mechanism.constraint_count} "
                f"grasp constraints), got {value.shape} {value.dtype}"
            )
        value = value.astype(float)
        bad = ~np.isfinite(value.reshape(len(value), -1)).all(axis=1) if value.size else []
        if np.any(bad):
            raise ShapeError(
                f"result.{key}: non-finite values from row {int(np.argmax(bad))}: "
                "expected finite samples (a failed run's rows up to its failure)"
            )
        out[key] = value
    if sizes["k"] < 1:
        raise ShapeError("result.time: expected at least one sample, got none")
    if np.any(np.diff(out["time"]) <= 0):
        raise ShapeError("result.time: expected increasing sample times (s)")
    return out


def equivalent_box(mechanism: Mechanism3D, object_size=None):
    """(size (3,) m, rotation (3, 3) box axes in object axes, centre (3,) m in object
    coordinates, source phrase) of the drawn box. By default the homogeneous box of the
    object's mass and inertia (edges ``a_i = sqrt(6 (I_j + I_k - I_i) / m)`` along the
    principal axes, centred at the centre of mass: the inverse of
    :meth:`~closedchain.model.mechanism3d.RigidBody.box`); ``object_size`` (3,) m: a box of
    those edges along the object's axes, centred at the object frame's origin.

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain (its object's mass, inertia and centre of mass).
    object_size : array_like, shape (3,), optional
        Edges along the object's axes, m (> 0).

    Returns
    -------
    size : ndarray, shape (3,)
        Edges, m.
    rotation : ndarray, shape (3, 3)
        The box's axes in object axes.
    centre : ndarray, shape (3,)
        m, in object coordinates.
    source : str
        The legend's phrase.

    Raises
    ------
    ParameterError
        ``object_size`` not 3 positive finite lengths.
    """
    body = mechanism.object
    if object_size is not None:
        size = np.asarray(object_size, dtype=float) if np.asarray(object_size).dtype.kind in "iuf" else None
        if size is None or size.shape != (3,) or not np.all(np.isfinite(size) & (size > 0)):
            raise ParameterError(f"object_size = {object_size!r}: expected 3 positive edge lengths (m)")
        return size, np.eye(3), np.zeros(3), "box: the given size"
    inertia = np.array(body.inertia)
    off = inertia - np.diag(np.diag(inertia))
    if np.abs(off).max() <= 1e-12 * np.abs(inertia).max():
        moments, axes = np.diag(inertia).copy(), np.eye(3)  # keep the object's own axes
    else:
        moments, axes = np.linalg.eigh(inertia)
        axes[:, 2] *= np.sign(np.linalg.det(axes))  # a rotation, not a reflection
    squares = [6.0 * (moments.sum() - 2.0 * moments[i]) / body.mass for i in range(3)]
    size = np.sqrt(np.maximum(squares, 0.0))
    size = np.maximum(size, 1e-3 * size.max())  # a plate stays visible
    return size, axes, np.array(body.com), "box: equal mass and inertia"


def box_corners(centre, rotation, size) -> np.ndarray:
    """The 8 corners (..., 8, 3) m of boxes at ``centre`` (..., 3) turned by ``rotation``
    (..., 3, 3) with edges ``size`` (3,), in the order of :data:`BOX_FACES`.

    Parameters
    ----------
    centre : array_like
        Shape (..., 3), m.
    rotation : array_like
        Shape (..., 3, 3).
    size : array_like, shape (3,)
        Edges, m.

    Returns
    -------
    ndarray
        Shape (..., 8, 3), m.
    """
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    local = 0.5 * signs * np.asarray(size)
    return np.asarray(centre)[..., None, :] + np.einsum("...ij,cj->...ci", rotation, local)


#: The box's faces as corner indices of :func:`box_corners`, each a closed loop.
BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def scene_3d(
    result, mechanism: Mechanism3D, *, samples=None, object_size=None, arrows: ArrowKind = ArrowKind.FORCE
) -> Scene3D:
    """The scene of ``result`` (a SimulationResult3D of ``mechanism``) at the row indices
    ``samples`` (default every row). One-line ParameterError/ShapeError for a result that
    does not belong to the mechanism, non-finite rows, a bad size or arrow kind.

    Parameters
    ----------
    result : SimulationResult3D
        The run (k rows).
    mechanism : Mechanism3D
        Its chain.
    samples : array_like of int, shape (s,), optional
        Row indices (default every row).
    object_size : array_like, shape (3,), optional
        See :func:`equivalent_box`.
    arrows : ArrowKind or str
        What the arrows show.

    Returns
    -------
    Scene3D

    Raises
    ------
    ParameterError
        Not a Mechanism3D or a SimulationResult3D, bad samples, size or arrow kind.
    ShapeError
        A result array whose shape does not fit the mechanism, non-finite rows, no rows,
        or times not increasing.
    """
    data = _checked(result, mechanism)
    try:
        arrows = ArrowKind(arrows)
    except ValueError:
        raise ParameterError(f"arrows = {arrows!r}: expected one of {[k.value for k in ArrowKind]}") from None
    k = len(data["time"])
    samples = np.arange(k) if samples is None else np.asarray(samples)
    if (
        samples.dtype.kind not in "iu"
        or samples.ndim != 1
        or not samples.size
        or samples.min() < 0
        or samples.max() >= k
    ):
        raise ParameterError(f"samples: expected row indices in 0..{k - 1}")
    size, axes, centre_local, source = equivalent_box(mechanism, object_size)
    body_com = np.array(mechanism.object.com)
    rotation = data["rotation"][samples]
    origin = data["com"][samples] - rotation @ body_com  # the object frame's origin
    frames = []
    for arm in mechanism.arms:
        q = data["theta"][samples][:, mechanism.joint_slice(arm.name)]
        frames.append([link_frames(arm, row) for row in q])
    local = np.array([g.position for g in mechanism.grasps])
    points = origin[:, None, :] + np.einsum("sij,gj->sgi", rotation, local)
    forces = _arrow_forces(mechanism, data, samples, arrows)
    return Scene3D(
        samples,
        data["time"][samples],
        tuple(np.array([f.positions for f in arm]) for arm in frames),
        tuple(np.array([f.rotations for f in arm]) for arm in frames),
        origin + rotation @ centre_local,
        rotation @ axes,
        size,
        source,
        points,
        forces,
        arrows,
        data["com"][samples],
        data["com"],
        data["com_desired"],
        data["internal"],
        data["internal_desired"],
        internal_names_3d(mechanism),
        data["time"],
    )


def _arrow_forces(mechanism, data, samples, kind: ArrowKind) -> np.ndarray:
    """(s, g, 3) N: each grasp's force on the object, or its internal part N(R) t."""
    out = []
    for row in samples:
        wrench = data["wrenches"][row]
        if kind is ArrowKind.INTERNAL:
            wrench = internal_basis_3d(mechanism, data["rotation"][row]) @ data["internal"][row]
        out.append([wrench[s][:3] for s in mechanism.constraint_slices()])
    return np.array(out, dtype=float).reshape(len(samples), len(mechanism.grasps), 3)


def _round_125(value: float, *, up: bool = False) -> float:
    """The 1-2-5 number nearest ``value`` > 0 on a log scale (``up``: the least one at or
    above it)."""
    exponent = math.floor(math.log10(value))
    mantissa = value / 10.0**exponent
    if up:
        step = min(m for m in (1.0, 2.0, 5.0, 10.0) if m >= mantissa * (1 - 1e-12))
    else:
        step = min((1.0, 2.0, 5.0, 10.0), key=lambda m: abs(math.log(mantissa / m)))
    return step * 10.0**exponent


def arrow_scale(scene: Scene3D, span: float, *, share: float = 0.25) -> tuple[float, str]:
    """(m of arrow per N, the legend's phrase "10 N per 0.1 m"): a round scale that draws
    the 95th-percentile force of the scene's arrows at most ``share`` of the scene's
    ``span`` (m) long and at most 0.45 of the closest two grasp points' distance (so that
    arrows of a squeeze, which point at each other, do not meet).

    Parameters
    ----------
    scene : Scene3D
        The scene.
    span : float
        The scene's span, m.
    share : float
        The largest share of the span an arrow takes.

    Returns
    -------
    scale : float
        m of arrow per N.
    phrase : str
        The legend's phrase.
    """
    norms = np.linalg.norm(scene.arrows.reshape(-1, 3), axis=1)
    typical = float(np.percentile(norms, 95)) if norms.size else 0.0
    target = share * span
    points = scene.grasp_points[0]
    if len(points) > 1:
        gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)
        target = min(target, 0.45 * float(gaps[np.triu_indices(len(points), 1)].min()))
    length = _round_125(0.1 * span)  # the stated reference length (m)
    if typical <= 1e-9:
        return length, f"1 N per {length:g} m (no force)"
    newtons = _round_125(typical * length / target, up=True)
    return length / newtons, f"{newtons:g} N per {length:g} m"
