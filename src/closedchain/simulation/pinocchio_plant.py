"""The five-bar simulated by Pinocchio's constrained forward dynamics (an independent plant).

Pinocchio (https://github.com/stack-of-tasks/pinocchio, 4.x) builds kinematic
TREES only, so the closed chain is cut at the right tip and closed again by a
rigid constraint:

* Model (:func:`fivebar_pinocchio_model`), one tree under the universe, built in
  code for any :class:`~closedchain.model.FiveBar`, planar in the world x-y plane:

  - universe -> ``theta1`` (revolute z, at (0, 0, 0)) -> link 1 -> ``theta2``
    (revolute z, at (l1, 0, 0) in link 1) -> link 2 -> the object;
  - universe -> ``theta3`` (revolute z, at (l0, 0, 0)) -> link 3 -> ``theta4``
    (revolute z, at (l3, 0, 0) in link 3) -> link 4 -> frame ``right_tip``
    at (l4, 0, 0).

  Every joint frame coincides with the world at q = 0 and rotates about +z, so
  q = (theta1, theta2, theta3, theta4) are exactly the paper's angles: theta1,
  theta3 absolute from +x, theta2, theta4 relative. Each link is a thin uniform
  rod of mass ``link_mass`` (centre at mid-length, inertia m l^2 / 12 about
  the transverse axes, 0 about the rod axis). The object is a point mass
  ``object_mass`` (zero rotational inertia) RIGIDLY attached to link 2 at its
  tip (frame ``object``): with zero rotational inertia the object's rotation
  carries no energy, so this is the same mechanics as the paper's revolute pair
  and needs no fifth joint (link 2's rod inertia keeps the mass matrix
  positive definite). Gravity (0, -g, 0).

* Closure (:func:`closure_constraint`): a ``RigidConstraintModel`` of type
  ``CONTACT_3D`` (a bilateral point constraint) between the ``object`` frame
  (joint 1 of the constraint) and the ``right_tip`` frame (joint 2), expressed
  ``LOCAL_WORLD_ALIGNED`` (origin at the object, world axes).
  ``constraintDynamics`` returns in ``contact_force`` the force the constraint
  applies on the body of its joint 1, i.e. the right arm's force ON THE OBJECT,
  F2, in world axes (sign and frame checked in tests/test_pinocchio_plant.py;
  ``LOCAL`` would give the same force in the object frame, rotated by
  theta1 + theta2). ``WORLD`` is refused by ``constraintDynamics``.

* The redundant z row: all joints turn about z and every point has z = 0, so
  the constraint Jacobian's z row and the z entry of its right-hand side are
  exactly zero, and the Delassus matrix G = J M^-1 J^T (3x3) is singular.
  Pinocchio's proximal algorithm (``ProximalSettings(mu > 0)``) factors
  G + mu I instead and iterates lambda_{k+1} = (G + mu I)^-1 (rhs + mu lambda_k):
  the z component stays exactly 0 and the x-y components converge with the
  contraction factor mu / (sigma + mu) per iteration, sigma >= ~1 / object_mass
  the smallest x-y eigenvalue of G. With mu = 1e-8 one iteration leaves a
  relative error ~1e-7 and two ~1e-14; the fixed point is the exact rigid
  solution (proximal regularisation is unbiased once converged). The loop stops
  when lambda changes by less than 1e-10 N (``relative_accuracy``; the
  ``absolute_residual`` Pinocchio reports is not a usable criterion here: it
  stays O(1e4) on converged solutions) or after 10 iterations.

* Integration: q, v by classical RK4 (:func:`~.plant.rk4_period`), ``substeps``
  steps per control period, every stage one ``constraintDynamics`` call with the
  applied torque tau(s) = saturated_torque(tau_k, u, s, limit). Drift of the
  closure (RK4 truncation error integrates twice in the constraint direction) is
  corrected by Baumgarte stabilisation inside the constraint acceleration,
  e'' = -Kp e - Kd e' with Kp = w^2, Kd = 2 w (critically damped, both poles at
  -w), w = ``baumgarte_frequency`` = 100 rad/s by default: fast against the
  1 s - 2 s manoeuvres (the drift is pulled back within ~50 ms) and slow
  against the RK4 step (w h = 0.025 at h = 0.25 ms, far inside RK4's stability
  region, so the correction neither rings nor stiffens the integration). The
  correction only acts along the constraint. Measured closure error on the
  paper's runs: 4e-12 m (line), 5e-13 m (circle); without Baumgarte 1.7e-10 m
  and 5e-11 m, with w = 1000 rad/s 3e-10 m (the correction then amplifies
  rounding). So no position projection is done.

Units: m, kg, s, rad, N, N m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, positive
from ..errors import MissingDependencyError, ParameterError
from ..model import FiveBar
from .plant import Observation, rk4_period, saturated_torque

__all__ = ["PinocchioPlant", "PinocchioPlantData", "closure_constraint",
           "fivebar_pinocchio_model", "import_pinocchio"]

#: Frame names in the Pinocchio model.
OBJECT_FRAME, RIGHT_TIP_FRAME = "object", "right_tip"
#: Joint names in the Pinocchio model, in q order.
JOINT_NAMES = ("theta1", "theta2", "theta3", "theta4")
#: Proximal settings: regularisation mu, stop when lambda changes < 1e-10 N, at most 10 iterations.
PROXIMAL_MU, PROXIMAL_ACCURACY, PROXIMAL_MAX_ITER = 1e-8, 1e-10, 10


def import_pinocchio():
    """The ``pinocchio`` module; MissingDependencyError (an ImportError) saying how to install it."""
    try:
        import pinocchio
    except ImportError:
        raise MissingDependencyError(
            "Pinocchio is not installed: pip install 'closedchain[pinocchio]'") from None
    return pinocchio


def _rod(pin, mass: float, length: float):
    """Thin uniform rod along the body x axis from the joint: centre at l/2, I = m l^2 / 12."""
    transverse = mass * length * length / 12.0
    return pin.Inertia(mass, np.array([0.5 * length, 0.0, 0.0]),
                       np.diag([0.0, transverse, transverse]))


def _along_x(pin, length: float):
    return pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))


def fivebar_pinocchio_model(model: FiveBar, *, link_mass: float = 1e-3):
    """A ``pinocchio.Model`` of the five-bar ``model`` cut open at the right tip (see module doc).

    Joints ``theta1..theta4`` (revolute z; q = the paper's angles), frames
    ``object`` (left tip, carries the point mass) and ``right_tip``; thin-rod
    links of ``link_mass`` kg each; gravity (0, -g, 0). The loop is closed by
    :func:`closure_constraint`. The assembly mode (elbow signs) is not part of
    the tree: it is the choice of q (``model.inverse_kinematics``).
    """
    pin = import_pinocchio()
    if not isinstance(model, FiveBar):
        raise ParameterError(f"model = {model!r}: expected a FiveBar")
    link_mass = positive(link_mass, "link_mass", "kg")
    l0 = model.base_separation
    (l1, l2), (l3, l4) = model.left_links, model.right_links
    robot = pin.Model()
    robot.name = "fivebar"
    robot.gravity = pin.Motion(np.array([0.0, -model.gravity, 0.0, 0.0, 0.0, 0.0]))
    joint1 = robot.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), JOINT_NAMES[0])
    robot.appendBodyToJoint(joint1, _rod(pin, link_mass, l1), pin.SE3.Identity())
    joint2 = robot.addJoint(joint1, pin.JointModelRZ(), _along_x(pin, l1), JOINT_NAMES[1])
    robot.appendBodyToJoint(joint2, _rod(pin, link_mass, l2), pin.SE3.Identity())
    robot.appendBodyToJoint(   # the object: a point mass at link 2's tip
        joint2, pin.Inertia(model.object_mass, np.array([l2, 0.0, 0.0]), np.zeros((3, 3))),
        pin.SE3.Identity())
    joint3 = robot.addJoint(0, pin.JointModelRZ(), _along_x(pin, l0), JOINT_NAMES[2])
    robot.appendBodyToJoint(joint3, _rod(pin, link_mass, l3), pin.SE3.Identity())
    joint4 = robot.addJoint(joint3, pin.JointModelRZ(), _along_x(pin, l3), JOINT_NAMES[3])
    robot.appendBodyToJoint(joint4, _rod(pin, link_mass, l4), pin.SE3.Identity())
    # Inertia already appended above: the frames carry none (append_inertia=False).
    robot.addFrame(pin.Frame(OBJECT_FRAME, joint2, _along_x(pin, l2), pin.FrameType.OP_FRAME),
                   False)
    robot.addFrame(pin.Frame(RIGHT_TIP_FRAME, joint4, _along_x(pin, l4), pin.FrameType.OP_FRAME),
                   False)
    return robot


def closure_constraint(robot, *, baumgarte_frequency: float = 100.0,
                       reference_frame: str = "LOCAL_WORLD_ALIGNED"):
    """The rigid point constraint object == right tip, a ``pinocchio.RigidConstraintModel``.

    CONTACT_3D between frame ``object`` (constraint joint 1: its ``contact_force``
    is the force ON THE OBJECT) and frame ``right_tip`` (joint 2), in
    ``reference_frame`` ("LOCAL_WORLD_ALIGNED" or "LOCAL"), with Baumgarte gains
    Kp = w^2 (1/s^2), Kd = 2 w (1/s), w = ``baumgarte_frequency`` rad/s (0: none).
    """
    pin = import_pinocchio()
    w = float(baumgarte_frequency)
    if not (np.isfinite(w) and w >= 0.0):
        raise ParameterError(f"baumgarte_frequency = {baumgarte_frequency!r}: expected a "
                             "non-negative number (rad/s)")
    frames = {}
    for name in (OBJECT_FRAME, RIGHT_TIP_FRAME):
        frame = robot.frames[robot.getFrameId(name)]
        frames[name] = (frame.parentJoint, frame.placement)
    constraint = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, robot, *frames[OBJECT_FRAME], *frames[RIGHT_TIP_FRAME],
        getattr(pin.ReferenceFrame, reference_frame))
    constraint.name = "closure"
    constraint.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(w * w, 2.0 * w))
    return constraint


@dataclass
class PinocchioPlantData:
    """Mutable data of a :class:`PinocchioPlant`.

    q (4,) rad = (theta1..theta4); v (4,) rad/s; tau (4,) N m, the torque state;
    pin_data, constraint_datas, settings: Pinocchio's work space
    (``pinocchio.Data``, ``StdVec_RigidConstraintData``, ``ProximalSettings``).
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    pin_data: Any = field(repr=False)
    constraint_datas: Any = field(repr=False)
    settings: Any = field(repr=False)


@dataclass(frozen=True)
class PinocchioPlant:
    """The five-bar in Pinocchio: tree + rigid closure, constrained forward dynamics, RK4.

    model: the mechanism (object mass, lengths, gravity, assembly mode).
    torque_limit: N m, every joint.  link_mass: kg per link (thin rods; the
    reduced model's links are massless).  substeps: RK4 steps per control period.
    baumgarte_frequency: w rad/s of the closure's Baumgarte correction (Kp = w^2,
    Kd = 2 w).  See the module docstring for the formulation.
    """

    model: FiveBar
    torque_limit: float = 150.0
    link_mass: float = 1e-3
    substeps: int = 4
    baumgarte_frequency: float = 100.0
    reports_closure = True
    _pin: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        pin = import_pinocchio()
        if not isinstance(self.model, FiveBar):
            raise ParameterError(f"model = {self.model!r}: expected a FiveBar")
        limit = self.torque_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ParameterError(f"torque_limit = {limit!r}: expected a positive number (N m)")
        object.__setattr__(self, "torque_limit", float(limit))
        object.__setattr__(self, "link_mass", positive(self.link_mass, "link_mass", "kg"))
        substeps = self.substeps
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ParameterError(f"substeps = {substeps!r}: expected a positive integer")
        robot = fivebar_pinocchio_model(self.model, link_mass=self.link_mass)
        constraints = pin.StdVec_RigidConstraintModel()
        constraints.append(closure_constraint(robot, baumgarte_frequency=self.baumgarte_frequency))
        self._pin.update(module=pin, robot=robot, constraints=constraints,
                         object_frame=robot.getFrameId(OBJECT_FRAME),
                         tip_frame=robot.getFrameId(RIGHT_TIP_FRAME))

    # ------------------------------------------------------------ dynamics
    def new_data(self) -> tuple:
        """Fresh Pinocchio work space: (Data, constraint datas, ProximalSettings)."""
        pin, robot, constraints = (self._pin[k] for k in ("module", "robot", "constraints"))
        pin_data = robot.createData()
        constraint_datas = pin.StdVec_RigidConstraintData()
        for constraint in constraints:
            constraint_datas.append(constraint.createData())
        pin.initConstraintDynamics(robot, pin_data, constraints, constraint_datas)
        settings = pin.ProximalSettings(PROXIMAL_ACCURACY, PROXIMAL_ACCURACY, PROXIMAL_MU,
                                        PROXIMAL_MAX_ITER)
        return pin_data, constraint_datas, settings

    def constrained_dynamics(self, data: PinocchioPlantData, q, v, tau):
        """Pinocchio's constrained forward dynamics: (q_ddot (4,) rad/s^2, F2 (2,) N).

        F2 is the constraint force on the object (the right arm's force), world axes.
        Uses (and overwrites) the work space in ``data``, not its state.
        """
        pin = self._pin["module"]
        a = pin.constraintDynamics(self._pin["robot"], data.pin_data, q, v, tau,
                                   self._pin["constraints"], data.constraint_datas, data.settings)
        return a.copy(), data.constraint_datas[0].contact_force.linear[0:2].copy()

    # ------------------------------------------------------------ Plant protocol
    def reset(self, theta_L, tau) -> PinocchioPlantData:
        """Data at rest with left-arm angles ``theta_L`` (2,) rad, torques ``tau`` (4,) N m.

        q closes the loop in the model's assembly mode (its inverse kinematics).
        """
        theta_L = as_vector(theta_L, 2, "theta_L")
        q = np.asarray(self.model.inverse_kinematics(self.model.object_position(theta_L)), float)
        q[0:2] = theta_L   # exactly the given angles (the IK wraps theta1 to (-pi, pi])
        return PinocchioPlantData(q, np.zeros(4), as_vector(tau, 4, "tau").copy(),
                                  *self.new_data())

    def step(self, data: PinocchioPlantData, u, period: float) -> None:
        """Advance ``data`` by one control period of held torque rate ``u`` (4,) N m/s."""
        u = as_vector(u, 4, "u")
        pin, robot = self._pin["module"], self._pin["robot"]
        constraints, cdatas = self._pin["constraints"], data.constraint_datas
        pdata, settings, tau0, limit = data.pin_data, data.settings, data.tau, self.torque_limit

        def derivative(state, tau):
            a = pin.constraintDynamics(robot, pdata, state[0:4], state[4:8], tau, constraints,
                                       cdatas, settings)
            return np.concatenate([state[4:8], a])

        state = rk4_period(derivative, np.concatenate([data.q, data.v]),
                           lambda s: saturated_torque(tau0, u, s, limit), period, self.substeps)
        data.q, data.v = state[0:4], state[4:8]
        data.tau = saturated_torque(tau0, u, period, limit)

    def observe(self, data: PinocchioPlantData) -> Observation:
        """Joint state, object motion from Pinocchio's kinematics, F2 from the constraint, F1 by Newton.

        F1 = m a_obj + m g e_y - F2 with a_obj Pinocchio's object acceleration;
        closure_error = |right tip - object| (m).
        """
        if not (np.all(np.isfinite(data.q)) and np.all(np.isfinite(data.v))):
            raise FloatingPointError(
                "the plant state became non-finite during the last control period")
        pin, robot = self._pin["module"], self._pin["robot"]
        a, force_right = self.constrained_dynamics(data, data.q, data.v, data.tau)
        pdata, frame, tip = data.pin_data, self._pin["object_frame"], self._pin["tip_frame"]
        pin.forwardKinematics(robot, pdata, data.q, data.v, a)
        pin.updateFramePlacements(robot, pdata)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        position = pdata.oMf[frame].translation.copy()
        velocity = pin.getFrameVelocity(robot, pdata, frame, world).linear[0:2].copy()
        acceleration = pin.getFrameClassicalAcceleration(robot, pdata, frame, world).linear[0:2]
        mass = self.model.object_mass
        force_left = mass * (acceleration + np.array([0.0, self.model.gravity])) - force_right
        return Observation(
            theta=data.q.copy(),
            theta_dot=data.v.copy(),
            torque=data.tau.copy(),
            position=position[0:2],
            velocity=velocity,
            force_left=force_left,
            force_right=force_right,
            closure_error=float(np.linalg.norm(pdata.oMf[tip].translation - position)),
        )
