"""Linear state feedback designed at one operating point (LQR; baseline 6, the paper's ref. [11]).

Design (once, at construction). The operating point is the object at rest at the pose
``p0`` (default: the path's pose at half its duration or period), the self-motion joints
at their set-point, all joints ``q0`` from the closure, and the static torques ``tau0``
holding it there with ``t = t_d`` (:func:`closedchain.model.statics.static_torques`; for
the paper's five-bar :meth:`FiveBar.equilibrium_torques`). The state is that of the
third-order channels, ``s = (y, y')`` (m = n_third coordinates: the paper's theta_L, or
the object pose and the self-motion joints), which are the chain's independent
coordinates (:class:`~closedchain.model.closure.Chart`: the other joints follow from the
closure). With the torques as input, ``y'' = A(s) tau + B(s)`` linearised there is

    ds' = A_lin ds + B_lin dtau,   A_lin = [[0, I], [J_y, J_rate]],  B_lin = [[0], [A0]]
    dt  = D_y dy + D0 dtau

(J_y: the gravity stiffness d(A tau0 + B)/dy; J_rate = 0 since the velocity terms are
quadratic; exact derivatives by CasADi of :func:`~closedchain.model.dynamics.chain_dynamics`
through the chart). ``control.lqr`` gives K (n_q x 2m) for ``dtau = -K ds`` minimising
``int ds^T Q ds + dtau^T R dtau``; the redundancy (n_q torques, m accelerations) is
resolved by R.

Weights (matched to the computed-torque baselines' bandwidth). ``R = I``
(1/(N m)^2): plain torque deviations. ``Q = blockdiag(Kp^2 M, (Kd^2 - 2 Kp) M)``,
``M = (A0 R^-1 A0^T)^-1``, with Kp, Kd of the baselines' PD law (poles -10
and -86.67 1/s by default). Because torques act only through ``u = A0 dtau``,
the optimal torques cost ``u^T M u``, and for the double integrator
``y'' = u`` (J_y = 0) this Q makes the LQR closed loop exactly
``s^2 + Kd s + Kp`` on each channel (from ``Delta(s) Delta(-s) = s^4 + (2 Kp -
Kd^2) s^2 + Kp^2``). The gravity stiffness moves the poles a little;
:attr:`LQRController.closed_loop_poles` reports them. Needs ``Kd^2 >= 2 Kp``
(damping ratio >= 0.707). Both Q and R can be given instead.

Law (each sample, constant matrices):

    tau = tau_ff(t) + K (s_d - s),
    tau_ff = tau0 + Phi0^-1 [y_d'' - J_y dy_d - J_rate y_d';  t_d(t) - t0 - D_y dy_d]

with ``dy_d = y_d - y0`` and ``Phi0 = [A0; D0]`` (square: the channel counts add up to
n_q): the torques that make the *linear* model follow the reference with the force
set-point (the forces "predicted from the model", as in [11]). Away from ``p0`` the true
gravity, inertia and force map differ from the linear ones, which the paper says
degrades performance (Section III). ``condition_number`` is cond(Phi0).

It carries over to any chain whose operating point is not singular (the linearisation
needs only the chart and the chain's dynamics).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..._checks import as_vector
from ...errors import ParameterError
from ...model._ops import ops_for
from ...model.closure import Chart
from ...model.dynamics import chain_dynamics
from ...model.internal import internal_matrix
from ...model.statics import assemble, static_torques
from ..controller import ControlOutput
from ._common import ComputedTorqueBase, TorqueGraph, condition_number, raise_singular
from ._generic import concat, const, matvec, solve, wrap_channels

__all__ = ["LQRController", "linearize"]


def _chart(system) -> Chart:
    """The chart whose coordinates are the system's third-order outputs."""
    mech = system.mechanism
    coordinates = None if system.motion == "object" else system.motion
    if mech.coordinates != coordinates:
        mech = dataclasses.replace(mech, coordinates=coordinates)
    chart = Chart(mech)
    assert list(chart.names) == [system.channels[i].name for i in system.third_order]
    return chart


def linearize(system, y0, tau0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A_lin (2m, 2m), B_lin (2m, n_q), D_y (n_int, m), D0 (n_int, n_q)) at rest.

    At ``s = (y0, 0)`` and torques tau0: d s'/d s, d s'/d tau, and d t / d y, d t / d tau,
    by CasADi differentiation of the model (m = n_third).

    Parameters
    ----------
    system : ExtendedSystem
        The channels (:class:`~closedchain.control.outputs.ExtendedSystem`).
    y0 : array_like, shape (n_third,)
        Its third-order outputs at the operating point: m or rad.
    tau0 : array_like, shape (n_q,)
        N m.

    Returns
    -------
    a_lin : ndarray, shape (2 n_third, 2 n_third)
        ``[[0, I], [J_y, J_rate]]``: 1/s, 1/s^2.
    b_lin : ndarray, shape (2 n_third, n_q)
        ``[[0], [A0]]``: (m/s^2 or rad/s^2) per N m.
    force_jacobian : ndarray, shape (n_int, n_third)
        D_y: N (N m) per m or rad.
    d0 : ndarray, shape (n_int, n_q)
        D0 = dt/dtau: N (N m) per N m.

    Raises
    ------
    ShapeError
        y0 or tau0 of the wrong size or not finite.
    """
    chart = _chart(system)
    mech = chart.mechanism
    m, n, size = chart.size, mech.joint_count, mech.object.pose_size
    s, tau = ca.SX.sym("s", 2 * m), ca.SX.sym("tau", n)
    ops = ops_for(s)
    q, pose = chart.configuration(s[0:m])
    q_dot, pose_dot = chart.rates(q, pose, s[m:])
    q, q_dot, pose, pose_dot = (ops.vector(v) for v in (q, q_dot, pose, pose_dot))
    motion = chain_dynamics(mech, q, q_dot, pose, pose_dot, tau)
    accel = chart.acceleration(
        [motion.q_ddot[k] for k in range(n)], [motion.pose_ddot[k] for k in range(size)]
    )
    rate = ca.vertcat(s[m:], ops.vector(accel))
    force = internal_matrix(mech, system.internal_forces, pose) @ ca.vertcat(*motion.wrenches)
    function = ca.Function(
        "linearization",
        [s, tau],
        [
            ca.jacobian(rate, s),
            ca.jacobian(rate, tau),
            ca.jacobian(force, s)[:, 0:m],
            ca.jacobian(force, tau),
        ],
    )
    point = np.concatenate([as_vector(y0, m, "y0"), np.zeros(m)])
    a_s, b_s, c_s, d_s = (np.asarray(v, float) for v in function(point, as_vector(tau0, n, "tau0")))
    return a_s, b_s, c_s, d_s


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

    Other options (position_poles, used for the default Q) as in
    :class:`~._common.ComputedTorqueBase`.

    Parameters
    ----------
    operating_point : sequence of float, optional
        The object's pose p0 at rest (2 values, or 3 for a rigid object), m [, rad];
        default: the path's pose at ``operating_time``.
    operating_time : float, optional
        s; default half the trajectory's ``duration`` or ``period`` attribute (0 if it
        has neither). The self-motion set-point and t_d are taken there.
    state_weight : array_like, shape (2 n_third, 2 n_third), optional
        Q on (y, y') of the third-order channels; default as in the module doc.
    input_weight : array_like, shape (n_q, n_q), optional
        R on the torques, 1/(N m)^2; default I.

    Attributes
    ----------
    y0 : ndarray, shape (n_third,)
        The outputs at the operating point: m or rad.
    q0 : ndarray, shape (n_q,)
        rad.
    pose0 : ndarray, shape (pose_size,)
        m [, rad].
    tau0 : ndarray, shape (n_q,)
        The static torques there, N m.
    force0 : ndarray, shape (n_int,)
        t_d at ``operating_time``, N [N m].
    a_lin, q_matrix : ndarray, shape (2 n_third, 2 n_third)
        A_lin and Q (:func:`linearize`).
    b_lin : ndarray, shape (2 n_third, n_q)
        B_lin.
    force_jacobian : ndarray, shape (n_int, n_third)
        D_y.
    phi0, r_matrix : ndarray, shape (n_q, n_q)
        ``Phi0 = [A0; D0]`` (n_third + n_int = n_q rows) and R.
    gain : ndarray, shape (n_q, 2 n_third)
        K: N m per m, rad (and per m/s, rad/s).
    closed_loop_poles : ndarray, shape (2 n_third,)
        1/s, complex.
    phi0_condition : float
        cond(Phi0).

    Raises
    ------
    ParameterError
        A bad weight or operating point, default weights with Kd^2 < 2 Kp, a bad base option.
    SingularConfigurationError
        Phi0 (or the statics) singular at the operating point.
    """

    operating_point: tuple | None = None
    operating_time: float | None = None
    state_weight: np.ndarray | None = field(default=None, compare=False)
    input_weight: np.ndarray | None = field(default=None, compare=False)
    y0: np.ndarray = field(init=False, repr=False, compare=False)
    q0: np.ndarray = field(init=False, repr=False, compare=False)
    pose0: np.ndarray = field(init=False, repr=False, compare=False)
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
        system = self.system
        mech = system.mechanism
        size, n = mech.object.pose_size, mech.joint_count
        time_op = self.operating_time
        if self.operating_point is None:
            if time_op is None:
                span = (
                    getattr(self.trajectory, "duration", None)
                    or getattr(self.trajectory, "period", None)
                    or 0.0
                )
                time_op = 0.5 * float(span)
            pose = self.trajectory.sample(float(time_op)).pose_jet(size)[0]
        else:
            pose = as_vector(self.operating_point, size, "operating_point")
            object.__setattr__(self, "operating_point", tuple(pose.tolist()))
        time_op = 0.0 if time_op is None else float(time_op)
        object.__setattr__(self, "operating_time", time_op)
        angles = ()
        if mech.self_motion:
            assert callable(self.self_motion_setpoint)  # a callable where there is self-motion (init)
            angles = self.self_motion_setpoint(time_op)[0]
        q0, pose0 = assemble(mech, pose, angles, what="operating_point")
        force0, _ = self.force_desired(time_op)
        tau0 = static_torques(mech, q0, pose0, force0, system.internal_forces, cond_limit=self.cond_limit)
        y0 = self.channel_map.values(np.concatenate([q0, np.zeros(n), tau0])).y
        a_lin, b_lin, force_jacobian, d0 = linearize(system, y0, tau0)
        m = len(y0)
        a0 = b_lin[m:]
        phi0 = np.vstack([a0, d0])
        cond = condition_number(phi0)
        if not cond < self.cond_limit:
            raise_singular(time_op, "Phi0 (operating point)", cond, self.cond_limit, q0)
        r_matrix = _weight(self.input_weight, "input_weight", (n, n))
        r_matrix = np.eye(n) if r_matrix is None else r_matrix
        q_matrix = _weight(self.state_weight, "state_weight", (2 * m, 2 * m))
        if q_matrix is None:
            velocity_weight = self.kd**2 - 2.0 * self.kp
            if velocity_weight < 0.0:
                raise ParameterError(
                    f"position_poles = {self.position_poles}: the default LQR weights need "
                    "Kd^2 >= 2 Kp (damping ratio >= 0.707); give state_weight instead"
                )
            metric = np.linalg.inv(a0 @ np.linalg.solve(r_matrix, a0.T))
            metric = 0.5 * (metric + metric.T)
            q_matrix = np.block(
                [[self.kp**2 * metric, np.zeros((m, m))], [np.zeros((m, m)), velocity_weight * metric]]
            )
        import control  # here, not at the top: see closedchain.control.outer_loop

        gain, _, poles = control.lqr(a_lin, b_lin, q_matrix, r_matrix)
        for name, value in (
            ("y0", y0),
            ("q0", q0),
            ("pose0", np.asarray(pose0, float)),
            ("tau0", tau0),
            ("force0", force0),
            ("a_lin", a_lin),
            ("b_lin", b_lin),
            ("force_jacobian", force_jacobian),
            ("phi0", phi0),
            ("q_matrix", q_matrix),
            ("r_matrix", r_matrix),
            ("gain", np.asarray(gain, float)),
            ("closed_loop_poles", np.asarray(poles)),
            ("phi0_condition", cond),
        ):
            object.__setattr__(self, name, value)

    def _delta(self, value, reference):
        return wrap_channels(value - const(reference, value), self.angular)

    def feedforward(self, t: float, outputs_desired: np.ndarray) -> np.ndarray:
        """tau_ff (n_q,) N m: the linear model's torques for the reference (4, m) rows and
        the force set-point at t.

        Parameters
        ----------
        t : float
            s.
        outputs_desired : ndarray, shape (4, n_third)
            y_d .. y_d''' (m or rad, per s, s^2, s^3).

        Returns
        -------
        ndarray, shape (n_q,)
            N m.
        """
        return self._feedforward(outputs_desired, self.force_desired(t)[0])

    def _feedforward(self, desired, force_d):
        """tau_ff for the rows ``desired`` and the set-point t_d (numpy or SX)."""
        m = len(self.y0)
        delta = self._delta(desired[0], self.y0)
        stiffness, rate_gain = self.a_lin[m:, 0:m], self.a_lin[m:, m:]
        rhs = concat(
            [
                desired[2] - matvec(stiffness, delta) - matvec(rate_gain, desired[1]),
                force_d - const(self.force0, force_d) - matvec(self.force_jacobian, delta),
            ]
        )
        return const(self.tau0, rhs) + solve(self.phi0, rhs)

    def _torques(self, values, desired, force_d):
        error = concat([self._delta(desired[0], values.y), desired[1] - values.y_dot])
        return self._feedforward(desired, force_d) + matvec(self.gain, error)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (n_q,) N m at time ``t`` (s) and state ``x`` (3 n_q,) (rad, rad/s, N m).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ControlOutput
            ``torque`` (n_q,) N m; ``condition_number`` cond(Phi0).

        Raises
        ------
        ShapeError
            x not 3 n_q finite numbers.
        """
        x = self._state(x)
        values = self.channel_map.values(x)
        reference = self.reference.sample(t)
        tau = self._torques(values, reference.third, self.force_desired(t)[0])
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            torque=tau,
            condition_number=self.phi0_condition,
            outputs_desired=reference.third,
        )

    def torque_graph(self, x, reference) -> TorqueGraph:
        """The law on CasADi symbols (:meth:`~._common.ComputedTorqueBase.torque_graph`;
        t_d from the reference input: the reference generator's, which is ``evaluate``'s
        force set-point at the sample).

        Parameters
        ----------
        x : casadi.SX, shape (3 n_q, 1)
        reference : casadi.SX, shape (4 n_third + 2 n_int + 3 pose_size, 1)

        Returns
        -------
        TorqueGraph
            ``tau`` (n_q, 1) N m; no blocks, its condition cond(Phi0).
        """
        third, force_d, _ = self.reference_parts(reference)
        return TorqueGraph(
            self._torques(self.channel_map.symbolic(x), third, force_d), (), self.phi0_condition
        )
