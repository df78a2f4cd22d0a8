"""The arms' quantities as CasADi graphs and their numeric evaluation (private to
:mod:`.urdf`): one set of SX graphs per arm from Featherstone's RNEA and CRBA
(:mod:`._spatial`), evaluated by CasADi's VM for numpy inputs."""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector
from ..errors import ParameterError
from . import _spatial
from ._ops import is_symbolic


def _columns(arm, values):
    """Joint vectors as CasADi columns (symbolic) or checked numpy arrays (n,)."""
    out = []
    for name, value in values:
        if is_symbolic(value):
            if value.shape not in ((arm.n_joints, 1), (1, arm.n_joints)):
                raise ParameterError(f"{name}: expected {arm.n_joints} entries, got shape {value.shape}")
            out.append(ca.vec(value))
        else:
            out.append(as_vector(value, arm.n_joints, name))
    return out


def _gravity(gravity):
    return gravity if is_symbolic(gravity) else as_vector(gravity, 3, "gravity")


@functools.lru_cache(maxsize=16)
def _symbols(arm) -> dict:
    """Every quantity's SX graph, built once per arm from shared symbols."""
    n = arm.n_joints
    q, q_dot, q_ddot = (ca.SX.sym(key, n) for key in ("q", "q_dot", "q_ddot"))
    g = ca.SX.sym("g", 3)
    position, rotation, jacobian, drift = _tip(arm, q, q_dot)
    origins, rotations, axes = _spatial.link_frames(
        arm.chain, arm.base_rotation, np.array(arm.base_position), q
    )
    return dict(
        q=q,
        q_dot=q_dot,
        q_ddot=q_ddot,
        g=g,
        mass_matrix=_mass_matrix(arm, q),
        bias=_rnea(arm, q, q_dot, None, g),
        inverse=_rnea(arm, q, q_dot, q_ddot, g),
        position=position,
        rotation=rotation,
        jacobian=jacobian,
        drift=drift,
        origins=origins,
        rotations=rotations,
        axes=axes,
    )


#: quantity -> (its inputs, its outputs) among :func:`_symbols`.
_QUANTITIES = {
    "mass_matrix": (("q",), ("mass_matrix",)),
    "bias": (("q", "q_dot", "g"), ("bias",)),
    "inverse": (("q", "q_dot", "q_ddot", "g"), ("inverse",)),
    "pose": (("q",), ("position", "rotation")),
    "frames": (("q",), ("origins", "rotations", "axes")),
    "jacobian": (("q",), ("jacobian",)),
    "drift": (("q", "q_dot"), ("drift",)),
}


@functools.lru_cache(maxsize=64)
def _function(arm, quantity: str) -> ca.Function:
    """The SX function that evaluates one quantity numerically (CasADi's VM)."""
    graphs = _symbols(arm)
    inputs, outputs = _QUANTITIES[quantity]
    return ca.Function(quantity, [graphs[k] for k in inputs], [graphs[k] for k in outputs])


def _evaluate(arm, quantity, *args):
    result = _function(arm, quantity)(*args)
    if isinstance(result, ca.DM):
        result = [result]
    arrays = [np.array(value.full()) for value in result]
    return [a[:, 0] if a.shape[1] == 1 else a for a in arrays]


def _mass_matrix(arm, q: Vector):
    return _spatial.crba(arm.chain, q)


def _rnea(arm, q: Vector, q_dot: Vector, q_ddot: Vector, gravity):
    return _spatial.bias_and_inverse_dynamics(arm.chain, arm.base_rotation, q, q_dot, q_ddot, gravity)


def _tip(arm, q: Vector, q_dot: Vector = None):
    return _spatial.tip_kinematics(arm.chain, arm.base_rotation, np.array(arm.base_position), q, q_dot)
