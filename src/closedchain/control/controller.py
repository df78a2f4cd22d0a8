"""The paper's controller: linearizing feedback plus the linear outer loop.

Yun & Kumar (1991), Fig. 3: the Cartesian object trajectory is turned into
theta_d and its first three derivatives by the left arm's inverse kinematics;
the outer loop (:mod:`.outer_loop`) produces v; the linearizing feedback
(:mod:`.linearizing`) turns v into the torque rates u = tau_dot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .._checks import as_vector
from ..errors import ClosedChainError, SingularConfigurationError
from ..model import FiveBar
from ..trajectories import Trajectory, TrajectorySample
from .linearizing import STATE_SIZE, LinearizingFeedback
from .outer_loop import OuterLoop

__all__ = ["ConstantForce", "ControlOutput", "Controller", "TrajectoryForceController",
           "DEFAULT_COND_LIMIT", "condition_number", "joint_reference"]

#: Largest condition number of Phi accepted before the controller refuses to
#: act. The paper's paths stay below ~2e2 (the line's start, a near-folded left
#: elbow, is the worst); cond ~ 1e6 means an elbow within ~1e-4 rad of
#: stretched/folded, where the torques needed grow without bound.
DEFAULT_COND_LIMIT = 1e6


@dataclass(frozen=True)
class ConstantForce:
    """Constant interaction-force set-point F_I,d (2,) N (default: the paper's (1.0, 1.5))."""

    value: tuple[float, float] = (1.0, 1.5)

    def __post_init__(self):
        object.__setattr__(self, "value", tuple(as_vector(self.value, 2, "force_setpoint").tolist()))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(F_I,d (2,) N, dF_I,d/dt (2,) N/s) at time t (s)."""
        return np.asarray(self.value), np.zeros(2)


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of a controller (any controller the simulator runs).

    reference: the desired Cartesian sample.  force_desired: F_I,d (2,) N.
    Exactly one actuation: ``u``, torque rates (4,) N m/s, integrated by the
    plant's torque states (the paper's dynamic extension), or ``torque``,
    torques (4,) N m that replace the torque state at once (computed-torque
    style controllers; held over the period, clipped at the limit).
    condition_number: of the matrix the law inverts (cond(Phi) for the paper's).
    The paper's controller also reports v (4,), z (8,, eq. (17)) and
    theta_desired (4, 2): theta_d and its three derivatives.
    """

    reference: TrajectorySample
    force_desired: np.ndarray
    u: np.ndarray | None = None
    torque: np.ndarray | None = None
    condition_number: float = 1.0
    v: np.ndarray | None = None
    z: np.ndarray | None = None
    theta_desired: np.ndarray | None = None

    def __post_init__(self):
        if (self.u is None) == (self.torque is None):
            raise ValueError("a ControlOutput carries exactly one of u (torque rates) or torque")


class Controller(Protocol):
    """What :func:`closedchain.simulate` runs: ``evaluate(t, x) -> ControlOutput``.

    x = [theta1, theta2, theta1_dot, theta2_dot, tau1..tau4] (8,): the measured
    left-arm state and the plant's present torque state. ``force_setpoint(t)``
    gives (F_I,d, dF_I,d/dt) (the simulator uses it for the initial torques).
    """

    force_setpoint: Callable[[float], tuple]

    def evaluate(self, t: float, x) -> ControlOutput: ...


def joint_reference(model: FiveBar, trajectory: Trajectory, t: float, *,
                    cond_limit: float = DEFAULT_COND_LIMIT) -> tuple[np.ndarray, TrajectorySample]:
    """The desired joint motion at t (s): theta_d and its first three derivatives as rows of a
    (4, 2) array (rad, rad/s, rad/s^2, rad/s^3), from the left arm's inverse kinematics of the
    Cartesian sample of ``trajectory`` (also returned). Every controller here uses it."""
    sample = trajectory.sample(t)
    rows = model.left_arm.inverse_kinematics_derivatives(
        sample.position, sample.velocity, sample.acceleration, sample.jerk, cond_limit=cond_limit)
    return np.array(rows), sample


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def condition_number(matrix) -> float:
    """2-norm condition number sigma_max / sigma_min of ``matrix`` (n, n); inf for a
    non-finite or singular matrix (where numpy's SVD would raise or divide by zero)."""
    matrix = np.asarray(matrix, dtype=float)
    if not np.all(np.isfinite(matrix)):
        return float("inf")
    singular = np.linalg.svd(matrix, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0.0 else float("inf")


@dataclass(frozen=True)
class TrajectoryForceController:
    """u = alpha(x) + beta(x) v with v from pole placement, for a Cartesian path and a force set-point.

    model: the controller's nominal FiveBar (its object mass may differ from the plant's).
    trajectory: desired object motion (see :mod:`closedchain.trajectories`).
    outer_loop: poles and force gain (default: the paper's).
    force_setpoint: callable t -> (F_I,d, dF_I,d/dt), each (2,) (default: ConstantForce()).
    cond_limit: the largest cond(Phi) accepted, see :data:`DEFAULT_COND_LIMIT`.
    """

    model: FiveBar
    trajectory: Trajectory
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: Callable[[float], tuple] = field(default_factory=ConstantForce)
    cond_limit: float = DEFAULT_COND_LIMIT
    linearization: LinearizingFeedback = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "linearization", LinearizingFeedback(self.model))

    def joint_reference(self, t: float) -> tuple[np.ndarray, TrajectorySample]:
        """theta_d and its first three derivatives as rows of a (4, 2) array, and the Cartesian sample."""
        return joint_reference(self.model, self.trajectory, t, cond_limit=self.cond_limit)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Full controller output at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m).

        Raises :class:`SingularConfigurationError` naming t, the configuration
        and cond(Phi) when cond(Phi) exceeds ``cond_limit``.
        """
        x = as_vector(x, STATE_SIZE, "x")
        phi, drift, z = self.linearization.evaluate(x)
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            closed = True
            try:
                theta = np.concatenate([x[0:2], self.model.right_angles(x[0:2])])
            except ClosedChainError:   # the closure itself is lost: name the left arm only
                theta, closed = x[0:2], False
            why = ("an arm is stretched or folded" if closed and np.all(np.isfinite(phi)) else
                   "Phi is not finite: the right arm cannot reach these left-arm angles' tip")
            raise SingularConfigurationError(
                f"t = {t:.6g} s: decoupling matrix Phi is singular at theta = "
                f"({', '.join(f'{a:.6g}' for a in theta)}) rad: cond(Phi) = {cond:.3g} > "
                f"limit {self.cond_limit:.3g} ({why})")
        theta_d, sample = self.joint_reference(t)
        error = _wrap(theta_d[0] - z[[0, 3]])
        error_dot = theta_d[1] - z[[1, 4]]
        error_ddot = theta_d[2] - z[[2, 5]]
        force_d, force_d_dot = (np.asarray(f, float) for f in self.force_setpoint(t))
        v = np.concatenate([
            self.outer_loop.position_input(error, error_dot, error_ddot, theta_d[3]),
            self.outer_loop.force_input(z[6:8], force_d, force_d_dot),
        ])
        u = np.linalg.solve(phi, v - drift)
        return ControlOutput(sample, force_d, u=u, condition_number=cond, v=v, z=z,
                             theta_desired=theta_d)

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (4,) N m/s at time t (s) and state x (8,)."""
        return self.evaluate(t, x).u
