"""Drawing any planar mechanism: its arms as polylines through the joints, the object.

A point object is a dot; a rigid object is the polygon through its grasp points (a bar
between two of them), drawn in its frame at the pose, with its frame origin marked. Used
by the figures (:mod:`.plots`) and the animation (:mod:`.animate`).
"""

from __future__ import annotations

import numpy as np

from ..model.mechanism import Mechanism, RigidObject
from ..model.planar import ArmState

__all__ = ["ARM_COLORS", "arm_points", "object_outline", "scene_limits"]

ARM_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:olive")


def arm_points(mechanism: Mechanism, q) -> list[np.ndarray]:
    """Per arm, its base, joint axes and tip, (n_i + 1, 2) m, at joint angles q (n_q,).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    q : array_like, shape (n_q,)
        Joint angles, rad.

    Returns
    -------
    list of ndarray
        One per arm, in arm order: shape (n_arm + 1, 2), m (base, joint axes, tip).
    """
    q = np.asarray(q, dtype=float)
    return [
        np.array(ArmState(arm, q[mechanism.joint_slice(arm.name)]).points, dtype=float)
        for arm in mechanism.arms
    ]


def object_outline(mechanism: Mechanism, pose) -> np.ndarray:
    """The object's outline (k, 2) m at ``pose``: the point itself, or the closed polygon
    through the grasp points of a rigid object (in grasp order, around their centroid).

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    pose : array_like, shape (pose_size,)
        Object pose, m [, rad].

    Returns
    -------
    ndarray, shape (k, 2)
        m: k = 1 for a point object, else the polygon's corners closed (its first corner
        repeated: n_grasps + 1, or 5 for a bar between two grasps).
    """
    pose = np.asarray(pose, dtype=float)
    if not isinstance(mechanism.object, RigidObject):
        return pose[None, 0:2]
    local = np.array([g.point for g in mechanism.grasps], dtype=float)
    centre = local.mean(axis=0)
    order = np.argsort(np.arctan2(local[:, 1] - centre[1], local[:, 0] - centre[0]))
    local = local[order]
    if len(local) == 2:  # a bar, drawn with a little width
        axis = local[1] - local[0]
        normal = 0.08 * np.array([-axis[1], axis[0]])
        local = np.array([local[0] - normal, local[1] - normal, local[1] + normal, local[0] + normal])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    world = local @ np.array([[c, s], [-s, c]]) + pose[0:2]
    return np.vstack([world, world[:1]])


def scene_limits(mechanism: Mechanism, theta_rows, margin: float = 0.15):
    """(low (2,), high (2,)) m enclosing every arm over the given joint-angle rows.

    Parameters
    ----------
    mechanism : Mechanism
        The chain.
    theta_rows : iterable of array_like, shape (n_q,)
        Joint angles, rad.
    margin : float
        Added on each side, as a share of the larger span.

    Returns
    -------
    low : ndarray, shape (2,)
        m.
    high : ndarray, shape (2,)
        m.
    """
    points = np.concatenate([p for q in theta_rows for p in arm_points(mechanism, q)])
    span = max(float(np.ptp(points[:, 0])), float(np.ptp(points[:, 1])), 1e-3)
    return points.min(axis=0) - margin * span, points.max(axis=0) + margin * span
