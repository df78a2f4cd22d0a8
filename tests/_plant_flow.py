"""Test helpers on the PLANT side: states, outputs and their time derivatives along the
flow of a :class:`~closedchain.simulation.ReducedPlant`, and the energy of a chain.

Nothing here uses the controller's CasADi Lie derivatives. The plant integrates its
chart state ``s = (c, c_dot)`` with ``s' = plant.derivative(s, tau)``; with the torque
state's rate u held, the extended flow is ``(s, tau)' = (plant.derivative(s, tau), u)``.
Along it, a quantity g(s, tau) changes at the directional derivative ``dg . (s', u)``,
measured here by central differences on the straight line ``(s, tau) +- h (s', u)``
(the chart parametrizes the closure, so every point of that line is a consistent state)
with one Richardson step, ``R = (4 D(h/2) - D(h)) / 3``: truncation O(h^4), rounding
~3 eps |g| / h.

* :class:`PlantFlow` measures the controller's outputs on the plant: the third-order
  channels' second derivatives (chart accelerations; the plant's chart is chosen so that
  its coordinates are exactly the third-order outputs) and the internal coordinates
  ``t = E w`` of the grasp wrenches, with E written here from its definition
  (:func:`internal_coordinates`), not with ``closedchain.model.internal``.
* :func:`mechanical_energy` is the kinetic plus potential energy of links and object,
  written from the mechanism's data only (no closedchain kinematics).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from closedchain.simulation import ReducedPlant

#: No saturation: the torque limit is lifted in every plant made here (N m).
NO_LIMIT = 1e9


# ------------------------------------------------------------------ internal coordinates
def _rot(angle, v):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _members(count):
    """The virtual linkage's members for 2 or 3 grasp points (Williams & Khatib): the
    single member, or the triangle 1-2, 2-3, 1-3 (the order the channel names give)."""
    return {2: [(0, 1)], 3: [(0, 1), (1, 2), (0, 2)]}[count]


def internal_coordinates(mechanism, definition: str, pose, wrenches) -> np.ndarray:
    """t (n_int,) from the stacked grasp wrenches (arm on object, world frame) by the
    definitions of the internal coordinates, written from scratch:

    ``paper``: w_1 - w_2, w_2 - w_3, ... (the paper's F_I = F1 - F2);
    ``virtual_linkage``: member tensions, the least-squares member forces of the grasp
    forces (a member i-j pulls grasp j along e_ij = unit(p_j - p_i) and grasp i along
    -e_ij), then the moment of every rigid grasp.
    """
    grasps = mechanism.grasps
    widths = [g.kind.constraints for g in grasps]
    starts = np.cumsum([0, *widths])
    blocks = [np.asarray(wrenches[starts[k] : starts[k + 1]], float) for k in range(len(grasps))]
    if definition == "paper":
        return np.concatenate([blocks[k] - blocks[k + 1] for k in range(len(grasps) - 1)])
    assert definition == "virtual_linkage", definition
    points = [np.asarray(pose[:2]) + _rot(pose[2], g.point) for g in grasps]
    pairs = _members(len(grasps))
    patterns = np.zeros((2 * len(grasps), len(pairs)))
    for m, (i, j) in enumerate(pairs):
        e = (points[j] - points[i]) / np.linalg.norm(points[j] - points[i])
        patterns[2 * i : 2 * i + 2, m] -= e
        patterns[2 * j : 2 * j + 2, m] += e
    forces = np.concatenate([b[:2] for b in blocks])
    tensions = np.linalg.lstsq(patterns, forces, rcond=None)[0]
    moments = [b[2] for b, g in zip(blocks, grasps) if g.kind.constraints == 3]
    return np.concatenate([tensions, moments])


# ------------------------------------------------------------------------- the flow
def flow_plant(system, mechanism=None) -> ReducedPlant:
    """A reduced plant of ``mechanism`` (default: the controller's own model) whose chart
    coordinates are the third-order outputs of ``system`` (an ExtendedSystem): the object
    pose (motion "object") or the motion arm's joints, then the self-motion joints."""
    mechanism = system.mechanism if mechanism is None else mechanism
    coordinates = None if system.motion == "object" else system.motion
    plant = ReducedPlant(
        dataclasses.replace(mechanism, coordinates=coordinates), torque_limit=NO_LIMIT, substeps=1
    )
    names = tuple(system.channels[i].name for i in system.third_order)
    assert plant.chart.names == names, (plant.chart.names, names)
    return plant


class ChartFlow:
    """A reduced plant's equations as compiled functions of (s, tau): ``derivative`` (s'),
    ``outputs`` (q, q_dot, pose, pose_dot, wrenches) and ``state`` (x = [q, q_dot, tau])."""

    def __init__(self, plant: ReducedPlant):
        self.plant = plant
        self.mechanism = plant.model
        m, n = plant.chart.size, self.mechanism.joint_count
        s, tau = ca.SX.sym("s", 2 * m), ca.SX.sym("tau", n)
        q, q_dot, pose, pose_dot, wrenches = plant.outputs(s, tau)
        self._derivative = ca.Function("derivative", [s, tau], [plant.derivative(s, tau)])
        self._outputs = ca.Function("outputs", [s, tau], [q, q_dot, pose, pose_dot, wrenches])
        self.m, self.n = m, n

    def derivative(self, s, tau) -> np.ndarray:
        return np.asarray(self._derivative(s, tau)).ravel()

    def outputs(self, s, tau):
        """(q, q_dot, pose, pose_dot, wrenches) as numpy arrays."""
        return [np.asarray(v).ravel() for v in self._outputs(s, tau)]

    def state(self, s, tau) -> np.ndarray:
        q, q_dot, *_ = self.outputs(s, tau)
        return np.concatenate([q, q_dot, tau])


class PlantFlow(ChartFlow):
    """The plant's side of the linearization check for one controller ``system``.

    ``measure(s, tau)`` -> (y'' of the third-order channels (n_third,), t (n_int,)),
    ``state(s, tau)`` -> the controller's x = [q, q_dot, tau], ``flow_derivative(s, tau,
    u)`` -> (y''', t') along the flow with the torque rate u held.
    """

    def __init__(self, system, mechanism=None):
        super().__init__(flow_plant(system, mechanism))
        self.system = system
        self.definition = getattr(system.internal_forces, "value", system.internal_forces)

    def measure(self, s, tau):
        _, _, pose, _, wrenches = self.outputs(s, tau)
        accel = self.derivative(s, tau)[self.m :]
        return accel, internal_coordinates(self.mechanism, self.definition, pose, wrenches)

    def flow_derivative(self, s, tau, u, eps):
        """(y''' (n_third,), t' (n_int,)) along (s, tau)' = (derivative(s, tau), u):
        Richardson-extrapolated central differences with step ``eps`` (s)."""
        direction = self.derivative(s, tau)

        def value(h):
            return np.concatenate(self.measure(s + h * direction, tau + h * np.asarray(u)))

        def central(h):
            return (value(h) - value(-h)) / (2.0 * h)

        both = (4.0 * central(eps / 2.0) - central(eps)) / 3.0
        third = len(self.system.third_order)
        return both[:third], both[third:]

    def in_channel_order(self, third, internal) -> np.ndarray:
        """The two parts as one vector in the controller's channel order."""
        out = np.empty(len(self.system.channels))
        out[self.system.third_order] = third
        out[self.system.internal] = internal
        return out


# ------------------------------------------------------------------------ random states
def length_scale(mechanism) -> float:
    """Mean link length (m)."""
    lengths = [link.length for arm in mechanism.arms for link in arm.links]
    return float(np.mean(lengths))


def torque_scale(mechanism) -> float:
    """The typical gravity torque g (total mass) L / n_q (N m)."""
    total = mechanism.object.mass + sum(link.mass for a in mechanism.arms for link in a.links)
    return max(mechanism.gravity, 1.0) * total * length_scale(mechanism) / mechanism.joint_count


def chart_states(mechanism, chart, centres, rng, count, *, spread=0.02):
    """``count`` random (s (2 m,), tau (n_q,)) near the chart coordinates ``centres``
    (a list of (m,) arrays, cycled): positions +- spread L (angles +- spread rad), rates of
    the chain's natural scale omega_0 = sqrt(g / L) (omega_0 L for m/s), torques of the
    typical gravity torque g (total mass) L / n_q, so that velocity products, gravity and
    the torques all matter at their own size."""
    length = length_scale(mechanism)
    omega = math.sqrt(max(mechanism.gravity, 1.0) / length)
    torque = torque_scale(mechanism)
    linear = np.array([length if name in ("x", "y") else 1.0 for name in chart.names])
    states = []
    for k in range(count):
        centre = np.asarray(centres[k % len(centres)], float)
        c = centre + spread * linear * rng.standard_normal(len(centre))
        c_dot = omega * linear * rng.standard_normal(len(centre))
        states.append((np.concatenate([c, c_dot]), torque * rng.standard_normal(mechanism.joint_count)))
    return states


# --------------------------------------------------------------------------- energy
def _perp(v):
    return np.array([-v[1], v[0]])


def tip_poses(mechanism, q) -> list:
    """Each arm's tip (x, y, angle) from the data: base + sum_k l_k e(theta_k), theta_n."""
    out, start = [], 0
    for arm in mechanism.arms:
        angle, point = arm.base_angle, np.asarray(arm.base, float)
        for k, link in enumerate(arm.links):
            angle += q[start + k] + arm.joint_offsets[k]
            point = point + _rot(angle, (link.length, 0.0))
        out.append(np.array([point[0], point[1], angle]))
        start += len(arm.links)
    return out


def closure_residual(mechanism, q, pose) -> float:
    """Largest grasp residual (m, rad) of (q, pose): each tip against its grasp point
    p + R(phi) r (and, for a rigid grasp, the tip angle against phi + angle, wrapped)."""
    worst = 0.0
    for arm, tip in zip(mechanism.arms, tip_poses(mechanism, q)):
        grasp = mechanism.grasp_of(arm.name)
        angle = pose[2] if len(pose) == 3 else 0.0
        target = np.asarray(pose[:2]) + _rot(angle, grasp.point)
        worst = max(worst, float(np.abs(tip[:2] - target).max()))
        if grasp.kind.constraints == 3:
            miss = (tip[2] - angle - grasp.angle + np.pi) % (2 * np.pi) - np.pi
            worst = max(worst, abs(miss))
    return worst


def mechanical_energy(mechanism, q, q_dot, pose, pose_dot) -> float:
    """Kinetic plus potential energy (J) of every link and the object (:func:`energy_parts`)."""
    return sum(energy_parts(mechanism, q, q_dot, pose, pose_dot))


def energy_parts(mechanism, q, q_dot, pose, pose_dot) -> tuple[float, float]:
    """(kinetic, potential) energy (J) of every link and the object, from the data only.

    Link k of an arm: absolute angle theta_k = base_angle + sum_{j<=k} (q_j + offset_j),
    rate omega_k = sum_{j<=k} q_dot_j; its proximal joint at P_{k-1} moving with V_{k-1}
    (P_0 = base, V_0 = 0); centre of mass c = P_{k-1} + R(theta_k) com_k, velocity
    V_{k-1} + omega_k perp(R(theta_k) com_k); the next joint P_k = P_{k-1} + l_k e(theta_k),
    V_k = V_{k-1} + omega_k l_k perp(e(theta_k)). T = 1/2 m |v_c|^2 + 1/2 I omega^2,
    V = m g y_c. Object: a point (1/2 m |p'|^2 + m g p_y) or a rigid body with centre
    p + R(phi) c_o moving with p' + phi' perp(R(phi) c_o).
    """
    g = mechanism.gravity
    kinetic, potential, start = 0.0, 0.0, 0
    for arm in mechanism.arms:
        angle, rate = arm.base_angle, 0.0
        point, velocity = np.asarray(arm.base, float), np.zeros(2)
        for k, link in enumerate(arm.links):
            angle += q[start + k] + arm.joint_offsets[k]
            rate += q_dot[start + k]
            r = _rot(angle, link.com)
            centre, v_centre = point + r, velocity + rate * _perp(r)
            kinetic += 0.5 * link.mass * v_centre @ v_centre + 0.5 * link.inertia * rate**2
            potential += link.mass * g * centre[1]
            step = _rot(angle, (link.length, 0.0))
            point, velocity = point + step, velocity + rate * _perp(step)
        start += len(arm.links)
    obj = mechanism.object
    if len(pose) == 2:
        v = np.asarray(pose_dot, float)
        return kinetic + 0.5 * obj.mass * v @ v, potential + obj.mass * g * pose[1]
    r = _rot(pose[2], obj.com)
    centre = np.asarray(pose[:2]) + r
    v = np.asarray(pose_dot[:2]) + pose_dot[2] * _perp(r)
    return (
        kinetic + 0.5 * obj.mass * v @ v + 0.5 * obj.inertia * pose_dot[2] ** 2,
        potential + obj.mass * g * centre[1],
    )
