"""The paper's controller for any planar chain: linearizing feedback plus the outer loop.

Yun & Kumar (1991), Fig. 3, generalized: the task (object path, internal-force set-point,
self-motion set-point) gives the desired outputs (:mod:`.reference`); the outer loop
(:mod:`.outer_loop`) places each channel's poles; the linearizing feedback
(:mod:`.feedback`) turns v into the torque rates u = tau_dot. The controller's model is
its own :class:`~closedchain.model.Mechanism` (nominal masses), apart from the plant's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .._checks import as_vector, callable_of_t, has_methods, instance_of, positive
from ..errors import SingularConfigurationError
from ..model._linalg import condition_numbers
from ..model._ops import wrap_angle
from ..model.mechanism import Mechanism
from ..trajectories import Trajectory, TrajectorySample
from ._conditioning import _MassNote, rank_loss
from .feedback import LinearizingFeedback
from .outer_loop import ChannelGains, OuterLoop, outer_inputs
from .outputs import ChannelKind, ExtendedSystem, as_mechanism
from .reference import ChannelReference, ConstantForce, ReferenceGenerator, checked_setpoints

__all__ = [
    "ConstantForce",
    "ControlOutput",
    "Controller",
    "DEFAULT_COND_LIMIT",
    "TrajectoryForceController",
    "condition_number",
    "rank_loss",
]

#: Largest condition number of Phi accepted before the controller refuses to act. The
#: paper's paths stay below ~2e2 (the line's start, a near-folded left elbow, is the
#: worst); cond ~ 1e6 means an arm within ~1e-4 rad of stretched/folded.
DEFAULT_COND_LIMIT = 1e6


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of a controller (any controller the simulator runs).

    Exactly one actuation: ``u`` or ``torque``.

    Attributes
    ----------
    reference : TrajectorySample
        The desired trajectory sample.
    force_desired : ndarray, shape (n_int,)
        t_d, N [, N m].
    u : ndarray, shape (n_q,), optional
        Torque rates, N m/s, integrated by the plant's torque states (the dynamic
        extension).
    torque : ndarray, shape (n_q,), optional
        Torques, N m, that replace the torque state at once (computed-torque style
        controllers; held over the period, clipped at the limit).
    condition_number : float
        Of the matrix the law inverts (cond(Phi)).
    v : ndarray, shape (n_q,), optional
        The paper's controller: the outer loop's inputs (rad/s^3, m/s^3; N/s).
    z : ndarray, shape (n_z,), optional
        The paper's controller: the normal coordinates (sum of the relative degrees).
    outputs_desired : ndarray, shape (4, n_third), optional
        The paper's controller: y_d and its three derivatives.
    force_controlled : ndarray of bool, shape (n_int,), optional
        The internal coordinates the law controls at this sample (None: all of them; an
        actuator lost, :mod:`.actuator_loss`, gives one up), the ones the force error counts.
    memory : object, optional
        A controller with a state (:class:`~.augmented.AugmentedController`) returns the
        next sample's here.

    Raises
    ------
    ValueError
        Neither or both of ``u`` and ``torque``.
    """

    reference: TrajectorySample
    force_desired: np.ndarray
    u: np.ndarray | None = None
    torque: np.ndarray | None = None
    condition_number: float = 1.0
    v: np.ndarray | None = None
    z: np.ndarray | None = None
    outputs_desired: np.ndarray | None = None
    force_controlled: np.ndarray | None = None
    memory: object | None = None

    def __post_init__(self):
        if (self.u is None) == (self.torque is None):
            raise ValueError("a ControlOutput carries exactly one of u (torque rates) or torque")


class Controller(Protocol):
    """What :func:`closedchain.simulate` runs.

    Attributes
    ----------
    force_setpoint : callable
        ``force_setpoint(t)`` -> (t_d, t_d'), each (n_int,) N [N m] and N/s [N m/s] (the
        simulator uses it for the start torques).
    """

    force_setpoint: Callable[[float], tuple]

    def evaluate(self, t: float, x) -> ControlOutput:
        """The controller's output at a sample.

        Parameters
        ----------
        t : float
            s.
        x : ndarray, shape (3 n_q,)
            [q, q_dot, tau]: the measured joints (rad, rad/s) and the plant's torque state
            (N m).

        Returns
        -------
        ControlOutput
        """


def condition_number(matrix) -> float:
    """2-norm condition number sigma_max / sigma_min.

    Parameters
    ----------
    matrix : array_like, shape (n, n)

    Returns
    -------
    float
        inf for a non-finite or singular matrix (where numpy's SVD would raise or divide
        by zero).
    """
    return float(condition_numbers(np.asarray(matrix, dtype=float)[None])[0])


@dataclass(frozen=True)
class TrajectoryForceController(_MassNote):
    """u = alpha(x) + beta(x) v with v from pole placement (Yun & Kumar 1991, Fig. 3).

    For an object path, an internal-force set-point and (redundant chains) self-motion
    set-points.

    Parameters
    ----------
    model : Mechanism or FiveBar
        The controller's nominal model.
    trajectory : Trajectory
        The object's desired motion (:mod:`closedchain.trajectories`).
    outer_loop : OuterLoop
        Poles and force gains (default: the paper's, shared by every channel).
    force_setpoint : callable
        t -> (t_d, t_d'), each (n_int,) N [N m] (default the paper's (1.0, 1.5) N).
    self_motion_setpoint : ConstantSetpoint or callable, optional
        t -> (4, n_self) rows (rad, rad/s, rad/s^2, rad/s^3), or angles; required where the
        chain has self-motion joints.
    motion, internal_forces : str, optional
        See :class:`~.outputs.ExtendedSystem`.
    cond_limit : float
        The largest cond(Phi) accepted, see :data:`DEFAULT_COND_LIMIT`.

    Raises
    ------
    ParameterError
        A bad trajectory, outer loop, set-point or cond_limit (names the key), or an
        output whose relative degree does not fit.
    """

    model: Mechanism  # (a FiveBar too: made a Mechanism at init)
    trajectory: Trajectory
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: Callable = field(default_factory=ConstantForce)
    self_motion_setpoint: Callable | None = None
    motion: str | None = None
    internal_forces: str | None = None
    cond_limit: float = DEFAULT_COND_LIMIT
    linearization: LinearizingFeedback = field(init=False, repr=False, compare=False)
    gains: ChannelGains = field(init=False, repr=False, compare=False)
    reference: ReferenceGenerator = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "model", as_mechanism(self.model))
        has_methods(
            self.trajectory,
            ("sample",),
            "trajectory",
            "a trajectory (Line, Circle, CallableTrajectory: sample(t))",
        )
        instance_of(self.outer_loop, OuterLoop, "outer_loop")
        callable_of_t(self.force_setpoint, "force_setpoint", "ConstantForce((1.0, 1.5))")
        object.__setattr__(self, "cond_limit", positive(self.cond_limit, "cond_limit", "-"))
        # (motion None: ExtendedSystem's default; its field is typed as the value set at init)
        system = ExtendedSystem(self.model, self.motion, self.internal_forces)  # type: ignore[arg-type]
        linearization = LinearizingFeedback(system)
        names = [c.name for c in system.channels if c.kind is ChannelKind.INTERNAL]
        setpoint = checked_setpoints(system, self.force_setpoint, self.self_motion_setpoint)
        object.__setattr__(self, "self_motion_setpoint", setpoint)
        gains = self.outer_loop.channel_gains(
            system.count(ChannelKind.MOTION), len(names), system.count(ChannelKind.SELF_MOTION)
        )
        object.__setattr__(self, "motion", system.motion)
        object.__setattr__(self, "internal_forces", system.internal_forces)
        object.__setattr__(self, "linearization", linearization)
        object.__setattr__(self, "gains", gains)
        object.__setattr__(
            self,
            "reference",
            ReferenceGenerator(system, self.trajectory, self.force_setpoint, setpoint, self.cond_limit),
        )

    @property
    def system(self) -> ExtendedSystem:
        """The extended system (outputs and dynamics) of the nominal model."""
        return self.linearization.system  # type: ignore[return-value]  # planar: ExtendedSystem

    @property
    def state_size(self) -> int:
        """Size of x = [q, q_dot, tau]: 3 n_q."""
        return self.system.layout.size

    def check_conditioning(self, t: float, x, phi) -> float:
        """cond(Phi), checked against ``cond_limit``.

        Parameters
        ----------
        t : float
            s (for the message).
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        phi : ndarray, shape (n_q, n_q)
            The decoupling matrix at x.

        Returns
        -------
        float

        Raises
        ------
        SingularConfigurationError
            cond(Phi) not below ``cond_limit`` (names the time, the configuration, cond,
            and the outputs that lose rank, or a mis-scaled mass).
        """
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            q = x[self.system.layout.q]
            names = [c.name for c in self.system.channels]
            why = (
                "Phi is not finite: the closure is lost"
                if not np.all(np.isfinite(phi))
                else "an arm is stretched or folded"
            )
            if np.all(np.isfinite(phi)):
                note = self.mass_note(x, name="the controller's object_mass")
                why = note if note else why
            raise SingularConfigurationError(
                f"t = {t:.6g} s: decoupling matrix Phi is singular at theta = "
                f"({', '.join(f'{a:.6g}' for a in q)}) rad: cond(Phi) = {cond:.3g} > limit "
                f"{self.cond_limit:.3g} ({why}; outputs losing rank: "
                f"{', '.join(rank_loss(phi, names))})"
            )
        return cond

    def law(self, x, reference: ChannelReference, phi, drift, z) -> tuple[np.ndarray, np.ndarray]:
        """The law, eq. (14) with the outer loop of Section IV.B, at the state x.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        reference : ChannelReference
        phi : ndarray, shape (n_q, n_q)
            Phi at x.
        drift : ndarray, shape (n_q,)
            b at x.
        z : ndarray, shape (n_z,)
            Normal coordinates at x.

        Returns
        -------
        u : ndarray, shape (n_q,)
            Torque rates, N m/s.
        v : ndarray, shape (n_q,)
            Outer-loop inputs.
        """
        system, layout = self.system, self.linearization.layout
        angular = np.array([system.channels[i].angular for i in system.third_order])
        y = z[layout.third]  # (n_third, 3): y, y', y''
        error = reference.third[0] - y[:, 0]
        error = np.where(angular, wrap_angle(error), error)
        v_third, v_force = outer_inputs(
            self.gains,
            error,
            reference.third[1] - y[:, 1],
            reference.third[2] - y[:, 2],
            reference.third[3],
            z[layout.internal],
            reference.internal[0],
            reference.internal[1],
        )
        v = np.empty(len(drift))
        v[system.third_order] = v_third
        v[system.internal] = v_force
        return np.linalg.solve(phi, v - drift), v

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at a time and state.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ControlOutput
            With u (n_q,) N m/s, v, z and outputs_desired.

        Raises
        ------
        SingularConfigurationError
            cond(Phi) exceeds ``cond_limit`` (names t, the configuration, cond(Phi) and the
            outputs losing rank), or a singular desired pose.
        ShapeError
            x of the wrong size.
        """
        x = as_vector(x, self.state_size, "x")
        phi, drift, z = self.linearization.evaluate(x)
        cond = self.check_conditioning(t, x, phi)
        reference = self.reference.sample(t)
        u, v = self.law(x, reference, phi, drift, z)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            u=u,
            condition_number=cond,
            v=v,
            z=z,
            outputs_desired=reference.third,
        )

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates at a time and state: ``evaluate(t, x).u``.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q,)
            u, N m/s.
        """
        return self.evaluate(t, x).u  # type: ignore[return-value]  # u is set (not torque)
