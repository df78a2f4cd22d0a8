"""A 3-D closed chain simulated by Pinocchio's constrained forward dynamics: the
independent engine plant beside :class:`~.plant3d.ReducedPlant3D`, with its interface
(``reset``, ``step``, ``observe`` -> :class:`~.plant3d.Observation3D`), so it drops into
:func:`~.plant3d.simulate_3d`.

* Model: the tree of :mod:`.pinocchio3d` (the arms' joints from the URDF files as
  Pinocchio reads them, then a free-flyer object) closed by one ``RigidConstraintModel``
  per grasp (CONTACT_6D rigid / CONTACT_3D point, LOCAL_WORLD_ALIGNED:
  ``contact_force`` is the arm's wrench ON THE OBJECT at the grasp point, world axes - the
  model's convention, so the wrenches are read as they are).
* State: Pinocchio's ``q`` (n + 7,) = (joints, object origin (3,) m, quaternion (x, y, z,
  w)) and ``v`` (n + 6,) = (joint rates, object origin velocity and angular velocity in
  object axes); the object starts from the model's chart
  (:func:`~.pinocchio3d.pinocchio_state_3d`), and from then on it is Pinocchio's own.
* Accelerations: ``constraintDynamics`` (the KKT system by Pinocchio's constrained
  Cholesky) with Baumgarte's corrector on each constraint, ``a_c = -kp e - kd e'``
  (Pinocchio's e: ``-log6`` of the grasp frames' relative placement, its translation for a
  point grasp; e' their relative twist), default (kp, kd) = (400 1/s^2, 40 1/s), the
  reduced plant's double pole at -20 1/s. Proximal settings: default mu = 0 and one
  iteration, the exact KKT solve (in 3-D the Delassus matrix of grasps that fix the
  object is regular away from arm singularities, unlike the planar chain's redundant
  rows); mu > 0 with more iterations regularises near a singular arm.
* Integration: classical RK4 over ``substeps`` equal steps per control period - the
  reduced plant's method and order, so the two plants' truncation errors are alike - on
  the Lie group by RKMK (Munthe-Kaas, BIT 38 (1998) 92-111): each step works in the
  exponential coordinates delta of ``q = integrate(q_k, delta)`` (a vector space),
  ``delta' = dIntegrate(q_k, delta)^-1 v`` (the identity for the arm joints, Jexp6^-1 for
  the free flyer), so RK4 keeps its order 4 on SE(3) (tests/test_pinocchio_plant3d.py
  measures it) and the quaternion stays unit (``pin.integrate``). Without the Jexp6^-1
  correction it would be second order; semi-implicit Euler is first order and would make
  the comparison with the reduced plant measure the integrator instead of the engine.
  Every stage uses the torque state at its time, ``saturated_torque(tau_k, u, s, limit)``
  (:func:`~.plant.saturated_torque`), and the period ends at ``saturated_torque(tau_k,
  u, period, limit)``: the reduced plant's torque state exactly.

Readout (:meth:`PinocchioPlant3D.observe`): joints and rates; the object's centre of mass,
rotation, centre-of-mass velocity and angular velocity (world) from Pinocchio's frame
``object.com``; the wrenches of ``constraintDynamics`` at the state and torque state; and
closure_error from Pinocchio's frame placements (not the model's closure function): per
grasp the largest component of the tip point minus the grasp point (m, world) and, for a
rigid grasp, of ``sin(angle) axis`` of the rotation between the grasp and tip frames.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, non_negative, positive, positive_integer
from ..errors import ParameterError
from ..model.mechanism3d import GraspKind3D, Mechanism3D
from ._engine_common import import_engine
from .pinocchio3d import (
    constraint_workspace_3d,
    contact_wrenches_3d,
    grasp_constraints_3d,
    pinocchio_model_3d,
    pinocchio_state_3d,
)
from .plant import saturated_torque
from .plant3d import DEFAULT_STABILIZATION, Observation3D, check_chain_and_limit

__all__ = ["PinocchioPlant3D", "PinocchioPlantData3D", "RESET_TOLERANCE"]

#: Largest closure error (m, or sin of an angle) accepted at reset: the start must close
#: the chain (assemble_3d reaches ~1e-15).
RESET_TOLERANCE = 1e-6


@dataclass
class PinocchioPlantData3D:
    """Mutable data of a :class:`PinocchioPlant3D` (module docstring).

    Attributes
    ----------
    q : ndarray, shape (n_q + 7,)
        Pinocchio's configuration: joints, object origin (m), quaternion (x, y, z, w).
    v : ndarray, shape (n_q + 6,)
        Joint rates, object origin velocity (m/s, world) and angular velocity (rad/s, object
        axes).
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    pin_data, constraint_datas, settings
        Pinocchio's work space (Data, constraint datas, ProximalSettings).
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    pin_data: Any = field(repr=False)
    constraint_datas: Any = field(repr=False)
    settings: Any = field(repr=False)


@dataclass(frozen=True)
class PinocchioPlant3D:
    """A 3-D chain in Pinocchio: tree + rigid grasp constraints, RK4 on the Lie group (module
    docstring).

    Parameters
    ----------
    model : Mechanism3D
        The chain.
    torque_limit : float or array_like, shape (n_q,)
        N m, one for all joints or one per joint (keyword-only, as all below).
    substeps : int
        RK4 steps per control period.
    stabilization : tuple of float
        Baumgarte (kp 1/s^2, kd 1/s) of every grasp constraint.
    proximal_mu : float
        Pinocchio's ProximalSettings mu, 1/N (0: the exact KKT solve).
    proximal_accuracy : float
        Its accuracy, N.
    proximal_max_iter : int
        Its iterations.

    Raises
    ------
    ParameterError
        Not a Mechanism3D, or a bad option (names it).
    MissingDependencyError
        Pinocchio is not installed.
    """

    model: Mechanism3D
    _: KW_ONLY
    torque_limit: object = 1e9
    substeps: int = 4
    stabilization: tuple = DEFAULT_STABILIZATION
    proximal_mu: float = 0.0
    proximal_accuracy: float = 1e-12
    proximal_max_iter: int = 1
    _pin: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        check_chain_and_limit(self.model, self.torque_limit)
        object.__setattr__(self, "substeps", positive_integer(self.substeps, "substeps"))
        kp, kd = as_vector(self.stabilization, 2, "stabilization (kp, kd)")
        object.__setattr__(
            self,
            "stabilization",
            (non_negative(kp, "stabilization kp", "1/s^2"), non_negative(kd, "stabilization kd", "1/s")),
        )
        object.__setattr__(self, "proximal_mu", non_negative(self.proximal_mu, "proximal_mu", "N^-1"))
        object.__setattr__(
            self, "proximal_accuracy", positive(self.proximal_accuracy, "proximal_accuracy", "N")
        )
        object.__setattr__(
            self, "proximal_max_iter", positive_integer(self.proximal_max_iter, "proximal_max_iter")
        )
        pin = import_engine("pinocchio")
        robot = pinocchio_model_3d(self.model)
        constraints = grasp_constraints_3d(robot, self.model)
        for constraint in constraints:
            constraint.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(*self.stabilization))
        frames = [
            (robot.getFrameId(f"{g.arm}.tip"), robot.getFrameId(f"object@{g.arm}")) for g in self.model.grasps
        ]
        self._pin.update(
            module=pin,
            robot=robot,
            constraints=constraints,
            frames=frames,
            com=robot.getFrameId("object.com"),
        )
        start = robot.joints[robot.getJointId("object")].idx_v
        self._pin["object_v"] = slice(start, start + 6)

    @property
    def pinocchio_model(self):
        """The ``pinocchio.Model`` (tree) this plant integrates."""
        return self._pin["robot"]

    @property
    def constraint_models(self):
        """Its grasp constraints (``StdVec_RigidConstraintModel``, grasp order)."""
        return self._pin["constraints"]

    # ------------------------------------------------------------------ dynamics
    def _acceleration(self, data: PinocchioPlantData3D, q, v, tau) -> np.ndarray:
        """Pinocchio's constrained acceleration (n + 6,) at (q, v) and joint torques tau."""
        pin = self._pin["module"]
        return pin.constraintDynamics(
            self._pin["robot"],
            data.pin_data,
            q,
            v,
            np.concatenate([tau, np.zeros(6)]),
            self._pin["constraints"],
            data.constraint_datas,
            data.settings,
        ).copy()

    def _rkmk4(self, data: PinocchioPlantData3D, q0, v0, torque_at, h):
        """One RK4 step of length h s in the exponential coordinates delta centred at q0
        (module docstring): (q, v) after it. ``delta' = dIntegrate(q0, delta)^-1 v`` is v for
        the arm joints (vector-space joints: identity) and, for the free flyer,
        ``Jexp6(delta)^-1 v = Jlog6(exp6(delta)) v`` (Pinocchio's SE(3) Jacobians; equal to
        solving with ``dIntegrate`` to 1e-15, at a fraction of the cost)."""
        pin, robot = self._pin["module"], self._pin["robot"]
        body = self._pin["object_v"]

        def rate(delta, v, s):
            q = pin.integrate(robot, q0, delta)
            rate_delta = v.copy()
            rate_delta[body] = pin.Jlog6(pin.exp6(delta[body])) @ v[body]
            return rate_delta, self._acceleration(data, q, v, torque_at(s))

        d1, a1 = v0, self._acceleration(data, q0, v0, torque_at(0.0))  # delta = 0: v
        d2, a2 = rate(0.5 * h * d1, v0 + 0.5 * h * a1, 0.5 * h)
        d3, a3 = rate(0.5 * h * d2, v0 + 0.5 * h * a2, 0.5 * h)
        d4, a4 = rate(h * d3, v0 + h * a3, h)
        delta = (h / 6.0) * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
        return pin.integrate(robot, q0, delta), v0 + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)

    # ------------------------------------------------------------ plant protocol
    def reset(self, q, tau, *, q_dot=None) -> PinocchioPlantData3D:
        """Data at rest or with closure-consistent joint rates (the object's twist follows from
        the model's chart).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joints, rad (m).
        tau : array_like, shape (n_q,)
            Torques, N m.
        q_dot : array_like, shape (n_q,), optional
            Joint rates, rad/s (default zero).

        Returns
        -------
        PinocchioPlantData3D
            The data.

        Raises
        ------
        ParameterError
            q does not close the chain (closure error over :data:`RESET_TOLERANCE`).
        ShapeError
            An argument of the wrong size.
        """
        pin = self._pin["module"]
        n = self.model.joint_count
        q = as_vector(q, n, "q")
        q_dot = np.zeros(n) if q_dot is None else as_vector(q_dot, n, "q_dot")
        q_pin, v_pin = pinocchio_state_3d(self.model, q, q_dot)
        pin_data, datas = constraint_workspace_3d(self._pin["robot"], self._pin["constraints"])
        settings = pin.ProximalSettings(self.proximal_accuracy, self.proximal_mu, self.proximal_max_iter)
        data = PinocchioPlantData3D(q_pin, v_pin, as_vector(tau, n, "tau").copy(), pin_data, datas, settings)
        pin.framesForwardKinematics(self._pin["robot"], pin_data, q_pin)
        error, grasp = self._closure(data)
        if error > RESET_TOLERANCE:
            raise ParameterError(
                f"q = {np.round(q, 6).tolist()}: expected joints that close "
                f"the chain (grasp {grasp!r} is {error:.3g} m or sin(angle) "
                f"off; see model.assembly3d.assemble_3d)"
            )
        return data

    def step(self, data: PinocchioPlantData3D, u, period: float) -> None:
        """Advance ``data`` in place by one period of held torque rate (module docstring: RK4 on
        the Lie group over ``substeps`` steps).

        Parameters
        ----------
        data : PinocchioPlantData3D
            The plant's data.
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.

        Raises
        ------
        ParameterError
            A non-positive period.
        """
        u = as_vector(u, self.model.joint_count, "u")
        period = positive(period, "period", "s")
        tau0, limit = data.tau, np.asarray(self.torque_limit, dtype=float)
        h = period / self.substeps
        q, v = data.q, data.v
        for i in range(self.substeps):
            q, v = self._rkmk4(
                data, q, v, lambda s, start=i * h: saturated_torque(tau0, u, start + s, limit), h
            )
        data.q, data.v = q, v
        data.tau = saturated_torque(tau0, u, period, limit)

    def kinetic_energy(self, data: PinocchioPlantData3D) -> float:
        """The whole tree's kinetic energy (arms and object), Pinocchio's ``computeKineticEnergy``.

        Parameters
        ----------
        data : PinocchioPlantData3D
            The plant's data.

        Returns
        -------
        float
            J.
        """
        pin = self._pin["module"]
        return float(pin.computeKineticEnergy(self._pin["robot"], data.pin_data, data.q, data.v))

    def _closure(self, data: PinocchioPlantData3D) -> tuple[float, str]:
        """(largest pose mismatch, its grasp's arm) from ``data.pin_data.oMf`` (module doc)."""
        placements, worst = data.pin_data.oMf, (0.0, self.model.grasps[0].arm)
        for grasp, (tip, frame) in zip(self.model.grasps, self._pin["frames"]):
            a, b = placements[tip], placements[frame]
            errors = [np.abs(a.translation - b.translation).max()]
            if grasp.kind is GraspKind3D.RIGID:
                turn = a.rotation @ b.rotation.T
                errors.append(np.abs(self._pin["module"].unSkew(turn - turn.T) / 2.0).max())
            worst = max(worst, (float(max(errors)), grasp.arm))
        return worst

    def observe(self, data: PinocchioPlantData3D) -> Observation3D:
        """The sample's :class:`~.plant3d.Observation3D` (module docstring: Readout).

        Parameters
        ----------
        data : PinocchioPlantData3D
            The plant's data.

        Returns
        -------
        Observation3D
            Joints, the object's pose and twist, the wrenches, the closure error.

        Raises
        ------
        FloatingPointError
            The state became non-finite.
        """
        pin, robot = self._pin["module"], self._pin["robot"]
        if not (np.all(np.isfinite(data.q)) and np.all(np.isfinite(data.v))):
            raise FloatingPointError("the 3-D Pinocchio plant's state became non-finite")
        self._acceleration(data, data.q, data.v, data.tau)  # the contact forces
        pin.forwardKinematics(robot, data.pin_data, data.q, data.v)
        pin.updateFramePlacements(robot, data.pin_data)
        com = data.pin_data.oMf[self._pin["com"]]
        twist = pin.getFrameVelocity(
            robot, data.pin_data, self._pin["com"], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        n = self.model.joint_count
        wrenches = contact_wrenches_3d(self.model, self._pin["constraints"], data.constraint_datas)
        return Observation3D(
            data.q[:n].copy(),
            data.v[:n].copy(),
            data.tau.copy(),
            com.translation.copy(),
            com.rotation.copy(),
            twist.linear.copy(),
            twist.angular.copy(),
            np.concatenate(wrenches),
            self._closure(data)[0],
        )
