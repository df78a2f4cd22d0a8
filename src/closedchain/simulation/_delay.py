"""The sampled loops' input delay and measurement-noise rules, shared by the planar loop
(:func:`~.simulate.simulate`) and the 3-D loop (:func:`~.plant3d.simulate_3d`), so that
both read them the same way.

Input delay: each command is applied ``input_delay`` s after it was computed. A delay of
whole periods shifts the commands by that many samples; the remainder splits each period
in two (the previous command for ``remainder`` s, then the new one); before the first
command arrives the start torques are held (a zero torque rate).

Measurement noise: one row per control sample, (samples, 2 n) = (joint angles rad, joint
rates rad/s), added to what the controller measures (the plant stays noise-free;
:class:`~.noise.SensorNoise` draws one).
"""

from __future__ import annotations

import numpy as np

from .._checks import non_negative
from ..errors import ParameterError


def delay_periods(input_delay: float, control_period: float) -> tuple[int, float]:
    """(whole periods m, remainder r in s) of ``input_delay = m h + r``, 0 <= r < h (a
    remainder within 1e-12 h of h is the next whole period): each command acts on the
    plant from r s into the period m samples after it was computed. The one split of every
    loop (numpy, 3-D, compiled, the sweep's)."""
    whole, remainder = divmod(float(input_delay), float(control_period))
    if control_period - remainder < 1e-12 * control_period:
        whole, remainder = whole + 1, 0.0
    return int(whole), float(remainder)


def delay_split(input_delay, duration: float, control_period: float) -> tuple[int, float]:
    """:func:`delay_periods` of ``input_delay`` s, checked first (>= 0, less than
    ``duration`` s; ParameterError otherwise)."""
    input_delay = non_negative(input_delay, "input_delay", "s")
    if input_delay >= duration:
        raise ParameterError(
            f"input_delay = {input_delay:g} s: expected less than the duration "
            f"{duration:g} s (no command would reach the plant)"
        )
    return delay_periods(input_delay, control_period)


def noise_rows(measurement_noise, steps: int, joints: int) -> np.ndarray | None:
    """``measurement_noise`` as a finite (>= steps + 1, 2 joints) float array (None: none);
    ParameterError naming its shape otherwise."""
    if measurement_noise is None:
        return None
    noise = np.asarray(measurement_noise, dtype=float)
    if (
        noise.ndim != 2
        or noise.shape[0] < steps + 1
        or noise.shape[1] != 2 * joints
        or not np.all(np.isfinite(noise))
    ):
        raise ParameterError(
            f"measurement_noise of shape {noise.shape}: expected finite values "
            f"of shape ({steps + 1}, {2 * joints}) (a row per control sample: "
            "joint angles, then rates)"
        )
    return noise
