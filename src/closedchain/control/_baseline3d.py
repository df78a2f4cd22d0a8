"""Fields and helpers shared by the 3-D baselines (:mod:`.baselines3d`)."""

from __future__ import annotations

import functools
from dataclasses import KW_ONLY, dataclass, field

import numpy as np

from .._checks import as_vector, has_methods, positive
from ..model._numeric import FastFunction
from ..model.mechanism3d import Mechanism3D
from ..trajectories3d import Trajectory3D
from ._channels3d import ChannelMap3D, ChannelValues3D
from .baselines._common import DEFAULT_PD_POLES, pd_gains, raise_singular
from .controller import DEFAULT_COND_LIMIT, ControlOutput, condition_number
from .controller3d import channel_reference_3d, chart_jet_function, check_chart_path, checked_setpoints_3d
from .outputs3d import ExtendedSystem3D
from .reference import ChannelReference

__all__ = ["Baseline3D"]


@dataclass(frozen=True)
class Baseline3D:
    """The 3-D baselines' shared fields (frozen).

    Attributes
    ----------
    model : Mechanism3D
        The controller's nominal model.
    trajectory : Hold3D or LineTurn3D or Circle3D
        ``sample(t) ->`` :class:`~closedchain.trajectories3d.PoseSample3D` (t in s).
    force_setpoint, self_motion, self_motion_setpoint, orientation_reference : object
        As for :class:`~.controller3d.TrajectoryForceController3D` (the same reference,
        :func:`~.controller3d.channel_reference_3d`): internal wrench N [N m], joint
        names, joint angles rad, a rotation matrix (3, 3).
    position_poles : tuple of float
        The two poles (1/s) of each third-order channel's error ``e'' + Kd e' + Kp e = 0``
        (default -10, -86.67: the planar baselines' match of the paper's loop,
        :mod:`.baselines._common`).
    control_period : float
        The period the torque command is held, s (see :meth:`command`).
    cond_limit : float
        The largest cond(A) accepted.
    system : ExtendedSystem3D
        The channels of the model (set at init).
    channel_map : ChannelMap3D
        ``y'' = A tau + B``, ``t = D tau + d0`` (set at init).
    kp, kd : float
        The error law's gains, 1/s^2 and 1/s (set at init).

    Raises
    ------
    ParameterError
        A trajectory without ``sample``, bad poles, set-points, period or limit.
    """

    model: Mechanism3D
    trajectory: Trajectory3D
    _: KW_ONLY
    force_setpoint: object = None
    self_motion: tuple = ()
    self_motion_setpoint: object = None
    orientation_reference: object = None
    position_poles: tuple = DEFAULT_PD_POLES
    control_period: float = 1e-3
    cond_limit: float = DEFAULT_COND_LIMIT
    system: ExtendedSystem3D = field(init=False, repr=False, compare=False)
    channel_map: ChannelMap3D = field(init=False, repr=False, compare=False)
    kp: float = field(init=False, repr=False, compare=False)
    kd: float = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        has_methods(self.trajectory, ("sample",), "trajectory", "a 3-D trajectory (sample(t))")
        kp, kd = pd_gains(self.position_poles)
        reference = (
            self.trajectory.sample(0.0).rotation
            if self.orientation_reference is None
            else self.orientation_reference
        )
        # (array_like: ExtendedSystem3D makes it a rotation tuple at init, its field's type)
        system = ExtendedSystem3D(self.model, self.self_motion, reference)  # type: ignore[arg-type]
        setpoint, motion = checked_setpoints_3d(system, self.force_setpoint, self.self_motion_setpoint)
        check_chart_path(self.trajectory, system.reference_rotation, 0.0)
        for name, value in (
            ("orientation_reference", system.orientation_reference),
            ("self_motion", system.self_motion),
            ("force_setpoint", setpoint),
            ("self_motion_setpoint", motion),
            ("system", system),
            ("kp", kp),
            ("kd", kd),
            ("channel_map", ChannelMap3D(system)),
            ("control_period", positive(self.control_period, "control_period", "s")),
            ("cond_limit", positive(self.cond_limit, "cond_limit", "-")),
        ):
            object.__setattr__(self, name, value)

    @property
    def state_size(self) -> int:
        return self.system.layout.size

    @property
    def linearization(self) -> ChannelMap3D:
        """What :func:`~closedchain.simulation.plant3d.simulate_3d` reads ``layout`` of
        (where the outputs sit in ``ControlOutput.z``): the channel map."""
        return self.channel_map

    @functools.cached_property
    def _chart_jet(self) -> FastFunction:
        return FastFunction(chart_jet_function(self.system.orientation_reference))

    def reference(self, t: float) -> ChannelReference:
        """The desired outputs at t (:func:`~.controller3d.channel_reference_3d`).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ChannelReference
        """
        return channel_reference_3d(
            self.system, self.trajectory, self._chart_jet, self.force_setpoint, self.self_motion_setpoint, t
        )

    def acceleration_command(self, reference: ChannelReference, values: ChannelValues3D) -> np.ndarray:
        """a_cmd = y_d'' + Kd (y_d' - y') + Kp (y_d - y): errors in the chart (a linear
        output: no wrapping).

        Parameters
        ----------
        reference : ChannelReference
            The desired outputs (:meth:`reference`).
        values : ChannelValues3D
            The channel map at the state (:meth:`channels`).

        Returns
        -------
        ndarray, shape (n_third,)
            m/s^2 for the centre of mass, 1/s^2 for the Gibbs chart, rad/s^2 for joints.
        """
        third = reference.third
        return third[2] + self.kd * (third[1] - values.y_dot) + self.kp * (third[0] - values.y)

    def channels(self, t: float, x) -> tuple[ChannelValues3D, float]:
        """(the channel map at x, cond(A)).

        Parameters
        ----------
        t : float
            s (for the message).
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        values : ChannelValues3D
        cond : float
            cond(A).

        Raises
        ------
        ShapeError
            x not 3 n_q finite numbers.
        SingularConfigurationError
            cond(A) not below ``cond_limit`` (or D not finite).
        """
        values = self.channel_map.values(as_vector(x, self.state_size, "x"))
        cond = condition_number(values.A)
        if not cond < self.cond_limit or not np.all(np.isfinite(values.D)):
            raise_singular(t, "A", cond, self.cond_limit, x[self.system.layout.q])
        return values, cond

    def command(
        self, torque, x, reference: ChannelReference, values: ChannelValues3D, cond: float
    ) -> ControlOutput:
        """The ControlOutput of a torque command ``torque`` (n,) N m at state x.

        The 3-D loop (:func:`~closedchain.simulation.plant3d.simulate_3d`) passes on a
        torque rate u; the command is sent as ``u = (torque - tau) / control_period``, the
        rate that takes the torque state tau to the command in one period. On
        :class:`~closedchain.simulation.torque_hold.TorqueHoldPlant` (the planar baselines'
        rule: the torque replaces the torque state, clipped at the limit, held over the
        period) that is the command at once; on a bare torque-rate plant, a ramp to it.

        Parameters
        ----------
        torque : array_like, shape (n_q,)
            The command, N m.
        x : ndarray, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].
        reference : ChannelReference
        values : ChannelValues3D
        cond : float
            The condition number to report.

        Returns
        -------
        ControlOutput
            ``u`` (n_q,) N m/s.
        """
        tau = x[self.system.layout.tau]
        u = (np.asarray(torque, float) - tau) / self.control_period
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            u=u,
            condition_number=cond,
            z=values.z(),
            outputs_desired=reference.third,
        )

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u at time t and state x (:meth:`command`).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q (rad), q_dot (rad/s), tau (N m)].

        Returns
        -------
        ndarray, shape (n_q,)
            N m/s.
        """
        return self.evaluate(t, x).u  # type: ignore[attr-defined]  # the subclasses'
