"""The compiled loop's equilibrium start (private: :class:`~.compiled_loop.CompiledClosedLoop`
is the API).

:func:`equilibrium_start` is the x0 of :meth:`~.compiled_loop.CompiledClosedLoop.initial_state`
for the default "equilibrium" torques: the compiled ``start`` function of the loop's
library (:func:`~.compiled_step.compiled_start`), cached per start (pose, self-motion
angles, force set-point), so that the compiled loop's module stays small. The loop is
passed in (its plant, controller, library, layout and start cache are read), never
imported. Units: m, rad, N m.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .compiled_step import compiled_start

if TYPE_CHECKING:
    from .compiled_loop import CompiledClosedLoop


def start_key(values) -> tuple | None:
    """A start argument as a hashable key (None where it is not an array of numbers)."""
    try:
        return tuple(float(v) for v in np.ravel(np.asarray(values, dtype=float)))
    except (TypeError, ValueError):
        return None


def equilibrium_start(loop: CompiledClosedLoop, initial_position, self_motion) -> np.ndarray:
    """x0 (state size,) of ``loop`` at rest with the object at ``initial_position`` (m [,
    rad]) and the self-motion joints at ``self_motion`` (rad), the torques the equilibrium
    of the controller's force set-point at t = 0 (N m); raises as the reference does."""
    plant, controller = loop.plant, loop.controller
    force_d, _ = controller.force_setpoint(0.0)
    key = (start_key(initial_position), start_key(self_motion), start_key(force_d))
    if None in key:  # not numbers: compiled_start raises the reference's
        return loop.layout.start_of(
            controller,
            compiled_start(
                loop.library.fast["start"],
                plant,
                lambda: controller,
                initial_position,
                self_motion,
                force_d,
            ),
        )
    if key not in loop._starts:  # deterministic: a repeated start is not redone
        if len(loop._starts) >= 64:
            loop._starts.clear()
        x0 = loop.layout.start_of(
            controller,
            compiled_start(
                loop.library.fast["start"],
                plant,
                lambda: controller,
                initial_position,
                self_motion,
                force_d,
            ),
        )
        x0.setflags(write=False)
        loop._starts[key] = x0
    return loop._starts[key].copy()
