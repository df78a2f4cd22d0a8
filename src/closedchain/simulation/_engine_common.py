"""What the two physics-engine plants share: the mechanism they simulate, the torque
schedule within a control period, the closure residual and the start check.

Both engines model a :class:`~closedchain.model.Mechanism` in full coordinates: every arm
joint (a hinge about z) and the object as a free planar body (slides x, y and, for a rigid
object, a hinge about z), joined by one equality / rigid constraint per grasp. Their
generalized coordinates are therefore ``(q, pose)`` exactly: the arm joints in
:attr:`Mechanism.joint_names` order, then the object pose (x, y[, angle]).

Massless links (the paper's five-bar) have no place in an engine (its mass matrix would be
singular): :func:`engine_mechanism` gives every link of zero mass ``link_mass`` kg as a
thin uniform rod (centre of mass mid-link, inertia m l^2 / 12); links with their own mass
keep theirs. The plants simulate, and report as their ``model``, that mechanism.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._checks import as_vector, positive
from ..errors import MissingDependencyError, ParameterError
from ..model._ops import is_symbolic, wrap_angle
from ..model.mechanism import GraspKind, Link, Mechanism, as_mechanism
from ..model.planar import ArmState, grasp_point_terms
from .plant import saturated_torque
from .reduced_plant import _torque_limit

__all__ = [
    "DEFAULT_LINK_MASS",
    "RESET_TOLERANCE",
    "closure_residual",
    "engine_mechanism",
    "import_engine",
    "midpoint_torques",
    "model_residual",
    "quaternion_z",
    "start_state",
    "step_count",
    "torque_limit",
    "wrap",
]

#: kg given to each massless link by default (1e-3 kg against the paper's 10 kg object).
DEFAULT_LINK_MASS = 1e-3
#: Largest closure residual (relative to the mechanism's largest reach) accepted at reset:
#: the start must be a closed configuration (Chart / assemble give ~1e-16; an engine's own
#: observed state ~1e-7 m).
RESET_TOLERANCE = 1e-6

_INSTALL = {
    "mujoco": "MuJoCo is not installed: pip install 'closedchain[mujoco]'",
    "pinocchio": "Pinocchio is not installed: pip install 'closedchain[pinocchio]'",
}


def import_engine(name: str):
    """The engine's module (``mujoco`` or ``pinocchio``), or a MissingDependencyError (an
    ImportError) that says how to install it."""
    try:
        return __import__(name)
    except ImportError:
        raise MissingDependencyError(_INSTALL[name]) from None


def _number(value, name: str) -> float:
    if is_symbolic(value):
        raise ParameterError(f"{name} = {value!r}: an engine needs numeric masses (kg)")
    return float(value)


def engine_mechanism(model, link_mass: float = DEFAULT_LINK_MASS) -> Mechanism:
    """``model`` (a Mechanism or a FiveBar) with every massless link given ``link_mass``
    kg as a thin uniform rod (com mid-link, inertia m l^2 / 12 added to its own);
    links with mass keep theirs. Numeric masses only."""
    mechanism = as_mechanism(model)
    link_mass = positive(link_mass, "link_mass", "kg")
    arms = []
    for arm in mechanism.arms:
        links = []
        for k, link in enumerate(arm.links):
            mass = _number(link.mass, f"arm {arm.name!r} link {k + 1} mass")
            if mass == 0.0:
                link = Link(link.length, link_mass, None, link.inertia + link_mass * link.length**2 / 12.0)
            links.append(link)
        arms.append(dataclasses.replace(arm, links=tuple(links)))
    _number(mechanism.object.mass, "object mass")
    return dataclasses.replace(mechanism, arms=tuple(arms))


def torque_limit(limit, joints: int):
    """The torque limit as a float or a per-joint tuple (N m); ParameterError otherwise."""
    return _torque_limit(limit, joints)


def step_count(period: float, timestep: float) -> int:
    """Engine steps in ``period`` s: ceil(period / timestep), each period / n s long."""
    period = positive(period, "period", "s")
    return max(1, math.ceil(period / timestep - 1e-9))


def midpoint_torques(tau0, u, period: float, steps: int, limit) -> np.ndarray:
    """(steps, n_q): the torque state at the midpoint of each of ``steps`` equal steps of
    ``period``, ``saturated_torque(tau0, u, (i + 1/2) h, limit)``. Held over a step, it
    applies that step's exact impulse of the (unclipped) ramp: second-order accurate."""
    h = period / steps
    times = ((np.arange(steps) + 0.5) * h)[:, None]
    return saturated_torque(
        np.asarray(tau0, dtype=float), np.asarray(u, dtype=float), times, np.asarray(limit, dtype=float)
    )


def mujoco_period(
    mj_model, data, u, period: float, timestep: float, actuators, torque_limit, *, hint: str = ""
) -> None:
    """One control period of held torque rate ``u`` (n_q,) N m/s on a MuJoCo plant's
    ``data`` (``mjdata``, ``tau``, ``failure``), shared by the planar and 3-D plants: n =
    :func:`step_count` MuJoCo steps of period / n s, step i applying the torque state at its
    midpoint (:func:`midpoint_torques`); a non-finite state or one of MuJoCo's bad-state
    warnings sets ``data.failure`` (its text ends with ``hint``); afterwards
    data.tau = tau(period)."""
    mujoco = import_engine("mujoco")
    m, d = mj_model, data.mjdata
    n = step_count(period, timestep)
    m.opt.timestep = period / n  # every step sets it: plants may share the model
    warnings = mujoco.mjtWarning
    bad = (warnings.mjWARN_BADQACC, warnings.mjWARN_BADQVEL, warnings.mjWARN_BADQPOS)
    before = [d.warning[w].number for w in bad]
    for torque in midpoint_torques(data.tau, u, period, n, torque_limit):
        d.ctrl[actuators] = torque
        mujoco.mj_step(m, d)
    if [d.warning[w].number for w in bad] != before or not (
        np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    ):
        data.failure = f"MuJoCo's state became non-finite or unstable during the last control period{hint}"
    data.tau = saturated_torque(data.tau, u, period, np.asarray(torque_limit, float))


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi) (:func:`closedchain.model._ops.wrap_angle`)."""
    return wrap_angle(np.asarray(angle, dtype=float))


def quaternion_z(angle: float) -> tuple[float, float, float, float]:
    """Unit quaternion of a rotation by ``angle`` rad about z in MuJoCo's order (w, x, y, z)
    (Pinocchio and Eigen's coefficient vectors are (x, y, z, w))."""
    return (math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle))


def closure_residual(mechanism: Mechanism, tips, frames) -> float:
    """The largest grasp residual (m) from engine kinematics.

    tips, frames: per grasp (grasp order), ``(position (2,), angle)`` of the arm's tip and of
    the object's grasp frame (the grasp point, turned by the object angle + grasp.angle).
    Pin: the distance between the two points. Rigid: the larger of that distance and the
    angle residual (wrapped) times the arm's reach - the displacement an angle error of the
    tip frame makes at the far end of the arm.
    """
    worst = 0.0
    for grasp, (tip, tip_angle), (point, angle) in zip(mechanism.grasps, tips, frames):
        error = float(np.hypot(*(np.asarray(tip[:2]) - np.asarray(point[:2]))))
        if grasp.kind is GraspKind.RIGID:
            reach = mechanism.arm(grasp.arm).reach
            error = max(error, reach * abs(float(wrap(tip_angle - angle))))
        worst = max(worst, error)
    return worst


def model_residual(mechanism: Mechanism, q, pose) -> float:
    """:func:`closure_residual` of (q, pose) by the model's own forward kinematics."""
    tips, frames = [], []
    zero = [0.0] * mechanism.object.pose_size
    for grasp in mechanism.grasps:
        st = ArmState(mechanism.arm(grasp.arm), q[mechanism.joint_slice(grasp.arm)])
        tips.append((st.tip, st.tip_angle))
        target, _, _ = grasp_point_terms(mechanism.object, grasp, pose, zero)
        frames.append((target[0:2], target[2] if grasp.kind is GraspKind.RIGID else 0.0))
    return closure_residual(mechanism, tips, frames)


def start_state(mechanism: Mechanism, q, pose, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, pose, tau) as arrays, checked: shapes, and a closed start configuration."""
    n = mechanism.joint_count
    q = as_vector(q, n, "q")
    pose = as_vector(pose, mechanism.object.pose_size, "pose")
    tau = as_vector(tau, n, "tau").copy()
    scale = max(arm.reach for arm in mechanism.arms)
    residual = model_residual(mechanism, q, pose)
    if not residual <= RESET_TOLERANCE * scale:
        raise ParameterError(
            f"reset: (q, pose) does not close the chain (grasp residual {residual:.3g} m); "
            "expected a closed configuration, e.g. from closedchain.model.assemble"
        )
    return q, pose, tau
