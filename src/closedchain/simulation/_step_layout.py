"""The named slices of the compiled step's vectors (:class:`StepLayout`), and the runtime
gain vector of the law (:func:`gain_vector`). See :mod:`.compiled_step`."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.mechanism import RigidObject

__all__ = ["StepLayout", "gain_vector"]


def gain_vector(gains, integral_gains=None) -> np.ndarray:
    """(3 n_third + n_int [+ 4 n_motion],) the law's runtime gains ``[k0, k1, k2, k_F]`` of
    a :class:`~closedchain.control.outer_loop.ChannelGains` (1/s^3, 1/s^2, 1/s, 1/s), then
    the columns (k0, k1, k2, k3) of the integral action's ``integral_gains`` (n_motion, 4)
    where given."""
    extra = [] if integral_gains is None else [np.ravel(np.asarray(integral_gains).T)]
    return np.concatenate(
        [np.ravel(gains.k0), np.ravel(gains.k1), np.ravel(gains.k2), np.ravel(gains.force), *extra]
    ).astype(float)


@dataclass(frozen=True)
class StepLayout:
    """Named slices of the step function's vectors for a plant (see :mod:`.compiled_step`).

    x = [chart state (2 mobility), tau (n_q), pending commands (``slots`` x n_q, N m/s:
    the input delay's queue, oldest first; none without a delay), integrators xi
    (``integral`` = n_motion; none without integral action), integrator started (1),
    torques at the limit at the previous sample (1) (the last two only with integral
    action), the mass estimator's memory (:attr:`estimator`), the inertial least
    squares' (:attr:`least_squares`)];
    p = [object mass (kg), period (s), noise on q (n_q, rad), noise on q_dot
    (n_q, rad/s), gains (3 n_third + n_int + 4 ``integral``: :func:`gain_vector`), the
    delay's remainder
    (s: the part of the period the oldest pending command still acts), the object's
    inertia about its centre of mass (kg m^2; a ``rigid`` object only)].

    The slices and sizes are cached properties (computed on first access; the layout is
    frozen), so a sweep's per-run slicing costs an attribute lookup.
    """

    mobility: int
    joints: int
    pose: int
    constraints: int
    internal: int
    slots: int = 0
    integral: int = 0
    adaptation: int = 0
    inertial: int = 0
    rigid: bool = False

    @classmethod
    def of(
        cls, plant, *, slots: int = 0, integral: int = 0, adaptation: int = 0, inertial: int = 0
    ) -> "StepLayout":
        mech = plant.model
        return cls(
            plant.chart.size,
            mech.joint_count,
            mech.object.pose_size,
            mech.constraint_count,
            mech.internal_count,
            int(slots),
            int(integral),
            int(adaptation),
            int(inertial),
            isinstance(mech.object, RigidObject),
        )

    @functools.cached_property
    def chart(self) -> slice:
        return slice(0, 2 * self.mobility)

    @functools.cached_property
    def tau(self) -> slice:
        return slice(2 * self.mobility, 2 * self.mobility + self.joints)

    @functools.cached_property
    def pending(self) -> slice:
        start = self.tau.stop
        return slice(start, start + self.slots * self.joints)

    @functools.cached_property
    def xi(self) -> slice:
        return slice(self.pending.stop, self.pending.stop + self.integral)

    @functools.cached_property
    def memory(self) -> slice:
        """[started, saturated] of the integral action (empty without it)."""
        return slice(self.xi.stop, self.xi.stop + (2 if self.integral else 0))

    @functools.cached_property
    def estimator(self) -> slice:
        """The mass estimator's [phi_hat (1/kg), the phi_hat of the previous sample, started,
        y' (n_third), y'' (n_third), dy''/dphi (n_third) of the previous sample, its torques
        at the limit (n_q)] (empty without it; ``adaptation`` = n_third)."""
        size = 3 + 3 * self.adaptation + self.joints if self.adaptation else 0
        return slice(self.memory.stop, self.memory.stop + size)

    @functools.cached_property
    def least_squares(self) -> slice:
        """The inertial least squares' memory (:mod:`closedchain.control.inertial`):
        [theta (``inertial`` = p: its raw estimate, SI units of each parameter), P (p x p,
        column-major), started, the previous sample's object pose rate (pose size) and
        measured state x (3 n_q), its torques at the limit (n_q)] (empty without it)."""
        size = self.inertial * (self.inertial + 1) + 1 + self.pose + 4 * self.joints if self.inertial else 0
        return slice(self.estimator.stop, self.estimator.stop + size)

    @functools.cached_property
    def theta(self) -> slice:
        """theta (p,) of :attr:`least_squares` in x."""
        return slice(self.least_squares.start, self.least_squares.start + self.inertial)

    @functools.cached_property
    def covariance(self) -> slice:
        """P (p x p, column-major) of :attr:`least_squares` in x."""
        return slice(self.theta.stop, self.theta.stop + self.inertial**2)

    @functools.cached_property
    def least_squares_started(self) -> int:
        """The least squares' started flag (1 after its first sample) in x."""
        return self.covariance.stop

    @functools.cached_property
    def least_squares_rate(self) -> slice:
        """The previous sample's object pose rate (pose size) of :attr:`least_squares`."""
        return slice(self.covariance.stop + 1, self.covariance.stop + 1 + self.pose)

    @functools.cached_property
    def least_squares_state(self) -> slice:
        """The previous sample's measured state x (3 n_q) of :attr:`least_squares`."""
        return slice(self.least_squares_rate.stop, self.least_squares_rate.stop + 3 * self.joints)

    @functools.cached_property
    def least_squares_at_limit(self) -> slice:
        """The previous sample's torques at the limit (n_q, 0/1) of :attr:`least_squares`."""
        return slice(self.least_squares_state.stop, self.least_squares.stop)

    @functools.cached_property
    def state(self) -> int:
        return self.least_squares.stop

    def extended(self, x0, *, inverse_mass: float | None = None, theta=None, covariance=None) -> np.ndarray:
        """The step's x0 of a chart-and-torque start (2 mobility + n_q,): no command
        pending (a torque rate 0, as :func:`~.simulate.simulate` starts its queue), the
        integrators and the estimators not started, the mass estimate ``inverse_mass``
        (1/kg), the least squares' ``theta`` (p,) and ``covariance`` (p, p) (their
        start: :meth:`~closedchain.control.augmented.AugmentedController.initial_memory`)."""
        extra = self.state - self.tau.stop
        x = np.concatenate([np.asarray(x0, float), np.zeros(extra)]) if extra else np.array(x0, float)
        if self.adaptation:
            x[self.estimator.start : self.estimator.start + 2] = inverse_mass
        if self.inertial:
            x[self.theta] = theta
            x[self.covariance] = np.ravel(np.asarray(covariance, float), order="F")
        return x

    def start_of(self, controller, x0) -> np.ndarray:
        """:meth:`extended` with ``controller``'s start memory (an AugmentedController
        where this layout carries an estimator; any controller otherwise)."""
        if not (self.adaptation or self.inertial):
            return self.extended(x0)
        memory = controller.initial_memory()
        return self.extended(
            x0, inverse_mass=memory.inverse_mass, theta=memory.parameters, covariance=memory.covariance
        )

    # observed = [q, q_dot, pose, pose_dot, wrenches, internal]
    @functools.cached_property
    def q(self) -> slice:
        return slice(0, self.joints)

    @functools.cached_property
    def q_dot(self) -> slice:
        return slice(self.joints, 2 * self.joints)

    @functools.cached_property
    def pose_slice(self) -> slice:
        return slice(2 * self.joints, 2 * self.joints + self.pose)

    @functools.cached_property
    def pose_dot(self) -> slice:
        return slice(2 * self.joints + self.pose, 2 * self.joints + 2 * self.pose)

    @functools.cached_property
    def wrenches(self) -> slice:
        start = 2 * self.joints + 2 * self.pose
        return slice(start, start + self.constraints)

    @functools.cached_property
    def internal_slice(self) -> slice:
        start = 2 * self.joints + 2 * self.pose + self.constraints
        return slice(start, start + self.internal)

    @functools.cached_property
    def observed(self) -> int:
        return 2 * self.joints + 2 * self.pose + self.constraints + self.internal

    # p = [mass, period, noise on q (n_q), noise on q_dot (n_q), gains, delay remainder,
    #      inertia (rigid)]
    @functools.cached_property
    def noise(self) -> slice:
        return slice(2, 2 + 2 * self.joints)

    @functools.cached_property
    def third(self) -> int:
        """Third-order channels of the law (motion and self-motion): n_q - n_int."""
        return self.joints - self.internal

    @functools.cached_property
    def gains(self) -> slice:
        return slice(self.noise.stop, self.noise.stop + 3 * self.third + self.internal + 4 * self.integral)

    @functools.cached_property
    def remainder(self) -> int:
        return self.gains.stop

    @functools.cached_property
    def inertia(self) -> int:
        """Index in p of the plant object's inertia (kg m^2; a rigid object only)."""
        if not self.rigid:
            raise ParameterError("inertia: the object is a point mass (no inertia in p)")
        return self.remainder + 1

    @functools.cached_property
    def parameters(self) -> int:
        return self.remainder + 1 + int(self.rigid)

    def parameters_of(
        self,
        mass: float,
        period: float,
        noise=None,
        samples: int = 1,
        *,
        gains,
        remainder: float = 0.0,
        inertia: float | None = None,
    ):
        """p (samples, parameters) for a plant of object ``mass`` (kg), a control ``period``
        (s), measurement ``noise`` ((samples, 2 n_q) or (2 n_q,); default 0), the law's
        ``gains`` (a ChannelGains or :func:`gain_vector`, which also holds the integral
        action's; (samples, ·) for gains that change per sample), the input delay's
        ``remainder`` (s, in [0, period)) and the object's ``inertia`` (kg m^2; required
        for a rigid object, None for a point mass)."""
        self._check_inertia(inertia)
        gains = gain_vector(gains) if hasattr(gains, "k0") else np.asarray(gains, float)
        if gains.shape[-1] != self.gains.stop - self.gains.start:
            raise ParameterError(
                f"gains of shape {gains.shape}: expected "
                f"{self.gains.stop - self.gains.start} (k0, k1, k2 per "
                "third-order channel, k_F per internal channel, 4 per "
                "motion channel with integral action)"
            )
        p = np.zeros((samples, self.parameters))
        p[:, 1], p[:, self.gains], p[:, self.remainder] = period, gains, remainder
        return self.set_run(p, mass, noise, inertia)

    def set_run(self, p: np.ndarray, mass: float, noise=None, inertia: float | None = None) -> np.ndarray:
        """``p`` (samples, parameters) with a run's own columns written in place: the
        object ``mass`` (kg), the measurement ``noise`` ((samples, 2 n_q) or (2 n_q,);
        None leaves the columns as they are) and a rigid object's ``inertia`` (kg m^2);
        returns ``p``. (:meth:`parameters_of` makes p with it; a sweep refills one p per
        thread with it, run after run.)"""
        self._check_inertia(inertia)
        p[:, 0] = mass
        if self.rigid:
            p[:, self.inertia] = inertia
        if noise is not None:
            p[:, self.noise] = noise
        return p

    def _check_inertia(self, inertia) -> None:
        if self.rigid != (inertia is not None):
            raise ParameterError(
                f"inertia = {inertia!r}: expected "
                + (
                    "the rigid object's inertia (kg m^2)"
                    if self.rigid
                    else "None (the object is a point mass)"
                )
            )
