"""Closure-consistent joints of a 3-D chain for a chosen object pose (inverse kinematics).

Each arm's tip must reach its grasp frame, ``p_tip = p_o + R_o r_i`` and (rigid grasps)
``R_tip = R_o R_g,i``. :func:`assemble_3d` solves each arm separately by Gauss-Newton
with minimum-norm steps (``lstsq``: redundant arms move least from their seed) on the
residual ``(p_tip - p, vec(R_tip - R))``: the exact rotation residual (not a vee of the
skew part) so that a frame turned by pi is no solution. The residual and its Jacobian are
one CasADi function of the arm's own tip graph (:mod:`.urdf`), built once per arm.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .._types import Vector
from .._checks import as_vector, rotation_matrix
from ..errors import UnreachableError
from . import urdf as _urdf
from ._numeric import FastFunction
from .mechanism3d import GraspKind3D, Mechanism3D

__all__ = ["assemble_3d"]


@functools.lru_cache(maxsize=32)
def _residual(arm, rigid: bool) -> FastFunction:
    q, p, r = ca.SX.sym("q", arm.n_joints), ca.SX.sym("p", 3), ca.SX.sym("R", 3, 3)
    position, rotation, _, _ = _urdf._tip(arm, q)
    residual = position - p if not rigid else ca.vertcat(position - p, ca.vec(rotation - r))
    return FastFunction(ca.Function("ik", [q, p, r], [residual, ca.jacobian(residual, q)]))


def assemble_3d(
    mechanism: Mechanism3D,
    position: Vector,
    rotation: Vector,
    seeds,
    *,
    tolerance: float = 1e-12,
    iterations: int = 100,
) -> np.ndarray:
    """Joints holding the object frame at a given pose: per arm, Gauss-Newton from a seed
    (see the module docstring).

    Parameters
    ----------
    mechanism : Mechanism3D
        The chain.
    position : array_like, shape (3,)
        The object frame's origin, m, world.
    rotation : array_like, shape (3, 3)
        Object to world.
    seeds : sequence of array_like
        One seed (n_arm,) rad (or m) per arm, in arm order.
    tolerance : float
        The residual to reach, m (and rotation-matrix entries).
    iterations : int
        Gauss-Newton steps at most, per arm.

    Returns
    -------
    ndarray, shape (n_q,)
        The chain's joints, rad or m.

    Raises
    ------
    UnreachableError
        An arm does not converge (its grasp frame is out of reach, or the seed is in another
        basin; names the arm and the residual reached), or not one seed per arm.
    ParameterError
        Not a Mechanism3D, or a rotation that is not a rotation matrix.
    ShapeError
        A position or seed of the wrong size.
    """
    if not isinstance(mechanism, Mechanism3D):
        from ..errors import ParameterError

        raise ParameterError(f"mechanism = {type(mechanism).__name__}: expected a Mechanism3D")
    position = as_vector(position, 3, "position")
    rotation = np.array(rotation_matrix(rotation, "rotation"))
    seeds = list(seeds)
    if len(seeds) != len(mechanism.arms):
        raise UnreachableError(f"seeds: expected {len(mechanism.arms)} (one per arm), got {len(seeds)}")
    out = []
    for arm, grasp, seed in zip(mechanism.arms, mechanism.grasps, seeds):
        function = _residual(arm, grasp.kind is GraspKind3D.RIGID)
        q = as_vector(seed, arm.n_joints, f"seed of {arm.name!r}").copy()
        target = position + rotation @ np.array(grasp.position)
        frame = rotation @ grasp.rotation
        error = np.inf
        for _ in range(iterations):
            residual, jacobian = function(q, target, frame)
            error = float(np.abs(residual).max())
            if error < tolerance:
                break
            q = q + np.linalg.lstsq(jacobian, -residual, rcond=None)[0]
        if not error < tolerance:
            raise UnreachableError(
                f"arm {arm.name!r}: its grasp frame at {np.round(target, 6).tolist()} m is not "
                f"reached from the seed (residual {error:.3g} after {iterations} Gauss-Newton "
                f"steps; expected < {tolerance:g}: out of reach, or another seed)"
            )
        out.append(q)
    return np.concatenate(out)
