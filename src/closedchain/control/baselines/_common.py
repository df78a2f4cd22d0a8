"""Shared pieces of the baseline controllers: PD gains, joint reference, singularity checks.

Every baseline uses the paper's joint reference (Yun & Kumar 1991, Fig. 3):
the desired object motion ``p_d, v_d, a_d, j_d`` turned into ``theta_d`` and
its first three derivatives by the left arm's inverse kinematics, exactly as
:meth:`closedchain.TrajectoryForceController.joint_reference` does.

Fair tuning (the same convergence where it is meaningful). The paper's
position loop is a triple integrator with error poles ``-10`` and
``-86.67 +/- 50j`` (:data:`~closedchain.control.outer_loop.PAPER_POSITION_POLES`).
A computed-torque law commands the acceleration, so its joint error obeys a
second-order equation ``e'' + Kd e' + Kp e = 0``. The default places its two
poles at ``-10`` and ``-86.67`` (:data:`DEFAULT_PD_POLES`): ``Kp = 866.7 1/s^2``,
``Kd = 96.67 1/s``. It keeps the paper's dominant pole, which sets how fast an
initial error dies (2 % of an initial position error remains after 0.403 s,
against 0.409 s for the paper's loop), and keeps the decay rate of the paper's
fast pair (its real part, -86.67 1/s) as the fast pole. Two other candidates
were rejected: a double pole at -10 (``Kp = 100, Kd = 20``) settles in
0.58 s, slower than the paper; matching the fast pair itself
(``Kp = 10012, Kd = 173.3``) settles in 0.043 s, ten times faster than the
paper, with more torque. The price of matching settling time is
a lower feedback bandwidth: the -3 dB bandwidth of ``(Kd s + Kp) / (s^2 + Kd s
+ Kp)`` is 106 rad/s, against 242 rad/s for the paper's
``(k2 s^2 + k1 s + k0) / (s^3 + k2 s^2 + k1 s + k0)``. So where robustness to
model error is compared, also run ``position_poles=(-86.67+50j, -86.67-50j)``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Callable

import numpy as np

from ..._checks import as_vector
from ...errors import ClosedChainError, ParameterError, SingularConfigurationError
from ...model import FiveBar
from ...trajectories import Trajectory, TrajectorySample
from ..controller import DEFAULT_COND_LIMIT, ConstantForce, condition_number, joint_reference

__all__ = ["DEFAULT_PD_POLES", "PAPER_TORQUE_LIMIT", "ComputedTorqueBase", "condition_number",
           "pd_gains", "raise_singular", "wrap"]

#: Poles (1/s) of each joint's error under the computed-torque baselines (see module doc).
DEFAULT_PD_POLES = (-10.0, -86.67)
#: The paper's actuator limit, N m, on every joint (Section IV).
PAPER_TORQUE_LIMIT = 150.0
STATE_SIZE = 8


def pd_gains(poles) -> tuple[float, float]:
    """(Kp 1/s^2, Kd 1/s) so that ``s^2 + Kd s + Kp`` has roots ``poles`` (two, 1/s).

    The poles must have negative real parts and be real or a conjugate pair.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (2,):
        raise ParameterError(f"position_poles = {poles.tolist()}: expected two poles (1/s)")
    if not np.all(np.isfinite(poles)) or np.any(poles.real >= 0.0):
        raise ParameterError(f"position_poles = {poles.tolist()}: expected two poles with "
                             "negative real part (1/s)")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj())):
        raise ParameterError(f"position_poles = {poles.tolist()}: expected two real poles "
                             "or a conjugate pair")
    return float((poles[0] * poles[1]).real), float(-(poles[0] + poles[1]).real)


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi) rad (the same wrap as the paper's controller)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def raise_singular(t: float, what: str, cond: float, limit: float, model: FiveBar, theta_L):
    """Raise :class:`SingularConfigurationError` naming t, the configuration and cond(what)."""
    try:
        theta = np.concatenate([theta_L, model.right_angles(theta_L)])
    except ClosedChainError:   # the closure itself is lost: name the left arm only
        theta = np.asarray(theta_L)
    raise SingularConfigurationError(
        f"t = {t:.6g} s: {what} is singular at theta = "
        f"({', '.join(f'{a:.6g}' for a in theta)}) rad: cond({what}) = {cond:.3g} > "
        f"limit {limit:.3g} (an arm is stretched or folded)")


def positive_option(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} = {value!r}: expected a positive number ({unit})")
    return float(value)


@dataclass(frozen=True)
class ComputedTorqueBase:
    """Fields and helpers shared by the torque-commanding baselines (frozen).

    model: the controller's nominal :class:`FiveBar`.  trajectory: desired object motion.
    force_setpoint: callable t -> (F_I,d (2,) N, dF_I,d/dt (2,) N/s).
    position_poles: the two poles (1/s) of each joint's error, see the module doc.
    cond_limit: the largest condition number accepted of the matrix a law
        inverts (and of the desired left-arm Jacobian), default 1e6.
    """

    model: FiveBar
    trajectory: Trajectory
    _: KW_ONLY
    force_setpoint: Callable[[float], tuple] = field(default_factory=ConstantForce)
    position_poles: tuple = DEFAULT_PD_POLES
    cond_limit: float = DEFAULT_COND_LIMIT
    kp: float = field(init=False, repr=False, compare=False)
    kd: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.model, FiveBar):
            raise ParameterError(f"model = {self.model!r}: expected a FiveBar")
        if not callable(getattr(self.trajectory, "sample", None)):
            raise ParameterError(f"trajectory = {self.trajectory!r}: expected an object with "
                                 "sample(t)")
        if not callable(self.force_setpoint):
            raise ParameterError(f"force_setpoint = {self.force_setpoint!r}: expected a "
                                 "callable of t")
        kp, kd = pd_gains(self.position_poles)
        object.__setattr__(self, "position_poles", tuple(
            complex(p) if complex(p).imag else float(complex(p).real) for p in self.position_poles))
        object.__setattr__(self, "cond_limit", positive_option(self.cond_limit, "cond_limit", "-"))
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)

    def joint_reference(self, t: float) -> tuple[np.ndarray, TrajectorySample]:
        """theta_d and its first three derivatives as rows of a (4, 2) array, and the sample."""
        return joint_reference(self.model, self.trajectory, t, cond_limit=self.cond_limit)

    def acceleration_command(self, theta_d: np.ndarray, x: np.ndarray) -> np.ndarray:
        """a_cmd = theta_d'' + Kd (theta_d' - theta') + Kp wrap(theta_d - theta) (2,) rad/s^2."""
        return theta_d[2] + self.kd * (theta_d[1] - x[2:4]) + self.kp * wrap(theta_d[0] - x[0:2])

    def force_desired(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        force, rate = self.force_setpoint(t)
        return as_vector(force, 2, "force set-point"), as_vector(rate, 2, "force set-point rate")

    def _state(self, x) -> np.ndarray:
        return as_vector(x, STATE_SIZE, "x")

    def __call__(self, t: float, x) -> np.ndarray:
        """Torques (4,) N m at time t (s) and state x (8,)."""
        return self.evaluate(t, x).torque
