"""The paper's controller with a memory: integral action and/or mass adaptation.

:class:`AugmentedController` is a :class:`~.controller.TrajectoryForceController` whose law
also reads and updates a controller state, :class:`ControllerMemory` (named fields, no
slices of a flat vector): the integrators of the motion channels (:mod:`.integral`) and
the estimate of the object's inverse mass with what its estimator keeps from the previous
sample (:mod:`.adaptive`). The simulator carries it from sample to sample as the plant
carries its own state: ``memory = controller.initial_memory(x0, torque_limit=...,
control_period=...)``, then each sample ``output = controller.evaluate(t, x, memory)`` and
``memory = output.memory`` (the memory for the next sample).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .._checks import as_vector, instance_of
from ..errors import ParameterError
from .adaptive import MassAdaptation, ParametricLinearization
from .inertial import INERTIAL_PARAMETERS, InertialRegression, barycentric
from .controller import ControlOutput, TrajectoryForceController
from .integral import (
    SATURATION_TOLERANCE,
    IntegralAction,
    bumpless_integral,
    integral_in_use,
    integral_input,
)
from ._memory_update import _MemoryUpdate
from .outer_loop import outer_inputs
from ..model._ops import wrap_angle
from ..model.mechanism import RigidObject
from .outputs import ChannelKind

__all__ = ["AugmentedController", "ControllerMemory", "SATURATION_TOLERANCE", "integral_channel_gains"]


def integral_channel_gains(integral: IntegralAction, outer_loop, motion: int) -> np.ndarray:
    """The integral action's gains (k0, k1, k2, k3) of each of ``motion`` channels: the
    outer loop's position poles (one set, or one per channel) plus the integral pole.

    Parameters
    ----------
    integral : IntegralAction
    outer_loop : OuterLoop
        Its ``position_poles`` (1/s): one set of three, or one per motion channel.
    motion : int
        n_motion, the number of motion channels.

    Returns
    -------
    ndarray, shape (n_motion, 4)
        (k0, k1, k2, k3) per channel: 1/s^4, 1/s^3, 1/s^2, 1/s.
    """
    poles = np.asarray(outer_loop.position_poles, dtype=complex).reshape(-1, 3)
    poles = np.repeat(poles, motion, axis=0) if len(poles) == 1 else poles
    return integral.gains(poles)


@dataclass(frozen=True)
class ControllerMemory:
    """The controller's state between samples (frozen; a new one each sample).

    Attributes
    ----------
    integral : ndarray or None, shape (n_xi,)
        The integrators xi of the motion channels (m s, rad s; n_xi = n_motion, or 0
        without integral action; None at the start, where the first sample sets the value
        at which the law equals the paper's law, :mod:`.integral`).
    inverse_mass : float
        The estimate phi_hat (1/kg) the next sample uses (1 / nominal mass without
        adaptation; with the inertial law: 1 / the clipped mass).
    torque_limit : ndarray, shape (n_q,)
        N m (the run's, given by the simulator).
    control_period : float
        s (the run's, given by the simulator).
    rate : ndarray or None, shape (n_rate,)
        The previous sample's y' (n_rate = n_third; m/s, rad/s) with the mass law, its
        object pose rate (n_rate = pose_size = 3; m/s, rad/s) with the inertial law; None
        before the first sample or without adaptation.
    acceleration, regressor : ndarray or None, shape (n_third,)
        The mass law's: the previous sample's predicted y'' (m/s^2, rad/s^2) and
        dy''/dphi (m kg/s^2, rad kg/s^2); None before the first sample.
    inverse_mass_then : float or None
        The phi_hat (1/kg) they were computed with.
    at_limit : ndarray of bool or None, shape (n_q,)
        Which torque states were at their limit at that sample (``saturated``: any of
        them); None before the first sample.
    parameters : ndarray or None, shape (p,)
        The inertial law's raw least-squares estimate: p = 2, (m kg, I kg m^2); with the
        first moment p = 4, pi = (m kg, m c_x, m c_y kg m, I_o kg m^2).
    covariance : ndarray or None, shape (p, p)
        Its P.
    inertia : float or None
        kg m^2, the clipped estimate in use (about the centre of mass in use).
    state : ndarray or None, shape (3 n_q,)
        The inertial law's previous sample's x: rad, rad/s, N m.
    com : tuple of float or None, shape (2,)
        With the first moment: m, the centre of mass in use (object frame).
    bumpless : ndarray or None, shape (n_motion,)
        The sample's xi_b (m s, rad s; the "hold" anti-windup's reference,
        :mod:`.integral`), None before the first sample or without integral action.
    """

    integral: np.ndarray | None
    inverse_mass: float
    torque_limit: np.ndarray
    control_period: float
    rate: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    regressor: np.ndarray | None = None
    inverse_mass_then: float | None = None
    at_limit: np.ndarray | None = None
    parameters: np.ndarray | None = None
    covariance: np.ndarray | None = None
    inertia: float | None = None
    state: np.ndarray | None = None
    com: tuple | None = None
    bumpless: np.ndarray | None = None

    @property
    def saturated(self) -> bool:
        """Whether a torque state was at its limit at that sample."""
        return bool(self.at_limit is not None and np.any(self.at_limit))

    @property
    def mass(self) -> float:
        """The mass estimate (kg)."""
        return 1.0 / self.inverse_mass


@dataclass(frozen=True)
class AugmentedController(TrajectoryForceController, _MemoryUpdate):
    """The paper's controller plus integral action and/or an estimate of the object's
    mass (and inertia); see the module docstring. With both None it is the paper's law
    (with a memory that stays at its start).

    Parameters
    ----------
    model, trajectory, outer_loop, force_setpoint, self_motion_setpoint, motion, internal_forces, cond_limit
        As for :class:`~.controller.TrajectoryForceController`.
    integral : IntegralAction or None
        Integral action on the motion channels (:mod:`.integral`).
    adaptation : MassAdaptation or None
        The mass estimator (:mod:`.adaptive`) or, with "inertia" in its parameters, the
        least-squares law (:mod:`.inertial`).

    Attributes
    ----------
    integral_gains : ndarray or None, shape (n_motion, 4)
        (k0, k1, k2, k3) per motion channel (:func:`integral_channel_gains`); None
        without integral action.
    parametric : ParametricLinearization or None
        The mass law's linearization.
    mass_range : tuple of float or None
        (start, low, high) of the mass, kg.
    inertial : InertialRegression or None
        The inertial law's model.
    inertial_range : ndarray or None, shape (2, 3)
        Rows mass (kg), inertia (kg m^2); columns start, low, high.
    com_radius : float or None
        m, the first-moment law's clipping radius of the com.

    Raises
    ------
    ParameterError
        As the base controller; an integral or adaptation of the wrong type, an inertial
        law on a point object, an initial value outside its bounds, or a com_radius below
        the nominal com's distance.
    """

    integral: IntegralAction | None = None
    adaptation: MassAdaptation | None = None
    integral_gains: np.ndarray | None = field(init=False, repr=False, compare=False)
    parametric: ParametricLinearization | None = field(init=False, repr=False, compare=False)
    mass_range: tuple | None = field(init=False, repr=False, compare=False)
    inertial: InertialRegression | None = field(init=False, repr=False, compare=False)
    inertial_range: np.ndarray | None = field(init=False, repr=False, compare=False)
    com_radius: float | None = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        super().__post_init__()
        if self.integral is not None:
            instance_of(self.integral, IntegralAction, "integral")
        if self.adaptation is not None:
            instance_of(self.adaptation, MassAdaptation, "adaptation")
        motion = self.system.count(ChannelKind.MOTION)
        gains = (
            None if self.integral is None else integral_channel_gains(self.integral, self.outer_loop, motion)
        )
        object.__setattr__(self, "integral_gains", gains)
        parametric, mass_range, inertial, ranges, radius = None, None, None, None, None
        if self.adaptation is not None and self.adaptation.inertial:
            if self.system.point_object:
                raise ParameterError(
                    f"parameters = {list(self.adaptation.parameters)!r}: the "
                    "object is a point mass (no first moment or inertia); "
                    "expected a rigid object"
                )
            obj = cast(RigidObject, self.model.object)  # a point was refused just above
            ranges = np.array(
                [
                    self.adaptation.start_and_bounds(float(nominal), which)
                    for which, nominal in zip(INERTIAL_PARAMETERS, (obj.mass, obj.inertia))
                ]
            )
            inertial = InertialRegression(self.system, first_moment=self.adaptation.first_moment)
            mass_range = tuple(ranges[0])
            radius = self._com_radius(ranges) if self.adaptation.first_moment else None
        elif self.adaptation is not None:
            parametric = ParametricLinearization(self.system)
            mass_range = self.adaptation.start_and_bounds(float(self.model.object.mass))
        object.__setattr__(self, "parametric", parametric)
        object.__setattr__(self, "mass_range", mass_range)
        object.__setattr__(self, "inertial", inertial)
        object.__setattr__(self, "inertial_range", ranges)
        object.__setattr__(self, "com_radius", radius)

    def _com_radius(self, ranges) -> float:
        """The com's clipping radius (m, :class:`.adaptive.MassAdaptation`), checked to hold
        the nominal com."""
        # (the first moment is a rigid object's: MassAdaptation refuses it on a point)
        obj = cast(RigidObject, self.model.object)
        given = self.adaptation.com_radius  # type: ignore[union-attr]
        radius = (
            given
            if given is not None
            else max(
                [float(np.hypot(*g.point)) for g in self.model.grasps]
                + [float(np.sqrt(ranges[1][0] / ranges[0][0]))]
            )
        )
        if np.hypot(*obj.com) > radius:
            raise ParameterError(
                f"com_radius = {radius!r}: expected at least the nominal centre "
                f"of mass's distance {np.hypot(*obj.com):g} m"
            )
        return float(radius)

    def initial_memory(
        self, x=None, *, torque_limit=np.inf, control_period: float = 1e-3
    ) -> ControllerMemory:
        """The memory at the start: integrators unset (the first sample sets them), the
        estimate at its initial mass.

        Parameters
        ----------
        x : array_like, shape (3 n_q,), optional
            The start state (unused: the protocol's).
        torque_limit : float or array_like, shape (n_q,)
            N m (one or one per joint).
        control_period : float
            s.

        Returns
        -------
        ControllerMemory
        """
        n = self.system.layout.joints
        limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)).copy()
        mass = self.mass_range[0] if self.mass_range else float(self.model.object.mass)
        integral = None if self.integral is not None else np.zeros(0)
        memory = ControllerMemory(integral, 1.0 / mass, limit, float(control_period))
        if self.inertial is None:
            return memory
        # (type: ignore: inertial, inertial_range and adaptation are set together, __post_init__)
        start = self.inertial_range[:, 0]  # type: ignore[index]  # set with its option (__post_init__)
        names, scale, com = self.adaptation.parameters, start, None  # type: ignore[union-attr]
        free = np.array([name in names for name in INERTIAL_PARAMETERS])
        if self.com_radius is not None:  # pi; prior scales m, m r, m r, I_o (r: the radius)
            rigid = cast(RigidObject, self.model.object)  # first moment: rigid only
            com = rigid.com
            start = barycentric(dataclasses.replace(rigid, mass=start[0], inertia=start[1]))
            radius = self.com_radius
            scale = np.array([start[0], start[0] * radius, start[0] * radius, start[3]])
            free = np.array([part in names for part in ("mass", "first_moment", "first_moment", "inertia")])
        covariance = np.diag(np.where(free, self.adaptation.prior_spread * scale, 0.0) ** 2)  # type: ignore[union-attr]
        return dataclasses.replace(
            memory,
            parameters=start.copy(),
            covariance=covariance,
            inertia=float(self.inertial_range[1, 0]),  # type: ignore[index]
            com=com,
        )

    def _in_use(self, memory: ControllerMemory) -> list | np.ndarray:
        """The inertial linearization's theta at the memory's clipped estimates."""
        if memory.com is None:
            return [memory.mass, memory.inertia]
        rigid = cast(RigidObject, self.model.object)  # a com in memory: the first-moment law
        return barycentric(
            dataclasses.replace(rigid, mass=memory.mass, inertia=cast(float, memory.inertia), com=memory.com)
        )

    def evaluate(self, t: float, x, memory: ControllerMemory | None = None) -> ControlOutput:
        """The law's output at a time, state and memory.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        memory : ControllerMemory, optional
            Default: the start's (:meth:`initial_memory`).

        Returns
        -------
        ControlOutput
            u (n_q,) N m/s and the rest; its ``memory`` is the next sample's.

        Raises
        ------
        ShapeError
            x not of 3 n_q entries.
        ParameterError
            A memory that is not a ControllerMemory.
        SingularConfigurationError
            cond(Phi) over the limit.
        """
        x = as_vector(x, self.state_size, "x")
        if memory is None:
            memory = self.initial_memory(x)
        elif not isinstance(memory, ControllerMemory):
            raise ParameterError(f"memory = a {type(memory).__name__}: expected a ControllerMemory")
        if self.parametric is not None:
            phi, drift, z, dz = self.parametric.evaluate(x, memory.inverse_mass)
        elif self.inertial is not None:
            (phi, drift, z), dz = self.inertial.linearize(x, self._in_use(memory)), None
        else:
            (phi, drift, z), dz = self.linearization.evaluate(x), None
        cond = self.check_conditioning(t, x, phi)
        reference = self.reference.sample(t)
        system, layout = self.system, self.linearization.layout
        angular = np.array([system.channels[i].angular for i in system.third_order])
        y = z[layout.third]
        error = reference.third[0] - y[:, 0]
        error = np.where(angular, wrap_angle(error), error)
        error_dot, error_ddot = reference.third[1] - y[:, 1], reference.third[2] - y[:, 2]
        v_third, v_force = outer_inputs(
            self.gains,
            error,
            error_dot,
            error_ddot,
            reference.third[3],
            z[layout.internal],
            reference.internal[0],
            reference.internal[1],
        )
        motion = system.count(ChannelKind.MOTION)
        integral = memory.integral
        if self.integral_gains is not None:
            bumpless = self._bumpless(error[:motion], error_dot[:motion], error_ddot[:motion])
            integral = integral_in_use(
                integral,
                bumpless,
                started=integral is not None,
                saturated=memory.saturated,
                # integral_gains is set exactly when integral is
                anti_windup=self.integral.anti_windup,  # type: ignore[union-attr]
            )
            v_third[:motion] = integral_input(
                self.integral_gains.T,
                reference.third[3][:motion],
                error[:motion],
                error_dot[:motion],
                error_ddot[:motion],
                integral,
            )
            memory = dataclasses.replace(memory, integral=integral, bumpless=bumpless)
        v = np.empty(len(drift))
        v[system.third_order] = v_third
        v[system.internal] = v_force
        u = np.linalg.solve(phi, v - drift)
        following = self._next_memory(memory, x, error[:motion], y, dz)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            u=u,
            condition_number=cond,
            v=v,
            z=z,
            outputs_desired=reference.third,
            memory=following,
        )

    def _bumpless(self, error, error_dot, error_ddot) -> np.ndarray:
        """xi_b (n_motion,): the integrator value at which the law equals the paper's law,
        -(e'' + k2 e' + k1 e) / k0 with the paper's gains (:mod:`.integral`)."""
        g = self.gains
        motion = len(error)
        return bumpless_integral(g.k0[:motion], g.k1[:motion], g.k2[:motion], error, error_dot, error_ddot)
