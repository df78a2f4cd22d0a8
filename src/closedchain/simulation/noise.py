"""Sensor noise on what the controller measures: white Gaussian noise on every joint angle
and rate at each control sample; the plant itself is noise-free.

The same model as the sweep's ``sensor_noise`` (:mod:`closedchain.analysis.sweep`): the
noise of sample k is added to the measured ``[q (n_q), q_dot (n_q)]`` before the law is
evaluated (the torque states, the controller's own integrators, are exact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import non_negative
from ..errors import ParameterError

__all__ = ["SensorNoise"]


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian noise on the measured joint angles and rates.

    Attributes
    ----------
    angle_std : float
        rad (>= 0): standard deviation of the noise on each joint angle.
    rate_std : float
        rad/s (>= 0): standard deviation of the noise on each joint rate.
    seed : int
        The noise sequence's seed (an integer >= 0).

    Raises
    ------
    ParameterError
        A negative or non-finite standard deviation, or a seed that is not an integer >= 0.
    """

    angle_std: float = 0.0
    rate_std: float = 0.0
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "angle_std", non_negative(self.angle_std, "angle_std", "rad"))
        object.__setattr__(self, "rate_std", non_negative(self.rate_std, "rate_std", "rad/s"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"sensor noise seed = {self.seed!r}: expected an integer >= 0")

    def samples(self, count: int, joints: int) -> np.ndarray:
        """The noise of ``count`` samples, (count, 2 joints): angles (rad) then rates
        (rad/s), drawn from ``numpy.random.default_rng(seed)``.

        Parameters
        ----------
        count : int
            Number of control samples.
        joints : int
            Number of joints n_q.

        Returns
        -------
        ndarray, shape (count, 2 n_q)
            Row k: the noise of sample k on ``[q (n_q) rad, q_dot (n_q) rad/s]``.
        """
        scale = np.concatenate([np.full(joints, self.angle_std), np.full(joints, self.rate_std)])
        return np.random.default_rng(self.seed).standard_normal((count, 2 * joints)) * scale
