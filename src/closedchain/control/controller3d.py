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

import numpy as np

from .._checks import as_vector, has_methods, instance_of, positive
from ..errors import SingularConfigurationError
from ..model._numeric import FastFunction
from ..model.mechanism3d import Mechanism3D
from ..trajectories3d import Trajectory3D
from .controller import DEFAULT_COND_LIMIT, ControlOutput, condition_number, rank_loss
from .feedback import LinearizingFeedback
from .outer_loop import ChannelGains, OuterLoop, outer_inputs
from .outputs import ChannelKind
from .outputs3d import ExtendedSystem3D
from .reference import ChannelReference
from ._reference3d import (  # noqa: F401
    channel_reference_3d,
    chart_jet_function,
    check_chart_path,
    checked_setpoints_3d,
    rotation_jet,
)

__all__ = [
    "TrajectoryForceController3D",
    "channel_reference_3d",
    "chart_jet_function",
    "check_chart_path",
    "checked_setpoints_3d",
    "rotation_jet",
]


@dataclass(frozen=True)
class TrajectoryForceController3D:
    """u = alpha(x) + beta(x) v for a 3-D object path, an internal-wrench set-point and
    (redundant arms) self-motion set-points. The linearization is derived on first use
    (:attr:`linearization`).

    Parameters
    ----------
    model : Mechanism3D
        The controller's nominal chain.
    trajectory : object
        ``sample(t) ->`` :class:`~closedchain.trajectories3d.PoseSample3D`.
    outer_loop : OuterLoop
        Poles and k_F (default the paper's: -10, -86.67 +/- 50j; 300 1/s).
    force_setpoint : callable, optional
        t -> (t_d, t_d'), (n_int,) each (default zero: no squeeze, no internal moments).
    self_motion : tuple of str
        Joint names, one per redundant degree of freedom.
    self_motion_setpoint : array_like or callable
        Their angles (rad) or t -> (4, n_self).
    orientation_reference : array_like, shape (3, 3), optional
        R_ref of the chart (default the trajectory's rotation at t = 0).
    cond_limit : float
        The largest cond(Phi) accepted.

    Raises
    ------
    ParameterError
        A trajectory without ``sample``, a bad outer loop, self-motion choice, set-point or
        reference, or a start beyond the chart's limit.
    """

    model: Mechanism3D
    trajectory: Trajectory3D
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
        reference = (
            self.trajectory.sample(0.0).rotation
            if self.orientation_reference is None
            else self.orientation_reference
        )
        # (array_like: ExtendedSystem3D makes it a rotation tuple at init, its field's type)
        system = ExtendedSystem3D(self.model, self.self_motion, reference)  # type: ignore[arg-type]
        object.__setattr__(self, "orientation_reference", system.orientation_reference)
        object.__setattr__(self, "self_motion", system.self_motion)
        setpoint, motion = checked_setpoints_3d(system, self.force_setpoint, self.self_motion_setpoint)
        object.__setattr__(self, "force_setpoint", setpoint)
        object.__setattr__(self, "self_motion_setpoint", motion)
        check_chart_path(self.trajectory, system.reference_rotation, 0.0)
        object.__setattr__(self, "system", system)
        object.__setattr__(
            self,
            "gains",
            self.outer_loop.channel_gains(6, system.count(ChannelKind.INTERNAL), len(system.self_motion)),
        )

    @functools.cached_property
    def linearization(self) -> LinearizingFeedback:
        """Phi, drift and normal coordinates derived from the model (:mod:`.lie`), built on first
        use (seconds for two arms: a compiled loop found by the model cache never needs it); a
        derived relative degree other than 3 (pose, self-motion) or 1 (internal) raises a
        one-line ParameterError there.
        """
        return LinearizingFeedback(self.system)

    @property
    def state_size(self) -> int:
        """The state's size 3 n_q."""
        return self.system.layout.size

    @functools.cached_property
    def _chart_jet(self) -> FastFunction:
        return FastFunction(chart_jet_function(self.system.orientation_reference))

    def reference(self, t: float) -> ChannelReference:
        """The desired outputs at t (:func:`channel_reference_3d`).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ChannelReference
            third (4, n_third): com, chart, self-motion rows y_d, y_d', y_d'', y_d'''; internal
            (2, n_int): t_d, t_d'.

        Raises
        ------
        SingularConfigurationError
            The desired rotation is beyond CHART_LIMIT.
        """
        return channel_reference_3d(
            self.system, self.trajectory, self._chart_jet, self.force_setpoint, self.self_motion_setpoint, t
        )

    def check_conditioning(self, t: float, x, phi) -> float:
        """cond(Phi), checked against ``cond_limit``.

        Parameters
        ----------
        t : float
            s (for the message).
        x : ndarray, shape (3 n_q,)
            The state.
        phi : ndarray, shape (n_q, n_q)
            Phi at x.

        Returns
        -------
        float
            cond(Phi).

        Raises
        ------
        SingularConfigurationError
            cond(Phi) not below ``cond_limit`` (names the time, cond and the outputs that lose
            rank).
        """
        cond = condition_number(phi)
        if not cond < self.cond_limit:
            names = [c.name for c in self.system.channels]
            why = (
                "Phi is not finite: the closure is lost"
                if not np.all(np.isfinite(phi))
                else "an arm is at a singular pose"
            )
            raise SingularConfigurationError(
                f"t = {t:.6g} s: decoupling matrix Phi is singular: cond(Phi) = {cond:.3g} > "
                f"limit {self.cond_limit:.3g} ({why}; outputs losing rank: "
                f"{', '.join(rank_loss(phi, names))})"
            )
        return cond

    def law(self, reference: ChannelReference, phi, drift, z) -> tuple[np.ndarray, np.ndarray]:
        """eq. (14) with the outer loop of Section IV.B (errors in the chart).

        Parameters
        ----------
        reference : ChannelReference
            The desired outputs.
        phi : ndarray, shape (n_q, n_q)
            Phi at the state.
        drift : ndarray, shape (n_q,)
            b at the state.
        z : ndarray, shape (n_z,)
            Normal coordinates at the state.

        Returns
        -------
        u : ndarray, shape (n_q,)
            Torque rates, N m/s.
        v : ndarray, shape (n_q,)
            Outer-loop inputs.
        """
        layout, system = self.linearization.layout, self.system
        y = z[layout.third]
        v_third, v_force = outer_inputs(
            self.gains,
            reference.third[0] - y[:, 0],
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
            u, cond(Phi), v, z, the desired outputs.

        Raises
        ------
        ShapeError
            An x of the wrong size.
        SingularConfigurationError
            Phi singular, or the desired rotation beyond CHART_LIMIT.
        """
        x = as_vector(x, self.state_size, "x")
        phi, drift, z = self.linearization.evaluate(x)
        cond = self.check_conditioning(t, x, phi)
        reference = self.reference(t)
        u, v = self.law(reference, phi, drift, z)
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
        """Torque rates at a time and state.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau].

        Returns
        -------
        ndarray, shape (n_q,)
            u, N m/s.
        """
        return self.evaluate(t, x).u  # type: ignore[return-value]  # u is set (not torque)
