"""The law graph of a torque-commanding baseline and the library key's description of it
(private: moved unchanged from :mod:`.compiled_torque`, which stays under 400 lines)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ..control.compiled import optimize
from .compiled_step import _hashable

#: Fields of a baseline that do not enter its law's graph (they enter through the
#: reference input, or are derived from fields that are in the library's key).
_NOT_IN_GRAPH = (
    "trajectory",
    "force_setpoint",
    "self_motion_setpoint",
    "reference",
    "channel_map",
    "system",
    "_terms",
    "cond_limit",
)


def _law(controller, simplify: bool):
    """``law(x, reference) -> (tau_cmd, blocks)`` and the shapes of the blocks."""
    x = ca.SX.sym("x", controller.state_size)
    reference = ca.SX.sym("reference", controller.torque_reference_size())
    graph = controller.torque_graph(x, reference)
    shapes = tuple(block.shape for block in graph.blocks)
    flat = ca.vertcat(*[ca.vec(ca.SX(block)) for block in graph.blocks]) if graph.blocks else ca.SX(0, 1)
    law = ca.Function("torque_law", [x, reference], [graph.tau, flat], {"cse": True})
    return (optimize(law) if simplify else law), shapes, graph.condition


def _described(value):
    """A field's value for the library's key: arrays by their bytes (a repr rounds them)."""
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes().hex())
    return value


def law_description(controller) -> tuple:
    """What a baseline's law graph depends on: its class and every field but the task's
    (:data:`_NOT_IN_GRAPH`), arrays by their bytes (for the library's key)."""
    return (
        type(controller).__name__,
        *(
            (f.name, _described(getattr(controller, f.name)))
            for f in dataclasses.fields(controller)
            if f.name not in _NOT_IN_GRAPH
        ),
    )


_SHAPES: dict = {}


def _block_shapes(controller) -> tuple:
    """(shapes of the law's blocks, its constant condition number or None), per law."""
    key = law_description(controller)
    hashable = _hashable(key)
    if hashable and key in _SHAPES:
        return _SHAPES[key]
    _, shapes, constant = _law(controller, False)
    if hashable:
        _SHAPES[key] = (shapes, constant)
    return shapes, constant
