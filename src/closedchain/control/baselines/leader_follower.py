"""Leader-follower (master/slave) control of the two arms (baseline 4).

The law, per control sample (nominal model, SI units; ``p = fk(theta_L)``,
``v = Gamma1 theta_L'`` the object's position and velocity, which on the
rigid chain are also the follower's tip motion):

Follower (right arm), compliant about the LEADER'S DESIRED tip motion
``p_d, v_d, a_d`` (the shared plan), pushing for the force set-point:

    F2_cmd = K (p_d - p) + Bd (v_d - v) + (m/2) (a_d + g e_y) - F_I,d / 2
    tau_R  = clip(Gamma2^T F2_cmd, -limit, limit),   F2 = Gamma2^-T tau_R

Leader (left arm), computed torque on its own dynamics, eq. (1), given the
follower's force F2 (which it would measure with a wrist sensor; here it
is computed from the follower's clipped torque):

    tau_L = H a_cmd + C + G - Gamma1^T F2,
    a_cmd = theta_d'' + Kd (theta_d' - theta') + Kp (theta_d - theta).

Then ``theta_L'' = A tau + B = a_cmd`` exactly for the nominal model, and
the interaction force follows from Newton's law for the object, eq. (7),
``F1 + F2 = m (p'' + g e_y)``:

    F_I = F1 - F2 = F_I,d + m (p'' - a_d) - 2 K (p_d - p) - 2 Bd (v_d - v).

So the internal force equals the set-point only on the path; tracking errors
go straight into squeezing, with gain 2K: the paper's criticism that in
master/slave schemes "the trajectory errors determine the force distribution"
(Section I.B), made concrete. In a rigid chain an impedance about the
leader's *measured* tip would be void (the tips coincide), hence the desired
motion. The term (m/2)(a_d + g e_y) is the follower's half share of the
object's planned inertial and gravity load; without it ``F_I`` would also
deviate by ``m a_d`` on the path.

Gains. The leader's PD gains are the baselines' common ones (error poles -10,
-86.67 1/s). The follower's impedance defaults to ``K = (m/2) Kp = 4333 N/m``
and ``Bd = (m/2) Kd = 483 N s/m`` (for m = 10 kg): the impedance that would
give half the object, pushed alone, the same error poles -10 and -86.67.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..controller import ControlOutput
from ._common import (PAPER_TORQUE_LIMIT, ComputedTorqueBase, condition_number, positive_option,
                      raise_singular)

__all__ = ["LeaderFollowerController"]


@dataclass(frozen=True, kw_only=True)
class LeaderFollowerController(ComputedTorqueBase):
    """Leader (left arm) tracks the path by computed torque; follower (right arm) is compliant.

    follower_stiffness: K (N/m), default (m/2) Kp.  follower_damping: Bd (N s/m),
        default (m/2) Kd (m: the nominal object mass).
    load_share: include the follower's share (m/2)(a_d + g e_y) of the planned
        load (default True; False keeps only the push -F_I,d/2).
    torque_limit: N m, the follower's torques are clipped there before the leader
        compensates (set it to the plant's limit); None: no clipping.
    ``condition_number`` is cond(Gamma2), inverted to get F2 from tau_R.
    Other options as in :class:`~._common.ComputedTorqueBase`.
    """

    follower_stiffness: float | None = None
    follower_damping: float | None = None
    load_share: bool = True
    torque_limit: float | None = PAPER_TORQUE_LIMIT
    stiffness: float = field(init=False, repr=False, compare=False)
    damping: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        half_mass = 0.5 * self.model.object_mass
        stiffness = (half_mass * self.kp if self.follower_stiffness is None else
                     positive_option(self.follower_stiffness, "follower_stiffness", "N/m"))
        damping = (half_mass * self.kd if self.follower_damping is None else
                   positive_option(self.follower_damping, "follower_damping", "N s/m"))
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit",
                               positive_option(self.torque_limit, "torque_limit", "N m"))
        object.__setattr__(self, "load_share", bool(self.load_share))
        object.__setattr__(self, "stiffness", stiffness)
        object.__setattr__(self, "damping", damping)

    def follower_force(self, t: float, x, sample=None) -> np.ndarray:
        """F2_cmd (2,) N, the force the follower is commanded to exert on the object."""
        x = self._state(x)
        sample = self.trajectory.sample(t) if sample is None else sample
        model = self.model
        p = model.object_position(x[0:2])
        v = model.object_velocity(x[0:2], x[2:4])
        force_d, _ = self.force_desired(t)
        push = -0.5 * force_d
        if self.load_share:
            push = push + 0.5 * model.object_mass * (
                sample.acceleration + np.array([0.0, model.gravity]))
        return self.stiffness * (sample.position - p) + self.damping * (sample.velocity - v) + push

    def evaluate(self, t: float, x) -> ControlOutput:
        """Torques (4,) N m at time ``t`` (s) and state ``x`` (8,) (rad, rad/s, N m)."""
        x = self._state(x)
        model = self.model
        theta, theta_dot = x[0:2], x[2:4]
        with np.errstate(all="ignore"):
            gamma2 = model.Gamma2(theta)
        cond = condition_number(gamma2)
        if not cond < self.cond_limit:
            raise_singular(t, "Gamma2", cond, self.cond_limit, model, theta)
        theta_d, sample = self.joint_reference(t)
        tau_right = gamma2.T @ self.follower_force(t, x, sample)
        if self.torque_limit is not None:
            tau_right = np.clip(tau_right, -self.torque_limit, self.torque_limit)
        force_right = np.linalg.solve(gamma2.T, tau_right)
        tau_left = (model.H(theta) @ self.acceleration_command(theta_d, x)
                    + model.C(theta, theta_dot) + model.G(theta)
                    - model.Gamma1(theta).T @ force_right)
        force_d, _ = self.force_desired(t)
        return ControlOutput(sample, force_d, torque=np.concatenate([tau_left, tau_right]),
                             condition_number=cond, theta_desired=theta_d)
