"""The paper's controller for a 3-D chain: linearizing feedback, outer loop and reference.

Yun & Kumar (1991), Fig. 3, for a :class:`~closedchain.model.Mechanism3D`: the outputs of
:class:`~.outputs3d.ExtendedSystem3D` (centre of mass, Gibbs chart of the rotation about
R_ref, internal wrench coordinates, self-motion joints), their Lie derivatives derived by
:func:`.lie.io_linearize` (:class:`~.feedback.LinearizingFeedback`), the outer loop of
:mod:`.outer_loop` (triple-integrator poles for the pose and self-motion channels, k_F for
the internal ones; errors ``e = y_d - y`` in the chart, which is a linear output: no
wrapping). The desired chart and its three derivatives come from the trajectory's rotation
and angular derivatives (:func:`chart_jet_function`): with ``W = [w]x``,

    R' = W R,  R'' = (W' + W^2) R,  R''' = (W'' + 2 W' W + W W' + W^3) R,

and ``d/dt c(Z) = (dc/dZ) Z'`` on the jet ``Z = (R, R', R'', R''')`` with the shift
``Z' = (R', R'', R''', 0)`` (forward-mode AD, exact for the first three derivatives; the
planar :mod:`.reference`'s construction).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from .._checks import as_vector, callable_of_t, has_methods, instance_of, positive
from ..errors import ParameterError, SingularConfigurationError
from ..model._numeric import FastFunction
from .controller import DEFAULT_COND_LIMIT, ControlOutput, condition_number, rank_loss
from .feedback import LinearizingFeedback
from .outer_loop import ChannelGains, OuterLoop, outer_inputs
from .outputs import ChannelKind
from .outputs3d import CHART_LIMIT, ExtendedSystem3D, chart_angle, gibbs_chart
from .reference import ChannelReference, ConstantForce, ConstantSetpoint

__all__ = ["TrajectoryForceController3D", "channel_reference_3d", "chart_jet_function",
           "check_chart_path", "checked_setpoints_3d", "rotation_jet"]


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_jet(sample) -> np.ndarray:
    """(4, 3, 3): R, R', R'', R''' of a :class:`~closedchain.trajectories3d.PoseSample3D`
    (module docstring)."""
    r = np.asarray(sample.rotation, float)
    w, w1, w2 = (_skew(np.asarray(v, float)) for v in (
        sample.angular_velocity, sample.angular_acceleration, sample.angular_jerk))
    return np.array([r, w @ r, (w1 + w @ w) @ r, (w2 + 2 * w1 @ w + w @ w1 + w @ w @ w) @ r])


@functools.lru_cache(maxsize=16)
def chart_jet_function(reference: tuple) -> ca.Function:
    """``jet (36,) -> (4, 3)``: the Gibbs chart about R_ref (``reference``, rows) and its
    three time derivatives from the rotation jet (R, R', R'', R''') (each column-major)."""
    jet = ca.SX.sym("jet", 36)
    shift = ca.vertcat(jet[9:], ca.SX(9, 1))
    rows = [gibbs_chart(ca.reshape(jet[:9], 3, 3), np.array(reference))]
    for _ in range(3):
        rows.append(ca.jtimes(rows[-1], jet, shift))
    return ca.Function("chart_jet", [jet], [ca.horzcat(*rows).T], {"cse": True})


def check_chart_path(trajectory, reference, duration: float, *, step: float = 1e-2,
                     limit: float = CHART_LIMIT) -> float:
    """The largest turn (rad) of ``trajectory``'s rotation from ``reference`` (3, 3) over
    [0, duration] s (sampled every ``step`` s and at the end); a one-line ParameterError
    where it exceeds ``limit`` (the chart is singular at pi, :mod:`.outputs3d`)."""
    times = np.append(np.arange(0.0, duration, step), duration)
    angles = [chart_angle(trajectory.sample(t).rotation, reference) for t in times]
    worst = int(np.argmax(angles))
    if not angles[worst] <= limit:
        raise ParameterError(
            f"trajectory at t = {times[worst]:.6g} s: turned {np.degrees(angles[worst]):.4g} deg "
            f"from the chart's reference rotation; expected at most {np.degrees(limit):.4g} deg "
            "(the Gibbs chart is singular at 180 deg: choose orientation_reference nearer the "
            "path)")
    return float(angles[worst])


def checked_setpoints_3d(system: ExtendedSystem3D, force_setpoint, self_motion_setpoint):
    """(force_setpoint, self_motion_setpoint) checked against ``system``'s channels: t ->
    (t_d, t_d') with n_c - 6 values each (default zero), and angles (rad) or t -> (4,
    n_self) for the self-motion joints (required where there are some; None where none).
    One-line ParameterErrors naming the channels."""
    names = [system.channels[i].name for i in system.internal]
    setpoint = force_setpoint or ConstantForce((0.0,) * len(names))
    callable_of_t(setpoint, "force_setpoint", f"ConstantForce({len(names)} values)")
    force, _ = setpoint(0.0)
    if np.shape(force) != (len(names),):
        raise ParameterError(f"force_setpoint = {np.asarray(force).tolist()}: expected "
                             f"{len(names)} values, one per internal coordinate "
                             f"({', '.join(names)})")
    joints, motion = system.self_motion, self_motion_setpoint
    if joints and motion is None:
        raise ParameterError(f"self_motion_setpoint: missing; expected angles (rad) for "
                             f"{', '.join(joints)}")
    motion = motion if motion is None or callable(motion) else ConstantSetpoint(motion)
    if joints and np.shape(motion(0.0)) != (4, len(joints)):
        raise ParameterError(f"self_motion_setpoint: expected {len(joints)} angles for "
                             f"{', '.join(joints)}")
    return setpoint, motion


def channel_reference_3d(system: ExtendedSystem3D, trajectory, chart_jet, force_setpoint,
                         self_motion_setpoint, t: float) -> ChannelReference:
    """The desired outputs of ``system``'s channels at t (s), the one reference of the
    paper's controller and the 3-D baselines: third (4, n_third) - com, chart, self-motion
    rows y_d and its three derivatives - and internal (2, n_int) t_d, t_d'. chart_jet: the
    compiled :func:`chart_jet_function` of the system's R_ref. Raises
    SingularConfigurationError where the desired rotation is beyond CHART_LIMIT."""
    sample = trajectory.sample(t)
    angle = chart_angle(sample.rotation, system.reference_rotation)
    if not angle <= CHART_LIMIT:
        raise SingularConfigurationError(
            f"t = {t:.6g} s: the desired rotation is {np.degrees(angle):.4g} deg from the "
            f"chart's reference (limit {np.degrees(CHART_LIMIT):.4g} deg; singular at 180)")
    jet = rotation_jet(sample)
    chart = np.atleast_2d(chart_jet(np.concatenate([m.ravel(order="F") for m in jet]))[0])
    blocks = [sample.position_jet(), chart]
    if system.self_motion:
        blocks.append(np.asarray(self_motion_setpoint(t), dtype=float))
    force, force_dot = (np.asarray(f, dtype=float) for f in force_setpoint(t))
    return ChannelReference(np.hstack(blocks), np.vstack([force, force_dot]), sample)


@dataclass(frozen=True)
class TrajectoryForceController3D:
    """u = alpha(x) + beta(x) v for a 3-D object path, an internal-wrench set-point and
    (redundant arms) self-motion set-points.

    model: the controller's nominal Mechanism3D. trajectory: ``sample(t) ->``
    :class:`~closedchain.trajectories3d.PoseSample3D`. outer_loop: poles and k_F (default
    the paper's: -10, -86.67 +/- 50j; 300 1/s). force_setpoint: t -> (t_d, t_d') (n_c - 6,)
    each (default zero: no squeeze, no internal moments). self_motion: joint names, one per
    redundant degree of freedom; self_motion_setpoint: their angles (rad) or t -> (4,
    n_self). orientation_reference: R_ref (3, 3) of the chart (default the trajectory's
    rotation at t = 0). cond_limit: the largest cond(Phi) accepted. The linearization
    is derived on first use (:attr:`linearization`).
    """

    model: object
    trajectory: object
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: Callable | None = None
    self_motion: tuple = ()
    self_motion_setpoint: object = None
    orientation_reference: object = None
    cond_limit: float = DEFAULT_COND_LIMIT
    system: ExtendedSystem3D = field(init=False, repr=False, compare=False)
    gains: ChannelGains = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        has_methods(self.trajectory, ("sample",), "trajectory", "a 3-D trajectory (sample(t))")
        instance_of(self.outer_loop, OuterLoop, "outer_loop")
        object.__setattr__(self, "cond_limit", positive(self.cond_limit, "cond_limit", "-"))
        reference = (self.trajectory.sample(0.0).rotation if self.orientation_reference is None
                     else self.orientation_reference)
        system = ExtendedSystem3D(self.model, self.self_motion, reference)
        object.__setattr__(self, "orientation_reference", system.orientation_reference)
        object.__setattr__(self, "self_motion", system.self_motion)
        setpoint, motion = checked_setpoints_3d(system, self.force_setpoint,
                                                self.self_motion_setpoint)
        object.__setattr__(self, "force_setpoint", setpoint)
        object.__setattr__(self, "self_motion_setpoint", motion)
        check_chart_path(self.trajectory, system.reference_rotation, 0.0)
        object.__setattr__(self, "system", system)
        object.__setattr__(self, "gains", self.outer_loop.channel_gains(
            6, system.count(ChannelKind.INTERNAL), len(system.self_motion)))

    @functools.cached_property
    def linearization(self) -> LinearizingFeedback:
        """Phi, drift and normal coordinates derived from the model (:mod:`.lie`), built on
        first use (seconds for two arms: a compiled loop found by the model cache never
        needs it); a derived relative degree other than 3 (pose, self-motion) or 1
        (internal) raises a one-line ParameterError there."""
        return LinearizingFeedback(self.system)

    @property
    def state_size(self) -> int:
        return self.system.layout.size

    @functools.cached_property
    def _chart_jet(self) -> FastFunction:
        return FastFunction(chart_jet_function(self.system.orientation_reference))

    def reference(self, t: float) -> ChannelReference:
        """The desired outputs at t (s): third (4, n_third) - com, chart, self-motion rows
        y_d, y_d', y_d'', y_d''' - and internal (2, n_int) t_d, t_d'. Raises
        SingularConfigurationError where the desired rotation is beyond CHART_LIMIT."""
        return channel_reference_3d(self.system, self.trajectory, self._chart_jet,
                                    self.force_setpoint, self.self_motion_setpoint, t)

    def check_conditioning(self, t: float, x, phi) -> float:
        """cond(Phi), raising a one-line SingularConfigurationError (time, cond, the outputs
        that lose rank) when it is not below ``cond_limit``."""
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            names = [c.name for c in self.system.channels]
            why = ("Phi is not finite: the closure is lost" if not np.all(np.isfinite(phi))
                   else "an arm is at a singular pose")
            raise SingularConfigurationError(
                f"t = {t:.6g} s: decoupling matrix Phi is singular: cond(Phi) = {cond:.3g} > "
                f"limit {self.cond_limit:.3g} ({why}; outputs losing rank: "
                f"{', '.join(rank_loss(phi, names))})")
        return cond

    def law(self, reference: ChannelReference, phi, drift, z) -> tuple[np.ndarray, np.ndarray]:
        """(u, v): eq. (14) with the outer loop of Section IV.B (errors in the chart)."""
        layout, system = self.linearization.layout, self.system
        y = z[layout.third]
        v_third, v_force = outer_inputs(
            self.gains, reference.third[0] - y[:, 0], reference.third[1] - y[:, 1],
            reference.third[2] - y[:, 2], reference.third[3], z[layout.internal],
            reference.internal[0], reference.internal[1])
        v = np.empty(len(drift))
        v[system.third_order] = v_third
        v[system.internal] = v_force
        return np.linalg.solve(phi, v - drift), v

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at t (s) and state x (3 n,) = [q, q_dot, tau]."""
        x = as_vector(x, self.state_size, "x")
        phi, drift, z = self.linearization.evaluate(x)
        cond = self.check_conditioning(t, x, phi)
        reference = self.reference(t)
        u, v = self.law(reference, phi, drift, z)
        return ControlOutput(reference.sample, reference.internal[0], u=u, condition_number=cond,
                             v=v, z=z, outputs_desired=reference.third)

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (n,) N m/s at t (s) and state x (3 n,)."""
        return self.evaluate(t, x).u  # type: ignore[return-value]  # u is set (not torque)

