"""Any planar closed chain as a MuJoCo model: an independent plant.

:func:`mechanism_mjcf` writes the MJCF (a string, no assets) of any
:class:`~closedchain.model.Mechanism`; :class:`MujocoPlant` drives it through the
:class:`~.plant.Plant` protocol. MuJoCo is an optional extra, imported lazily: this
module imports without it, and constructing a plant without it raises a
MissingDependencyError (an ImportError) saying how to install it.

Model (plane x-y, gravity (0, -g, 0), no contacts, no damping, no joint limits)::

    world ── {arm}.1 (hinge {arm}.1 at (base, 0), turned by base_angle + offset_1)
               └─ {arm}.2 (hinge at (l_1, 0, 0) of link 1, turned by offset_2) ... site {arm}.tip
          ── object (slide object.x, slide object.y [, hinge object.angle]),
               sites object@{arm} at each grasp point, turned by the grasp angle (rigid)
    equality per grasp: connect (pin) / weld (rigid) between site object@{arm} (site1)
               and site {arm}.tip (site2)

Every joint angle is the model's relative angle q (joint names ``arm.k``), and the object
joints are its pose (x, y[, angle]) exactly, so qpos = (q, pose) up to MuJoCo's tree
order (:attr:`MujocoPlant.qpos_addresses`). Links are the plant's mechanism's
(:func:`~._engine_common.engine_mechanism`: massless links get ``link_mass``): an
``inertial`` element each (inertia I about z, I about y, 1e-2 I about the link axis), and
``inertiafromgeom="false"``, so the (visual, contact-free) geoms carry no mass.

Why a free object with every grasp an equality (rather than the object hanging from the
first arm's tip): all grasps are treated alike, so every wrench is read the same way, from
its own constraint rows, and nothing depends on the grasp order; a point object needs no
fictitious rotational inertia (it has no hinge), a rigid object's pose is its joints. A
planar weld constrains 6 directions of which 3 (z, rotations about x, y) are identically
zero rows, a connect 3 of which 1; with MuJoCo's regularisation (R > 0) those rows carry
exactly zero force, and Newton solves the rest (checked in tests/test_mujoco_plant.py).
Site semantics (``site1``/``site2``) make the constraint "the two frames coincide",
independent of the compile pose (q = 0, the object at the origin).

Solver settings, and why (measured against the Pinocchio plant, itself within 1e-6 N of
the reduced model, on 100 ms open-loop runs of every mechanism of tests/_mechanisms.py):

* ``timestep = 1e-4`` s, ``integrator = "RK4"``: ten steps per 1 ms control period;
* ``solimp = (0.9999, 0.9999, 0.001, 0.5, 2)``: impedance d = 0.9999, MuJoCo's maximum, at
  every violation: at an instant all but ~(1 - d) of the rigid constraint force is
  delivered (measured: up to 4e-4 of it on the first sample after a reset, until the
  constraint has taken up its deflection), once settled all of it. MuJoCo's defaults
  (0.9, 0.95, ...) lost 2.5 % of the force and opened the closure by metres in the
  paper's loop (five-bar-only version of this plant);
* equality ``solref = (5 timestep, 1)``, critically damped. Two errors pull in opposite
  directions: RK4's truncation error on the stiff constraint mode, fed by the
  velocity-product term J' q' of the reference acceleration, scales as (timestep /
  timeconst)^4 |q'|^2 (the five-bar-only plant's (2 timestep, 1) left 0.047 N of 13 N on
  the redundant box at 9 rad/s; 5 timestep: 1e-3 N), and the constraint's lag grows as
  timeconst^2 (biped: 1e-5 N at 5 timestep, 5e-4 N at 10). At 5 timestep the wrenches
  agree within 3.2e-5 N (1.2e-6 of the largest) on the other mechanisms, and the closure
  stays below 1 um (0.8 um on the five-bar's 1 g links, whose tips the constraint
  carries; 1.8 um in the paper's loop, through its saturated start);
* ``solver = "Newton"``, ``iterations = 100``, ``tolerance = 1e-12``, dense Jacobians.

Torque within a control period: before each MuJoCo step the motors get the torque state at
the MIDPOINT of that step, :func:`~._engine_common.midpoint_torques` (the exact impulse of
the ramp). The period is split into ceil(period / timestep) equal steps.

Readout (:meth:`MujocoPlant.observe`): ``mj_forward`` at the torque state, then per grasp
the generalized force its constraint rows put on the object's joints,
``Q = J_obj^T efc_force`` (J_obj: the rows' ``efc_J`` columns of the object's dofs). The
constraint is site1 (object) - site2 (tip), so Q is the force/moment of the ARM ON THE
OBJECT: (fx, fy) along the world slides, and about the object hinge the moment about the
frame origin, ``(R r) x f + m``. The wrench reported is (fx, fy) for a pin and (fx, fy,
m) for a rigid grasp, m about the grasp point (world frame). This needs no knowledge of
how MuJoCo parametrises the weld's rotation rows (a half-angle quaternion error).
closure_error: :func:`~._engine_common.closure_residual` of the sites' frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, positive
from ..errors import ParameterError
from ..model.mechanism import Mechanism
from ._engine_common import (
    DEFAULT_LINK_MASS,
    _INSTALL,
    engine_mechanism,
    import_engine,
    mujoco_period,
    start_state,
)
from ._engine_common import torque_limit as _limit
from ._mujoco_parts import INERTIA_FLOOR, OBJECT_GYRATION2, ROD_AXIAL, grasp_wrenches  # noqa: F401
from ._mujoco_parts import _numbers, mjcf_document, model_ids, readout, rest_data
from .plant import Observation

__all__ = [
    "INSTALL_MESSAGE",
    "INTEGRATORS",
    "MujocoPlant",
    "MujocoPlantData",
    "RIGID_SOLIMP",
    "mechanism_mjcf",
]

INSTALL_MESSAGE = _INSTALL["mujoco"]
INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
#: Default time constant of the grasp equalities, in timesteps (module docstring).
SOLREF_STEPS = 5.0
#: Near-rigid impedance: MuJoCo's largest d (0.9999) at every violation.
RIGID_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


def mechanism_mjcf(
    model,
    *,
    link_mass: float = DEFAULT_LINK_MASS,
    torque_limit=150.0,
    timestep: float = 1e-4,
    integrator: str = "RK4",
    solref=None,
    solimp=RIGID_SOLIMP,
    iterations: int = 100,
    tolerance: float = 1e-12,
) -> str:
    """MJCF (a string, no assets) of ``model`` (a Mechanism or a FiveBar), massless links
    given ``link_mass`` kg (see the module docstring for the layout and the defaults).

    Parameters
    ----------
    model : Mechanism or FiveBar
        The chain.
    link_mass : float
        kg given to each massless link (:func:`~._engine_common.engine_mechanism`).
    torque_limit : float or array_like, shape (n_q,)
        ctrlrange +/- N m of the motors (one, or one per joint).
    timestep : float
        s (> 0).
    integrator : str
        One of :data:`INTEGRATORS`.
    solref : array_like, shape (2,), optional
        (timeconst s, dampratio) of the grasp equalities (default (5 timestep, 1)).
    solimp : array_like, shape (5,)
        Their impedance (5 numbers).
    iterations : int
        The Newton solver's iterations (>= 1).
    tolerance : float
        The Newton solver's tolerance (> 0).

    Returns
    -------
    str
        The MJCF document.

    Raises
    ------
    ParameterError
        A bad link mass, torque limit, timestep, integrator, solref, solimp, iteration
        count or tolerance (the message names it).
    """
    mechanism = engine_mechanism(model, link_mass)
    limits = np.broadcast_to(
        np.asarray(_limit(torque_limit, mechanism.joint_count), float), (mechanism.joint_count,)
    )
    timestep = positive(timestep, "timestep", "s")
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r}: expected one of {', '.join(INTEGRATORS)}")
    solref = (SOLREF_STEPS * timestep, 1.0) if solref is None else _numbers(solref, "solref", 2)
    solimp = _numbers(solimp, "solimp", 5)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise ParameterError(f"iterations = {iterations!r}: expected a positive integer")
    tolerance = positive(tolerance, "tolerance", "")
    return mjcf_document(mechanism, limits, timestep, integrator, solref, solimp, iterations, tolerance)


@dataclass
class MujocoPlantData:
    """Mutable data of a :class:`MujocoPlant`: the MjData and the torque state tau (n_q,) N m.

    Attributes
    ----------
    mjdata : mujoco.MjData
        MuJoCo's state (qpos, qvel in its tree order, :attr:`MujocoPlant.qpos_addresses`).
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    failure : str
        Why the last step could not be completed ("" while all is well).
    """

    mjdata: Any
    tau: np.ndarray
    failure: str = ""


@dataclass(frozen=True)
class MujocoPlant:
    """A planar closed chain simulated by MuJoCo, with the saturating torque states.

    Attributes
    ----------
    model : Mechanism
        The Mechanism (or FiveBar, given); the plant simulates, and keeps as ``model``, its
        :func:`~._engine_common.engine_mechanism` (massless links given ``link_mass`` kg).
    torque_limit : float or tuple
        N m, one for every joint or one per joint.
    link_mass : float
        kg given to massless links.
    timestep, integrator, solref, solimp, iterations, tolerance
        MuJoCo's, see :func:`mechanism_mjcf`.
    mj_model : mujoco.MjModel
        The compiled model (set at init).

    Raises
    ------
    MissingDependencyError
        MuJoCo is not installed (the message says how to install it).
    ParameterError
        A bad setting (see :func:`mechanism_mjcf`).
    """

    model: Mechanism  # (a FiveBar too: made a Mechanism at init)
    torque_limit: float | tuple = 150.0
    link_mass: float = DEFAULT_LINK_MASS
    timestep: float = 1e-4
    integrator: str = "RK4"
    solref: tuple | None = None
    solimp: tuple = RIGID_SOLIMP
    iterations: int = 100
    tolerance: float = 1e-12
    reports_closure = True
    mj_model: Any = field(init=False, repr=False, compare=False, default=None)
    _ids: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        mujoco = import_engine("mujoco")
        mechanism = engine_mechanism(self.model, self.link_mass)
        object.__setattr__(self, "model", mechanism)
        object.__setattr__(self, "torque_limit", _limit(self.torque_limit, mechanism.joint_count))
        m = mujoco.MjModel.from_xml_string(self.mjcf())
        object.__setattr__(self, "mj_model", m)
        self._ids.update(model_ids(mujoco, m, mechanism))

    def mjcf(self) -> str:
        """The MJCF this plant simulates.

        Returns
        -------
        str
            :func:`mechanism_mjcf` of the plant's model and settings.
        """
        return mechanism_mjcf(
            self.model,
            link_mass=self.link_mass,
            torque_limit=self.torque_limit,
            timestep=self.timestep,
            integrator=self.integrator,
            solref=self.solref,
            solimp=self.solimp,
            iterations=self.iterations,
            tolerance=self.tolerance,
        )

    @property
    def qpos_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos indices of (q (n_q,), pose): MuJoCo's tree order mapped to the model's."""
        return self._ids["qpos"].copy(), self._ids["pose_qpos"].copy()

    @property
    def dof_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """qvel / qacc indices of (q_dot (n_q,), pose_dot)."""
        return self._ids["dof"].copy(), self._ids["pose_dof"].copy()

    # ------------------------------------------------------------ Plant protocol
    def reset(self, q, pose, tau) -> MujocoPlantData:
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
        MujocoPlantData

        Raises
        ------
        ParameterError
            (q, pose) does not close the chain (residual over 1e-6 of the largest reach).
        ShapeError
            An argument of the wrong size.
        """
        mujoco = import_engine("mujoco")
        q, pose, tau = start_state(self.model, q, pose, tau)
        data = rest_data(mujoco, self.mj_model, self._ids, q, pose, tau)
        return MujocoPlantData(data, tau)

    def step(self, data: MujocoPlantData, u, period: float) -> None:
        """Advance by one control period of held torque rate ``u`` (n_q,) N m/s: MuJoCo step
        i (of n, h = period / n) applies the torque state at its midpoint; afterwards
        data.tau = tau(period).

        Parameters
        ----------
        data : MujocoPlantData
            Advanced in place (``data.failure`` set where MuJoCo's state turns non-finite).
        u : array_like, shape (n_q,)
            Torque rate, N m/s.
        period : float
            s.
        """
        if data.failure:
            return
        u = as_vector(u, self.model.joint_count, "u")
        mujoco_period(
            self.mj_model,
            data,
            u,
            period,
            self.timestep,
            self._ids["actuators"],
            self.torque_limit,
            hint=" (an arm passed a stretched or folded pose?)",
        )

    def _forward(self, data: MujocoPlantData) -> None:
        if data.failure:
            raise FloatingPointError(data.failure)
        mujoco = import_engine("mujoco")
        data.mjdata.ctrl[self._ids["actuators"]] = data.tau
        mujoco.mj_forward(self.mj_model, data.mjdata)

    def observe(self, data: MujocoPlantData) -> Observation:
        """Joints, the object's pose and rate, the grasp wrenches (arm on object, world) and
        the closure residual, consistent with the state and the torque state.

        Parameters
        ----------
        data : MujocoPlantData

        Returns
        -------
        Observation
            Its wrenches: n_c values, (fx, fy) N per pin, (fx, fy, m) N, N m per rigid grasp.

        Raises
        ------
        FloatingPointError
            The last step failed (``data.failure``).
        """
        self._forward(data)
        return readout(import_engine("mujoco"), self.mj_model, data.mjdata, data.tau, self.model, self._ids)

    def accelerations(self, data: MujocoPlantData) -> tuple[np.ndarray, np.ndarray]:
        """(q_ddot (n_q,), pose_ddot) MuJoCo computes at the data's state and torque state.

        Parameters
        ----------
        data : MujocoPlantData

        Returns
        -------
        q_ddot : ndarray, shape (n_q,)
            rad/s^2.
        pose_ddot : ndarray, shape (pose_size,)
            m/s^2 [, rad/s^2].

        Raises
        ------
        FloatingPointError
            The last step failed (``data.failure``).
        """
        self._forward(data)
        qacc = data.mjdata.qacc
        return qacc[self._ids["dof"]].copy(), qacc[self._ids["pose_dof"]].copy()
