"""A torque-commanded view of a torque-rate plant, for the 3-D baselines.

The 3-D loop (:func:`~.plant3d.simulate_3d`) hands the plant a torque rate u per control
period (the paper's dynamic extension). The computed-torque baselines command torques
instead, which - as the planar simulator does for them (:mod:`.simulate`) - replace the
torque state at once, clipped at the limit, and are held over the period.
:class:`TorqueHoldPlant` does that for a plant with ``reset / step / observe`` and a
mutable ``data.tau`` (:class:`~.plant3d.ReducedPlant3D`, and the engines' plants
:class:`~.mujoco3d.MujocoPlant3D` and :class:`~.pinocchio_plant3d.PinocchioPlant3D`,
whose data carry their torque state the same way): a baseline sends ``u = (tau_cmd
- tau) / T`` (:meth:`~closedchain.control._baseline3d.Baseline3D.command`) and the step
sets ``tau = clip(tau + u T, -limit, limit)`` = clip(tau_cmd), then runs the inner plant
for T with a zero rate (the torque held).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._checks import has_methods

__all__ = ["TorqueHoldPlant"]


@dataclass(frozen=True)
class TorqueHoldPlant:
    """``plant`` (its ``model``, ``torque_limit``, ``reset``, ``observe``) with a step that
    applies ``tau + u period`` at once and holds it (module docstring).

    Attributes
    ----------
    plant : ReducedPlant3D or MujocoPlant3D or PinocchioPlant3D
        The torque-rate plant (duck-typed: ``model``, ``torque_limit``, ``reset``,
        ``step``, ``observe``, data with a writable ``tau`` (n_q,) N m).

    Raises
    ------
    ParameterError
        A plant without ``reset``, ``step`` or ``observe``.
    """

    plant: Any  # a 3-D plant (duck-typed: model, torque_limit, reset, step, observe)
    # simulate_3d recognises this class: a delayed command from it is a torque (module doc).

    def __post_init__(self):
        has_methods(self.plant, ("reset", "step", "observe"), "plant", "a ReducedPlant3D")

    @property
    def model(self):
        return self.plant.model

    @property
    def torque_limit(self):
        return self.plant.torque_limit

    def reset(self, q, tau):
        """The wrapped plant's start.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            rad.
        tau : array_like, shape (n_q,)
            N m.

        Returns
        -------
        object
            The wrapped plant's data.
        """
        return self.plant.reset(q, tau)

    def observe(self, data):
        """The wrapped plant's observation.

        Parameters
        ----------
        data : object
            What :meth:`reset` returned.

        Returns
        -------
        object
            The wrapped plant's observation.
        """
        return self.plant.observe(data)

    def step(self, data, u, period: float) -> None:
        """The torque ``clip(tau + u period)`` held for ``period``.

        Parameters
        ----------
        data : object
            What :meth:`reset` returned (its ``tau`` is set, then held).
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.
        """
        limit = np.asarray(self.plant.torque_limit, float)
        data.tau = np.clip(data.tau + np.asarray(u, float) * period, -limit, limit)
        self.plant.step(data, np.zeros(len(data.tau)), period)
