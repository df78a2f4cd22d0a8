"""Private parts of :mod:`.closure`: the two-link solve and its segments, the pose arm, and
the layout of the chart's coordinates (:class:`_ChartLayout`, a base class of
:class:`~closedchain.model.closure.Chart`, which is the API)."""

from __future__ import annotations

import numpy as np

from .._types import Vector
from ..errors import UnreachableError
from ._ops import NUMPY, is_symbolic
from .mechanism import Arm, Mechanism

#: Relative margin inside the reachable annulus below which the inverse kinematics
#: reports a point as unreachable instead of returning a stretched/folded pose.
REACH_MARGIN = 1e-12


def _segment(arm: Arm, q, start: int, stop: int, ops):
    """Vector (link ``start``'s frame) from joint ``start``'s axis to joint ``stop``'s axis
    (``stop = n``: the tip) and the angle sum of the joints strictly between."""
    x, y, angle = 0.0, 0.0, 0.0
    for k in range(start, stop):
        if k > start:
            angle = angle + q[k] + arm.joint_offsets[k]
        length = arm.links[k].length
        if isinstance(angle, float) and angle == 0.0:
            x, y = x + length, y
        else:
            x, y = x + length * ops.cos(angle), y + length * ops.sin(angle)
    return (x, y), angle


def _polar(vector, ops):
    x, y = vector
    if not (is_symbolic(x) or is_symbolic(y)) and y == 0.0 and x > 0.0:
        return float(x), 0.0  # a straight link: no sqrt or atan2
    return ops.sqrt(x * x + y * y), ops.arctan2(y, x)


def reach_bounds(l1, l2):
    """(inner, outer): the distances |l1 - l2| and l1 + l2 (m) between which a two-link
    chain of segment lengths l1, l2 reaches (the annulus of the module docstring)."""
    return abs(l1 - l2), l1 + l2


def reach_slack(r, l1, l2, ops):
    """How far (m) a target at distance ``r`` from a two-link chain's first axis lies inside
    what its inverse kinematics accepts: ``min(r - (inner + margin), (outer - margin) - r)``
    (:func:`reach_bounds`, ``margin = REACH_MARGIN outer``). Positive exactly where
    ``inner + margin < r < outer - margin`` (an IEEE difference keeps the sign of the
    comparison); NaN where ``r`` is. Any back-end (``ops``): the numeric check decides with
    it and the compiled start reports it (:func:`~closedchain.simulation.compiled_step.
    start_function`)."""
    inner, outer = reach_bounds(l1, l2)
    margin = REACH_MARGIN * outer
    return ops.fmin(r - (inner + margin), (outer - margin) - r)


def _two_link(arm: Arm, origin, target, s1, s2, ops, what: str, axis: int, via=None):
    """(A1, psi, gamma1, gamma2, slack): world angle of segment 1, the elbow angle, the
    segments' angles in their frames (see the module docstring) and the target's
    :func:`reach_slack` (m). via: (the grasp point (2,), the name of the axis ``target``
    is) where ``target`` is not the grasp point itself but the wrist a rigid grasp puts
    there (for the message)."""
    (l1, g1), (l2, g2) = _polar(s1, ops), _polar(s2, ops)
    dx, dy = target[0] - origin[0], target[1] - origin[1]
    if not any(is_symbolic(v) for v in (dx, dy, l1, l2)):
        r = float(np.hypot(dx, dy))
        slack = reach_slack(r, l1, l2, NUMPY)
        if not slack > 0.0:
            inner, outer = reach_bounds(l1, l2)
            place = "base" if axis == 0 else f"joint {axis + 1} axis"
            point = f"({float(target[0]):.6g}, {float(target[1]):.6g}) m"
            subject = (
                f"{what} {point} is"
                if via is None
                else f"{what} ({float(via[0][0]):.6g}, {float(via[0][1]):.6g}) m puts {via[1]} at {point},"
            )
            raise UnreachableError(
                f"{subject} at distance {r:.6g} m from "
                f"the {arm.name} {place} ({float(origin[0]):.6g}, {float(origin[1]):.6g}); the "
                f"{arm.name} arm reaches only distances strictly between {inner:.6g} and "
                f"{outer:.6g} m"
            )
    else:
        slack = reach_slack(ops.sqrt(dx * dx + dy * dy), l1, l2, ops)
    cos_psi = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    psi = arm.elbow * ops.arccos(cos_psi)
    a1 = ops.arctan2(dy, dx) - ops.arctan2(l2 * ops.sin(psi), l1 + l2 * ops.cos(psi))
    return a1, psi, g1, g2, slack


def _pose_arm(mechanism: Mechanism) -> str | None:
    """The arm whose grasp alone fixes the object pose, if any (the chart's arm first)."""
    if mechanism.coordinates is not None:
        return mechanism.coordinates
    for grasp in mechanism.grasps:
        if grasp.kind.constraints == mechanism.object.pose_size:
            return grasp.arm
    return None


def _pin_pair(mechanism: Mechanism):
    first = mechanism.grasps[0]
    second = next(g for g in mechanism.grasps[1:] if g.point != first.point)
    return first, second


class _ChartLayout:
    """The layout of :class:`~.closure.Chart`'s coordinates s (a base class; its fields are
    Chart's): s to (q, pose) and back."""

    # Chart's fields, declared for the type checker (set by Chart.__init__)
    mechanism: Mechanism
    arm: str | None
    motion_indices: list[int]

    def _unpack(self, s):
        """(q, pose) lists of chart values s (or of their rates): the chart arm's and the
        self-motion joints set, the others None; pose None on an arm chart (it follows
        from the chart arm's joints)."""
        mech = self.mechanism
        q = [None] * mech.joint_count
        if self.arm is None:
            pose, offset = [s[i] for i in range(mech.object.pose_size)], mech.object.pose_size
        else:
            sl = mech.joint_slice(self.arm)
            for offset, k in enumerate(range(sl.start, sl.stop)):
                q[k] = s[offset]
            pose, offset = None, sl.stop - sl.start
        for i, index in enumerate(self.motion_indices):
            q[index] = s[offset + i]
        return q, pose

    def from_configuration(self, q: Vector, pose: Vector) -> list:
        """Chart coordinates of a configuration: the inverse of :meth:`configuration`.

        Parameters
        ----------
        q : sequence, shape (n_q,)
            Joint angles, rad.
        pose : sequence, shape (pose_size,)
            Object pose, m [, rad].

        Returns
        -------
        list, shape (mobility,)
            s.
        """
        if self.arm is None:
            head = list(pose)
        else:
            head = [q[k] for k in range(*self.mechanism.joint_slice(self.arm).indices(len(q)))]
        return head + [q[k] for k in self.motion_indices]

    def acceleration(self, q_ddot: Vector, pose_ddot: Vector) -> list:
        """Chart accelerations from all joints' and the object's accelerations.

        Parameters
        ----------
        q_ddot : sequence, shape (n_q,)
            rad/s^2.
        pose_ddot : sequence, shape (pose_size,)
            m/s^2 [, rad/s^2].

        Returns
        -------
        list, shape (mobility,)
            s''.
        """
        return self.from_configuration(q_ddot, pose_ddot)
