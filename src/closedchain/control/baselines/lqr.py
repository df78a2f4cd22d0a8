"""Linear state feedback designed at one operating point (LQR; baseline 6, the paper's ref. [11]).

Design (once, at construction). The operating point is the object at rest at
``p0`` (default: the path's position at half its duration or period), with
left-arm angles ``theta0`` and the static torques ``tau0`` holding it with
``F_I = F_I,d`` (:meth:`FiveBar.equilibrium_torques`). With ``s = (theta_L,
theta_L')`` and the torques as input, eq. (4) linearised there is

    ds' = A_lin ds + B_lin dtau,   A_lin = [[0, I], [J_theta, J_rate]],  B_lin = [[0], [A0]]
    dF_I = D_theta dtheta + D0 dtau

(J_theta: the gravity stiffness d(A tau0 + B)/d theta; J_rate = 0 since C is
quadratic in the rates; exact derivatives by CasADi from the model's own
A, B, D). ``control.lqr`` gives K (4 x 4) for ``dtau = -K ds`` minimising
``int ds^T Q ds + dtau^T R dtau``; the redundancy (4 torques, 2 accelerations)
is resolved by R.

Weights (matched to the computed-torque baselines' bandwidth). ``R = I``
(1/(N m)^2): plain torque deviations. ``Q = blockdiag(Kp^2 M, (Kd^2 - 2 Kp) M)``,
``M = (A0 R^-1 A0^T)^-1``, with Kp, Kd of the baselines' PD law (poles -10
and -86.67 1/s by default). Because torques act only through ``u = A0 dtau``,
the optimal torques cost ``u^T M u``, and for the double integrator
``theta'' = u`` (J_theta = 0) this Q makes the LQR closed loop exactly
``s^2 + Kd s + Kp`` on each joint (from ``Delta(s) Delta(-s) = s^4 + (2 Kp -
Kd^2) s^2 + Kp^2``). The gravity stiffness moves the poles a little;
:attr:`LQRController.closed_loop_poles` reports them. Needs ``Kd^2 >= 2 Kp``
(damping ratio >= 0.707). Both Q and R can be given instead.

Law (each sample, constant matrices):

    tau = tau_ff(t) + K (s_d - s),
    tau_ff = tau0 + Phi0^-1 [theta_d'' - J_theta dtheta_d;  F_I,d(t) - F_I0 - D_theta dtheta_d]

with ``dtheta_d = theta_d - theta0`` and ``Phi0 = [A0; D0]``: the torques that
make the *linear* model follow the reference with the force set-point (the
forces "predicted from the model", as in [11]). Away from ``p0`` the true
gravity, inertia and force map differ from the linear ones, which the paper
says degrades performance (Section III). ``condition_number`` is cond(Phi0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..._checks import as_vector
from ...errors import ParameterError
from ..controller import ControlOutput
from ._common import ComputedTorqueBase, condition_number, raise_singular, wrap

__all__ = ["LQRController", "linearize"]


def linearize(model, theta0, tau0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A_lin (4, 4), B_lin (4, 4), D_theta (2, 2), D0 (2, 4)) of eq. (4) and (6) at rest.

    At ``s = (theta0, 0)`` and torques ``tau0`` (4,): d s'/d s, d s'/d tau, and
    d F_I / d theta_L, d F_I / d tau, by CasADi differentiation of the model.
    """
    s, tau = ca.SX.sym("s", 4), ca.SX.sym("tau", 4)
    rate = ca.vertcat(s[2:4], model.joint_acceleration(s[0:2], s[2:4], tau))
    force = model.interaction_force(s[0:2], tau)
    function = ca.Function("linearization", [s, tau], [
        ca.jacobian(rate, s), ca.jacobian(rate, tau), ca.jacobian(force, s)[:, 0:2],
        ca.jacobian(force, tau)])
    point = np.concatenate([as_vector(theta0, 2, "theta0"), np.zeros(2)])
    return tuple(np.asarray(m, float) for m in function(point, as_vector(tau0, 4, "tau0")))


def _weight(value, name, shape):
    if value is None:
        return None
    matrix = np.asarray(value, dtype=float)
    if matrix.shape != shape or not np.all(np.isfinite(matrix)) or not np.allclose(matrix, matrix.T):
        raise ParameterError(f"{name}: expected a finite symmetric {shape} matrix")
    return matrix


@dataclass(frozen=True, kw_only=True)
class LQRController(ComputedTorqueBase):
    """LQR state feedback on the model linearised at one operating point (see the module doc).

    operating_point: object position p0 (2,) m at rest; default: the path's
        position at ``operating_time``.
    operating_time: s; default half the trajectory's ``duration`` or ``period``
        attribute (0 if it has neither).
    state_weight: Q (4, 4) on (theta1, theta2, theta1', theta2'); default as in the module doc.
    input_weight: R (4, 4) on the torques; default I.
    Other options (position_poles, used for the default Q) as in
    :class:`~._common.ComputedTorqueBase`.
    """

    operating_point: tuple | None = None
    operating_time: float | None = None
    state_weight: np.ndarray | None = field(default=None, compare=False)
    input_weight: np.ndarray | None = field(default=None, compare=False)
    theta0: np.ndarray = field(init=False, repr=False, compare=False)
    tau0: np.ndarray = field(init=False, repr=False, compare=False)
    force0: np.ndarray = field(init=False, repr=False, compare=False)
    a_lin: np.ndarray = field(init=False, repr=False, compare=False)
    b_lin: np.ndarray = field(init=False, repr=False, compare=False)
    force_jacobian: np.ndarray = field(init=False, repr=False, compare=False)
    phi0: np.ndarray = field(init=False, repr=False, compare=False)
    q_matrix: np.ndarray = field(init=False, repr=False, compare=False)
    r_matrix: np.ndarray = field(init=False, repr=False, compare=False)
    gain: np.ndarray = field(init=False, repr=False, compare=False)
    closed_loop_poles: np.ndarray = field(init=False, repr=False, compare=False)
    phi0_condition: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        time_op = self.operating_time
        if self.operating_point is None:
            if time_op is None:
                span = getattr(self.trajectory, "duration", None) or getattr(
                    self.trajectory, "period", None) or 0.0
                time_op = 0.5 * float(span)
            point = self.trajectory.sample(float(time_op)).position
        else:
            point = as_vector(self.operating_point, 2, "operating_point")
            object.__setattr__(self, "operating_point", tuple(point.tolist()))
        time_op = 0.0 if time_op is None else float(time_op)
        object.__setattr__(self, "operating_time", time_op)
        model = self.model
        theta0 = model.left_arm.inverse_kinematics(point)
        force0, _ = self.force_desired(time_op)
        tau0 = model.equilibrium_torques(theta0, force0, cond_limit=self.cond_limit)
        a_lin, b_lin, force_jacobian, d0 = linearize(model, theta0, tau0)
        a0 = b_lin[2:4]
        phi0 = np.vstack([a0, d0])
        cond = condition_number(phi0)
        if not cond < self.cond_limit:
            raise_singular(time_op, "Phi0 (operating point)", cond, self.cond_limit, model, theta0)
        r_matrix = _weight(self.input_weight, "input_weight", (4, 4))
        r_matrix = np.eye(4) if r_matrix is None else r_matrix
        q_matrix = _weight(self.state_weight, "state_weight", (4, 4))
        if q_matrix is None:
            velocity_weight = self.kd**2 - 2.0 * self.kp
            if velocity_weight < 0.0:
                raise ParameterError(
                    f"position_poles = {self.position_poles}: the default LQR weights need "
                    "Kd^2 >= 2 Kp (damping ratio >= 0.707); give state_weight instead")
            metric = np.linalg.inv(a0 @ np.linalg.solve(r_matrix, a0.T))
            metric = 0.5 * (metric + metric.T)
            q_matrix = np.block([[self.kp**2 * metric, np.zeros((2, 2))],
                                 [np.zeros((2, 2)), velocity_weight * metric]])
        import control  # here, not at the top: see closedchain.control.outer_loop
        gain, _, poles = control.lqr(a_lin, b_lin, q_matrix, r_matrix)
        for name, value in (("theta0", theta0), ("tau0", tau0), ("force0", force0),
                            ("a_lin", a_lin), ("b_lin", b_lin),
                            ("force_jacobian", force_jacobian), ("phi0", phi0),
                            ("q_matrix", q_matrix), ("r_matrix", r_matrix),
                            ("gain", np.asarray(gain, float)),
                            ("closed_loop_poles", np.asarray(poles)), ("phi0_condition", cond)):
            object.__setattr__(self, name, value)

    def feedforward(self, t: float, theta_d: np.ndarray) -> np.ndarray:
        """tau_ff (4,) N m: the linear model's torques for the reference and force set-point."""
        delta = wrap(theta_d[0] - self.theta0)
        stiffness, rate_gain = self.a_lin[2:4, 0:2], self.a_lin[2:4, 2:4]
        force_d, _ = self.force_desired(t)
        rhs = np.concatenate([theta_d[2] - stiffness @ delta - rate_gain @ theta_d[1],
                              force_d - self.force0 - self.force_jacobian @ delta])
        return self.tau0 + np.linalg.solve(self.phi0, rhs)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (4,) N m at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m)."""
        x = self._state(x)
        theta_d, sample = self.joint_reference(t)
        error = np.concatenate([wrap(theta_d[0] - x[0:2]), theta_d[1] - x[2:4]])
        tau = self.feedforward(t, theta_d) + self.gain @ error
        force_d, _ = self.force_desired(t)
        return ControlOutput(sample, force_d, torque=tau, condition_number=self.phi0_condition,
                             theta_desired=theta_d)
