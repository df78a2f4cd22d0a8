"""Desired outputs and their derivatives from a task: object path, squeeze, self-motion.

Yun & Kumar (1991), Fig. 3: the Cartesian task is turned into the desired outputs. For
the object's pose as motion output this is the trajectory itself; for an arm's joints
(the paper's theta1, theta2) it is that arm's inverse kinematics
(:func:`closedchain.model.closure.arm_inverse_kinematics`) of the grasp pose the object's
desired pose demands, differentiated three times by forward-mode AD along the jet
``(p, p', p'', p''')``: ``d/dt e(z) = (de/dz) z'`` with ``z' = (p', p'', p''', 0)``, exact
for the first three derivatives (one equation, not a second hand-written chain).

A reference sample (:class:`ChannelReference`) holds the third-order channels' y_d and
its three derivatives and the internal channels' t_d and t_d'; :meth:`vector` flattens
it into the compiled law's input ``[y_d, y_d', y_d'', y_d''', t_d, t_d']``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from .._checks import as_vector
from ..errors import ParameterError, SingularConfigurationError
from ..model._numeric import FastFunction
from ..model._ops import ops_for
from ..model.closure import arm_inverse_kinematics
from ..model.mechanism import Mechanism
from ..model.planar import ArmState, grasp_point_terms
from ..trajectories import Trajectory, TrajectorySample
from .outputs import ChannelKind, ExtendedSystem

__all__ = [
    "ChannelReference",
    "ConstantForce",
    "ConstantSetpoint",
    "ReferenceGenerator",
    "arm_reference_function",
    "checked_setpoints",
]


def _values(value, name: str, unit: str, *, allow_empty: bool = False) -> tuple[float, ...]:
    """A sequence of finite real numbers as a tuple (ShapeError/ParameterError naming ``name``)."""
    raw = np.asarray(value, dtype=object) if not isinstance(value, (str, bytes)) else None
    if raw is not None and raw.ndim == 0:
        raw = raw.reshape(1)
    if raw is None or raw.ndim != 1 or (raw.size == 0 and not allow_empty):
        raise ParameterError(f"{name} = {value!r}: expected a sequence of numbers ({unit})")
    return tuple(as_vector(list(raw), raw.size, name).tolist()) if raw.size else ()


@dataclass(frozen=True)
class ConstantForce:
    """Constant internal-force set-point t_d.

    Parameters
    ----------
    value : tuple of float, shape (n_int,)
        N, or N m for internal moments; the default is the paper's F_I,d = (1.0, 1.5) N.

    Raises
    ------
    ParameterError
        Not a non-empty sequence of finite numbers.
    """

    value: tuple[float, ...] = (1.0, 1.5)

    def __post_init__(self):
        object.__setattr__(self, "value", _values(self.value, "force_setpoint", "N, N m"))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The set-point and its rate at a time.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        t_d : ndarray, shape (n_int,)
            N [, N m].
        t_d_dot : ndarray, shape (n_int,)
            Zeros, N/s [, N m/s].
        """
        value = np.asarray(self.value)
        return value, np.zeros_like(value)


@dataclass(frozen=True)
class ConstantSetpoint:
    """Constant self-motion joint angles.

    Parameters
    ----------
    value : tuple of float, shape (n_self,)
        rad, one per self-motion joint.
    """

    value: tuple[float, ...] = ()

    def __post_init__(self):
        object.__setattr__(
            self, "value", _values(self.value, "self_motion_setpoint", "rad", allow_empty=True)
        )

    def __call__(self, t: float) -> np.ndarray:
        """The set-point's jet at a time.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ndarray, shape (4, n_self)
            Rows: angles (rad), rates, accelerations, jerks (zeros).
        """
        rows = np.zeros((4, len(self.value)))
        rows[0] = self.value
        return rows


def checked_setpoints(
    system: ExtendedSystem, force_setpoint: Callable, self_motion_setpoint
) -> Callable | None:
    """Check a controller's set-points against its channels.

    Parameters
    ----------
    system : ExtendedSystem
    force_setpoint : callable
        t -> (t_d, t_d'); ``force_setpoint(0)`` must give one value per internal coordinate.
    self_motion_setpoint : callable or sequence of float or None
        t -> (4, n_self), or angles (rad).

    Returns
    -------
    callable or None
        The self-motion set-point as a callable t -> (4, n_self) (a sequence of angles
        wrapped in :class:`ConstantSetpoint`; None where the chain has no self-motion and
        none is given).

    Raises
    ------
    ParameterError
        A count that does not match the channels, a missing self-motion set-point.
    """
    names = [c.name for c in system.channels if c.kind is ChannelKind.INTERNAL]
    force, _ = force_setpoint(0.0)
    if np.shape(force) != (len(names),):
        raise ParameterError(
            f"force_setpoint = {np.asarray(force).tolist()}: expected {len(names)} values, "
            f"one per internal coordinate ({', '.join(names)})"
        )
    joints, setpoint = system.mechanism.self_motion, self_motion_setpoint
    if joints and setpoint is None:
        raise ParameterError(f"self_motion_setpoint: missing; expected angles (rad) for {', '.join(joints)}")
    if setpoint is not None and not callable(setpoint):
        setpoint = ConstantSetpoint(setpoint)
    if joints and np.shape(setpoint(0.0)) != (4, len(joints)):
        raise ParameterError(f"self_motion_setpoint: expected {len(joints)} angles for {', '.join(joints)}")
    return setpoint


@dataclass(frozen=True)
class ChannelReference:
    """Desired outputs at one instant.

    Attributes
    ----------
    third : ndarray, shape (4, n_third)
        y_d and its first three derivatives of the third-order channels (motion, then
        self-motion): m or rad, per s, s^2, s^3.
    internal : ndarray, shape (2, n_int)
        t_d (N [, N m]) and t_d' (per s).
    sample : TrajectorySample
        The task's trajectory sample.
    cond : float
        Condition number of the map from the pose to the outputs (the motion arm's tip
        Jacobian; 1 for the pose itself).
    """

    third: np.ndarray
    internal: np.ndarray
    sample: TrajectorySample
    cond: float = 1.0

    def vector(self) -> np.ndarray:
        """The compiled law's reference input: [y_d, y_d', y_d'', y_d''', t_d, t_d'] flattened.

        Returns
        -------
        ndarray, shape (4 n_third + 2 n_int,)
        """
        return np.concatenate([self.third.ravel(), self.internal.ravel()])


@functools.lru_cache(maxsize=32)
def _fast_arm_reference(mechanism: Mechanism, arm_name: str) -> FastFunction:
    return FastFunction(arm_reference_function(mechanism, arm_name))


@functools.lru_cache(maxsize=32)
def arm_reference_function(mechanism: Mechanism, arm_name: str) -> ca.Function:
    """The arm's joint angles and three derivatives for a pose jet, and its tip Jacobian.

    Parameters
    ----------
    mechanism : Mechanism
    arm_name : str

    Returns
    -------
    casadi.Function
        ``reference(jet (4 pose_size,)) -> (joints (4, n_arm), jacobian (c, n_arm))``: rad
        and per s, s^2, s^3; m/rad (and a row of ones for a rigid grasp).
    """
    arm = mechanism.arm(arm_name)
    grasp = mechanism.grasp_of(arm_name)
    size = mechanism.object.pose_size
    jet = ca.SX.sym("jet", 4 * size)
    rates = ca.vertcat(jet[size:], ca.SX(size, 1))
    pose = [jet[i] for i in range(size)]
    target, _, _ = grasp_point_terms(mechanism.object, grasp, pose, [0.0] * size, ops_for(jet))
    joints = arm_inverse_kinematics(
        arm, grasp.kind, target, list(range(arm.joint_count)), [0.0] * arm.joint_count, what="desired pose"
    )
    rows: list = [ca.vertcat(*joints)]
    for _ in range(3):
        rows.append(ca.jtimes(rows[-1], jet, rates))
    jacobian = ArmState(arm, joints).tip_jacobian(grasp.kind)
    jacobian = ca.vertcat(*[ca.horzcat(*row) for row in jacobian])
    return ca.Function("arm_reference", [jet], [ca.horzcat(*rows).T, jacobian], {"cse": True})


#: Reference samples kept per generator (:meth:`ReferenceGenerator.sample`): 10 s at 1 kHz.
MEMO_SIZE = 10_000
_MEMOS: dict = {}


def _memo_of(generator) -> dict:
    """The samples kept for generators equal to ``generator`` (its own dict where it is
    not hashable: a set-point that is a plain function compares by identity)."""
    try:
        hash(generator)
    except TypeError:
        return {}
    if generator not in _MEMOS and len(_MEMOS) >= 32:
        _MEMOS.clear()
    return _MEMOS.setdefault(generator, {})


@dataclass(frozen=True)
class ReferenceGenerator:
    """The desired outputs of ``system`` for a task (see the module docstring).

    Parameters
    ----------
    system : ExtendedSystem
    trajectory : Trajectory
        The object's desired motion.
    force_setpoint : callable
        t -> (t_d, t_d'), each (n_int,).
    self_motion_setpoint : callable, optional
        t -> (4, n_self) rows, or None for a chain without self-motion.
    cond_limit : float
        The largest condition number of the reference map accepted.
    """

    system: ExtendedSystem
    trajectory: Trajectory
    force_setpoint: Callable = field(default_factory=ConstantForce)
    self_motion_setpoint: Callable | None = None
    cond_limit: float = 1e6
    _memo: dict | None = field(default=None, init=False, repr=False, compare=False)

    def _unreachable(self, t: float, pose) -> None:
        """Raise the numeric inverse kinematics' UnreachableError for the desired pose."""
        mechanism = self.system.mechanism
        arm, grasp = mechanism.arm(self.system.motion), mechanism.grasp_of(self.system.motion)
        target, _, _ = grasp_point_terms(mechanism.object, grasp, list(pose), [0.0] * len(pose))
        what = f"desired pose at t = {t:.6g} s"
        if len(pose) != 2:  # a rigid object's grasp point is not its pose
            what += f": its {arm.name} grasp point"
        arm_inverse_kinematics(
            arm,
            grasp.kind,
            [float(v) for v in target],
            list(range(arm.joint_count)),
            [0.0] * arm.joint_count,
            what=what,
        )
        raise SingularConfigurationError(
            f"t = {t:.6g} s: the {arm.name} arm's desired pose gives non-finite joint angles"
        )

    def __getstate__(self) -> dict:
        """Pickled without its kept samples (a worker process keeps its own)."""
        return {**self.__dict__, "_memo": None}

    def sample(self, t: float) -> ChannelReference:
        """The reference at a time.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ChannelReference

        Raises
        ------
        SingularConfigurationError
            The motion arm's desired pose is singular (cond of its tip Jacobian over
            ``cond_limit``) or gives non-finite joint angles.
        UnreachableError
            The motion arm cannot reach the desired pose's grasp point.

        Notes
        -----
        Samples are kept (read-only arrays, at most :data:`MEMO_SIZE` per generator) and
        shared by every equal generator in the process: a study that runs many controllers
        of one task on one time grid computes each sample once. The trajectory and the
        set-points are functions of t, so a kept sample is the one that would be computed.
        """
        memo = self._memo
        if memo is None:
            memo = _memo_of(self)
            object.__setattr__(self, "_memo", memo)
        kept = memo.get(t)
        if kept is not None:
            return kept
        reference = self._sample(t)
        for array in (reference.third, reference.internal):
            array.setflags(write=False)
        if len(memo) >= MEMO_SIZE:
            memo.clear()
        memo[t] = reference
        return reference

    def _sample(self, t: float) -> ChannelReference:
        system = self.system
        sample = self.trajectory.sample(t)
        jet = sample.pose_jet(system.mechanism.object.pose_size)
        cond = 1.0
        if system.motion == "object":
            motion = jet
        else:
            rows, jacobian = _fast_arm_reference(system.mechanism, system.motion)(jet.ravel())
            motion = np.atleast_2d(rows)
            if not (np.all(np.isfinite(motion)) and np.all(np.isfinite(np.asarray(jacobian)))):
                self._unreachable(t, jet[0])
            singular = np.linalg.svd(np.asarray(jacobian), compute_uv=False)
            cond = float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")
            if not cond < self.cond_limit:
                raise SingularConfigurationError(
                    f"t = {t:.6g} s: the {system.motion} arm's desired pose is singular: joints "
                    f"({', '.join(f'{a:.6g}' for a in motion[0])}) rad, cond = {cond:.3g} > "
                    f"{self.cond_limit:.3g} (arm stretched or folded)"
                )
            motion = motion.copy()
            motion[0] = np.angle(np.exp(1j * motion[0]))  # angles wrapped to (-pi, pi]
        blocks = [motion]
        if system.count(ChannelKind.SELF_MOTION):
            blocks.append(np.asarray(self.self_motion_setpoint(t), dtype=float))  # type: ignore[misc]  # set
        force, force_dot = (np.asarray(f, dtype=float) for f in self.force_setpoint(t))
        return ChannelReference(np.hstack(blocks), np.vstack([force, force_dot]), sample, cond)
