"""Any planar closed chain simulated by Pinocchio's constrained forward dynamics (an
independent plant).

Pinocchio (https://github.com/stack-of-tasks/pinocchio) builds kinematic TREES only, so
the chain is one tree plus a rigid constraint per grasp:

* Model (:func:`mechanism_pinocchio_model`), built in code for any
  :class:`~closedchain.model.Mechanism` (not from MJCF: Pinocchio's MJCF parser keeps only
  the first top-level body), planar in the world x-y plane:

  - per arm, revolute-z joints ``arm.k`` under the universe: joint 1 at (base, 0) turned by
    base_angle + offset_1, joint k at (l_{k-1}, 0, 0) of link k-1 turned by offset_k, so
    Pinocchio's q is the model's relative angle; link inertias from the plant's mechanism
    (:func:`~._engine_common.engine_mechanism`: massless links get ``link_mass``); frame
    ``arm.tip`` at (l_n, 0, 0) of the last link;
  - the object, a free planar body: prismatic x ``object.x``, prismatic y ``object.y``
    (massless carriers) and, for a rigid object, revolute z ``object.angle`` carrying its
    inertia. Its joints are the pose (x, y[, angle]) exactly, in world axes, so the state
    is a plain vector (q, pose) and classical RK4 applies (a ``JointModelPlanar`` would
    store (cos, sin) and body-frame rates: RK4 would need the Lie-group integrate);
    frames ``object@arm`` at each grasp point, turned by the grasp angle (rigid grasps).

* Grasps (:func:`grasp_constraints`): one ``RigidConstraintModel`` per grasp between
  ``object@arm`` (constraint joint 1) and ``arm.tip`` (joint 2), LOCAL_WORLD_ALIGNED
  (origin at the grasp point, world axes): CONTACT_3D for a pin, CONTACT_6D for a rigid
  grasp. ``contact_force`` is then the wrench the constraint applies on joint 1's body -
  the ARM'S wrench ON THE OBJECT at the grasp point, world frame: (fx, fy) for a pin,
  (fx, fy, moment about the grasp point) for a rigid grasp (tests/test_pinocchio_plant.py
  checks this against Pinocchio's own equations of motion and against MuJoCo).

* Redundant rows: all joints turn about z and every point has z = 0, so a pin's z row and
  a rigid grasp's f_z, m_x, m_y rows are identically zero and the Delassus matrix is
  singular. The proximal algorithm (``ProximalSettings(mu > 0)``) factors G + mu I and
  iterates lambda_{k+1} = (G + mu I)^-1 (rhs + mu lambda_k): the zero rows stay exactly 0,
  the others converge with the factor mu / (sigma + mu) per iteration (sigma the smallest
  non-zero eigenvalue of G); with mu = 1e-8 two or three iterations reach the stop
  (measured on every test mechanism), and the fixed point is the exact rigid solution.
  Stop: lambda changes by < 1e-10 N, or 10 iterations.

* Integration: classical RK4 (:func:`~.plant.rk4_period`), ceil(period / ``timestep``)
  equal steps per control period (2.5e-4 s: four per 1 ms period), every stage one
  ``constraintDynamics`` call at the torque state tau(s) = saturated_torque(tau_k, u, s,
  limit). Closure drift (RK4's truncation error integrates twice along the constraint) is
  corrected by Baumgarte stabilisation inside the constraint acceleration, e'' = -Kp e - Kd
  e' with Kp = w^2, Kd = 2 w, w = ``baumgarte_frequency`` = 100 rad/s: fast against the
  manoeuvres, slow against the step (w h = 0.025), so it neither rings nor stiffens.

Readout: the wrenches are ``contact_force`` at the state and torque state;
closure_error is :func:`~._engine_common.closure_residual` of the frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, non_negative, positive
from ..model.mechanism import Mechanism, as_mechanism
from ._engine_common import (
    DEFAULT_LINK_MASS,
    _INSTALL,
    engine_mechanism,
    import_engine,
    start_state,
    step_count,
)
from ._engine_common import torque_limit as _limit
from ._pinocchio_parts import PROXIMAL_ACCURACY, PROXIMAL_MAX_ITER, PROXIMAL_MU, ROD_AXIAL  # noqa: F401
from ._pinocchio_parts import _frame, build_model, constraint_dynamics, constraint_models, readout, workspace
from .plant import Observation, rk4_period, saturated_torque

__all__ = [
    "INSTALL_MESSAGE",
    "PinocchioPlant",
    "PinocchioPlantData",
    "grasp_constraints",
    "import_pinocchio",
    "mechanism_pinocchio_model",
]

INSTALL_MESSAGE = _INSTALL["pinocchio"]
OBJECT_JOINTS = ("object.x", "object.y", "object.angle")


def import_pinocchio():
    """The ``pinocchio`` module; MissingDependencyError (an ImportError) saying how to install it.

    Returns
    -------
    module
        ``pinocchio``.

    Raises
    ------
    MissingDependencyError
        Pinocchio is not installed (the message says how to install it).
    """
    return import_engine("pinocchio")


def mechanism_pinocchio_model(model, *, link_mass: float = DEFAULT_LINK_MASS):
    """A ``pinocchio.Model`` of ``model`` (a Mechanism or a FiveBar) cut open at every grasp
    (see the module docstring): joints ``arm.k`` then ``object.x``, ``object.y`` [,
    ``object.angle``] (q = (q, pose)), frames ``arm.tip`` and ``object@arm``, gravity
    (0, -g, 0). Massless links get ``link_mass`` kg. Close it with :func:`grasp_constraints`.

    Parameters
    ----------
    model : Mechanism or FiveBar
        The chain.
    link_mass : float
        kg given to each massless link.

    Returns
    -------
    pinocchio.Model
        nq = nv = n_q + pose_size.

    Raises
    ------
    MissingDependencyError
        Pinocchio is not installed.
    """
    return build_model(import_pinocchio(), engine_mechanism(model, link_mass), OBJECT_JOINTS)


def grasp_constraints(robot, model, *, baumgarte_frequency: float = 100.0):
    """One ``pinocchio.RigidConstraintModel`` per grasp of ``model`` (a Mechanism or a
    FiveBar) on ``robot`` (:func:`mechanism_pinocchio_model`), in grasp order: CONTACT_3D
    (pin) / CONTACT_6D (rigid) between frames ``object@arm`` (joint 1: its contact_force
    acts ON THE OBJECT) and ``arm.tip`` (joint 2), LOCAL_WORLD_ALIGNED, with Baumgarte gains
    Kp = w^2 (1/s^2), Kd = 2 w (1/s), w = ``baumgarte_frequency`` rad/s (0: none).

    Parameters
    ----------
    robot : pinocchio.Model
        From :func:`mechanism_pinocchio_model`.
    model : Mechanism or FiveBar
        The chain (its grasps).
    baumgarte_frequency : float
        w, rad/s (>= 0).

    Returns
    -------
    pinocchio.StdVec_RigidConstraintModel
        One constraint per grasp (3 rows per pin, 6 per rigid grasp).

    Raises
    ------
    ParameterError
        A negative or non-finite ``baumgarte_frequency``.
    """
    pin = import_pinocchio()
    w = non_negative(baumgarte_frequency, "baumgarte_frequency", "rad/s")
    return constraint_models(pin, robot, as_mechanism(model).grasps, w)


@dataclass
class PinocchioPlantData:
    """Mutable data of a :class:`PinocchioPlant`.

    Attributes
    ----------
    q : ndarray, shape (n_q + pose_size,)
        (joint angles rad, object pose m [, rad]).
    v : ndarray, shape (n_q + pose_size,)
        Their rates, rad/s, m/s [, rad/s].
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    pin_data, constraint_datas, settings
        Pinocchio's work space (:meth:`PinocchioPlant.new_workspace`).
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    pin_data: Any = field(repr=False)
    constraint_datas: Any = field(repr=False)
    settings: Any = field(repr=False)


@dataclass(frozen=True)
class PinocchioPlant:
    """A planar closed chain in Pinocchio: tree + rigid grasp constraints, RK4.

    See the module doc.

    Attributes
    ----------
    model : Mechanism
        The Mechanism (or FiveBar, given); the plant simulates, and keeps as ``model``, its
        :func:`~._engine_common.engine_mechanism` (massless links given ``link_mass`` kg).
    torque_limit : float or tuple
        N m, one for every joint or one per joint.
    link_mass : float
        kg given to massless links.
    timestep : float
        The largest RK4 step, s.
    baumgarte_frequency : float
        w rad/s of the closure's correction.

    Raises
    ------
    MissingDependencyError
        Pinocchio is not installed.
    ParameterError
        A bad torque limit, timestep or Baumgarte frequency (the message names it).
    """

    model: Mechanism  # (a FiveBar too: made a Mechanism at init)
    torque_limit: float | tuple = 150.0
    link_mass: float = DEFAULT_LINK_MASS
    timestep: float = 2.5e-4
    baumgarte_frequency: float = 100.0
    reports_closure = True
    _pin: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        pin = import_pinocchio()
        mechanism = engine_mechanism(self.model, self.link_mass)
        object.__setattr__(self, "model", mechanism)
        object.__setattr__(self, "torque_limit", _limit(self.torque_limit, mechanism.joint_count))
        object.__setattr__(self, "timestep", positive(self.timestep, "timestep", "s"))
        robot = mechanism_pinocchio_model(mechanism)
        constraints = grasp_constraints(robot, mechanism, baumgarte_frequency=self.baumgarte_frequency)
        frames = [(_frame(robot, f"{g.arm}.tip"), _frame(robot, f"object@{g.arm}")) for g in mechanism.grasps]
        self._pin.update(module=pin, robot=robot, constraints=constraints, frames=frames)

    @property
    def pinocchio_model(self):
        """The ``pinocchio.Model`` (tree) this plant integrates."""
        return self._pin["robot"]

    @property
    def constraint_models(self):
        """Its grasp constraints (``StdVec_RigidConstraintModel``, grasp order)."""
        return self._pin["constraints"]

    def new_workspace(self) -> tuple:
        """Fresh Pinocchio work space: (Data, constraint datas, ProximalSettings).

        Returns
        -------
        pin_data : pinocchio.Data
        constraint_datas : pinocchio.StdVec_RigidConstraintData
        settings : pinocchio.ProximalSettings
        """
        return workspace(*(self._pin[k] for k in ("module", "robot", "constraints")))

    def _full_torque(self, tau) -> np.ndarray:
        return np.concatenate([tau, np.zeros(self.model.object.pose_size)])

    def _dynamics(self, data: PinocchioPlantData, q, v, tau) -> np.ndarray:
        return constraint_dynamics(self._pin, data, q, v, self._full_torque(tau))

    # ------------------------------------------------------------ Plant protocol
    def reset(self, q, pose, tau) -> PinocchioPlantData:
        """Data at rest at the closed configuration (q (n_q,), pose), torques tau (n_q,) N m.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joint angles, rad.
        pose : array_like, shape (pose_size,)
            Object pose, m [, rad].
        tau : array_like, shape (n_q,)
            Torque state, N m.

        Returns
        -------
        PinocchioPlantData

        Raises
        ------
        ParameterError
            (q, pose) does not close the chain (residual over 1e-6 of the largest reach).
        ShapeError
            An argument of the wrong size.
        """
        q, pose, tau = start_state(self.model, q, pose, tau)
        full = np.concatenate([q, pose])
        return PinocchioPlantData(full, np.zeros(len(full)), tau, *self.new_workspace())

    def step(self, data: PinocchioPlantData, u, period: float) -> None:
        """Advance ``data`` by one control period of held torque rate ``u`` (n_q,) N m/s.

        Parameters
        ----------
        data : PinocchioPlantData
            Advanced in place.
        u : array_like, shape (n_q,)
            Torque rate, N m/s.
        period : float
            s.
        """
        u = as_vector(u, self.model.joint_count, "u")
        size, tau0 = len(data.q), data.tau
        limit = np.asarray(self.torque_limit, dtype=float)

        def derivative(state, tau):
            return np.concatenate([state[size:], self._dynamics(data, state[:size], state[size:], tau)])

        state = rk4_period(
            derivative,
            np.concatenate([data.q, data.v]),
            lambda s: saturated_torque(tau0, u, s, limit),
            period,
            step_count(period, self.timestep),
        )
        data.q, data.v = state[:size], state[size:]
        data.tau = saturated_torque(tau0, u, period, limit)

    def _check(self, data: PinocchioPlantData) -> None:
        if not (np.all(np.isfinite(data.q)) and np.all(np.isfinite(data.v))):
            raise FloatingPointError("the plant state became non-finite during the last control period")

    def accelerations(self, data: PinocchioPlantData) -> tuple[np.ndarray, np.ndarray]:
        """(q_ddot (n_q,), pose_ddot) at the data's state and torque state.

        Parameters
        ----------
        data : PinocchioPlantData

        Returns
        -------
        q_ddot : ndarray, shape (n_q,)
            rad/s^2.
        pose_ddot : ndarray, shape (pose_size,)
            m/s^2 [, rad/s^2].

        Raises
        ------
        FloatingPointError
            The state is not finite (the last period failed).
        """
        self._check(data)
        a = self._dynamics(data, data.q, data.v, data.tau)
        n = self.model.joint_count
        return a[:n], a[n:]

    def observe(self, data: PinocchioPlantData) -> Observation:
        """Joints, the object's pose and rate, the grasp wrenches (contact_force: arm on
        object, world, moment about the grasp point) and the closure residual.

        Parameters
        ----------
        data : PinocchioPlantData

        Returns
        -------
        Observation
            Its wrenches: n_c values, (fx, fy) N per pin, (fx, fy, m) N, N m per rigid grasp.

        Raises
        ------
        FloatingPointError
            The state is not finite (the last period failed).
        """
        self._check(data)
        self._dynamics(data, data.q, data.v, data.tau)  # forces, and oMi at q
        return readout(self.model, data, self._pin["frames"])
