"""Baseline controllers the paper argues against (Yun & Kumar 1991, Sections I.B and III).

All follow the :class:`~closedchain.control.Controller` protocol (state ``x = [q, q_dot,
tau]``, all joints) and take the same leading arguments as the paper's controller,
``(model, trajectory, force_setpoint=ConstantForce(), self_motion_setpoint=None,
motion=None, internal_forces=None, ...)``, with keyword options; ``model`` is any
:class:`~closedchain.model.Mechanism` or the paper's :class:`~closedchain.model.FiveBar`.
They work on the paper's controller's channels (``system.channels``: motion outputs,
internal coordinates, self-motion joints; for the five-bar theta1, theta2 and F_I), use
its reference generator (``reference``: for the five-bar the left arm's inverse
kinematics of the object path) and command torques (``ControlOutput.torque``) that
replace the plant's torque state at each sample.

========================  =============================================================
name                      law
========================  =============================================================
``paper``                 :class:`~closedchain.TrajectoryForceController` (as built)
``minimum_norm``          :class:`MinimumNormController`: computed torque, tau = A^+ (a - B)
``algebraic_force``       :class:`AlgebraicForceController`: [A; D] tau = [a - B; t_d - d0]
``leader_follower``       :class:`LeaderFollowerController`: master/slave with impedance
``optimal_load``          :class:`OptimalLoadController`: QP, least sum of squared torques
``optimal_load_minimax``  :class:`OptimalLoadController` (objective="max_abs")
``lqr``                   :class:`LQRController`: LQR on the linearisation at one point
========================  =============================================================

Gains are matched as :mod:`._common` explains (error poles -10 and -86.67 1/s
for the second-order laws, against the paper's -10 and -86.67 +/- 50j).

Which chains. Computed torque (both distributions), the QP and the LQR carry over to any
chain (they need only ``y'' = A tau + B`` and ``t = D tau + d0`` of the channels, and the
LQR a non-singular operating point). Leader-follower needs an arm whose joints alone fix
the object pose and no self-motion joints (:mod:`.leader_follower`); elsewhere its
construction raises a one-line ParameterError naming the mechanism and the reason.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, Callable

from ...errors import ParameterError
from ..controller import TrajectoryForceController
from ._common import (
    DEFAULT_PD_POLES,
    PAPER_TORQUE_LIMIT,
    ChannelMap,
    ChannelValues,
    ComputedTorqueBase,
    pd_gains,
)
from .computed_torque import (
    AlgebraicForceController,
    MinimumNormController,
    algebraic_torques,
    least_norm_torques,
)
from .leader_follower import LeaderFollowerController, leader_arm
from .lqr import LQRController, linearize
from .optimal import InfeasibleLoadDistributionError, OptimalLoadController, SolverStats, load_distribution_qp

__all__ = [
    "BASELINES",
    "DEFAULT_PD_POLES",
    "PAPER_TORQUE_LIMIT",
    "AlgebraicForceController",
    "ChannelMap",
    "ChannelValues",
    "ComputedTorqueBase",
    "InfeasibleLoadDistributionError",
    "LQRController",
    "LeaderFollowerController",
    "MinimumNormController",
    "OptimalLoadController",
    "SolverStats",
    "algebraic_torques",
    "leader_arm",
    "least_norm_torques",
    "linearize",
    "load_distribution_qp",
    "make_controller",
    "pd_gains",
    "uses_torque_limit",
]

#: Controller factories by name: each is called as ``factory(model, trajectory, **options)``.
BASELINES: dict[str, Callable[..., Any]] = {
    "paper": TrajectoryForceController,
    "minimum_norm": MinimumNormController,
    "algebraic_force": AlgebraicForceController,
    "leader_follower": LeaderFollowerController,
    "optimal_load": OptimalLoadController,
    "optimal_load_minimax": partial(OptimalLoadController, objective="max_abs"),
    "lqr": LQRController,
}


def uses_torque_limit(name: str) -> bool:
    """Whether the controller ``name`` takes the actuator limit (the QP and the leader-follower).

    Parameters
    ----------
    name : str
        A key of :data:`BASELINES`.

    Returns
    -------
    bool
        Whether its factory has an init field ``torque_limit``.

    Raises
    ------
    ParameterError
        ``name`` not a key of :data:`BASELINES`.
    """
    if name not in BASELINES:
        raise ParameterError(f"controller = {name!r}: expected one of {', '.join(BASELINES)}")
    factory = BASELINES[name]
    cls = getattr(factory, "func", factory)
    return dataclasses.is_dataclass(cls) and any(
        f.name == "torque_limit" and f.init for f in dataclasses.fields(cls)
    )


def make_controller(name: str, model, trajectory, *, torque_limit: float | tuple | None = None, **options):
    """The controller ``name`` (a key of :data:`BASELINES`) for ``model`` and ``trajectory``.

    Parameters
    ----------
    name : str
        A key of :data:`BASELINES`.
    model : Mechanism or FiveBar
        The controller's nominal model.
    trajectory : Trajectory
        The object's desired motion.
    torque_limit : float or tuple of float, optional
        N m, the plant's actuator limit (one, or one per joint), passed on to the
        controllers that use it (:func:`uses_torque_limit`) and ignored by the others
        (which leave the clipping to the plant); None keeps their default (150 N m).
    **options
        The controller's own keyword options (``force_setpoint``,
        ``self_motion_setpoint``, ``motion``, ``internal_forces``, ``position_poles``, ...).

    Returns
    -------
    Controller
        A :class:`~closedchain.TrajectoryForceController` or a baseline of this package.

    Raises
    ------
    ParameterError
        An unknown name, bad options, or a controller that does not apply to the chain
        (leader-follower, see the module docstring).
    """
    limited = uses_torque_limit(name)  # ParameterError for an unknown name
    if torque_limit is not None and limited:
        options["torque_limit"] = torque_limit
    return BASELINES[name](model, trajectory, **options)
