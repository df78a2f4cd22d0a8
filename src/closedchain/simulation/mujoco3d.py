"""A 3-D closed chain (:class:`~closedchain.model.mechanism3d.Mechanism3D`) simulated by
MuJoCo: an independent plant with the interface of
:class:`~.plant3d.ReducedPlant3D` (``reset``, ``step``, ``observe``), so it drops into
:func:`~.plant3d.simulate_3d`. MuJoCo is an optional extra, imported lazily (a
MissingDependencyError saying how to install it).

Model (:mod:`._mjcf3d`, built with ``mujoco.MjSpec``; :meth:`MujocoPlant3D.mjcf` gives
the MJCF): each arm's URDF read by MuJoCo's importer (meshes stripped, locked joints
folded into their bodies, no damping, joint limits or armature; every inertial as the
URDF writes it), its ``base_link`` subtree placed at the arm's base pose, names prefixed
``{arm}.`` (joints = :attr:`Mechanism3D.joint_names`), a site ``{arm}.tip`` at the tip
frame; the object a free body ``object`` (its frame the object frame, the RigidBody's
mass, com and inertia), sites ``object@{arm}`` at the grasp frames; per grasp an
equality ``grasp.{arm}`` from site ``object@{arm}`` to ``{arm}.tip``: ``weld`` (rigid)
or ``connect`` (point); a motor per joint; contacts off; the mechanism's gravity.

Solver settings: those of the planar plant (:mod:`.mujoco_plant`, where they are
measured): ``timestep = 1e-4`` s, RK4, Newton (100 iterations, tolerance 1e-12, dense),
equality ``solref = (5 timestep, 1)`` and ``solimp`` :data:`~.mujoco_plant.RIGID_SOLIMP`
(impedance d = 0.9999, MuJoCo's largest). MuJoCo's equalities are soft (MuJoCo
documentation, Computation: Soft constraints): with A = J M^-1 J^T and the regularizer
R = (1 - d) / d diagApprox, a state with no residual yet gets ``(A + R)^-1 A`` of the
rigid force (99 % on two UR5s: the weld's rotation rows' R, 2e-2, against A's smallest
eigenvalue, 0.08). The reference acceleration ``aref`` (a spring-damper on the residual
r and its rate) carries the rows' velocity-product term: at a moving state with r = J v
= 0 it is non-zero, at rest zero (measured), so at a fresh state the regularization is
the only error. The residual's spring makes it up within a few time constants (5e-4 s),
after which the residual is ~1e-8 m and the plant agrees with the rigid model to ~1e-5
of the wrenches (tests/test_mujoco3d.py, benchmarks/bench_mujoco3d.py). So the first
sample after :meth:`MujocoPlant3D.reset` reads the wrenches up to ~1 % off; the later
ones do not.

Torque within a control period: as the planar MuJoCo plant,
:func:`~._engine_common.midpoint_torques` (the torque state at the midpoint of each of
ceil(period / timestep) equal steps; its exact impulse) and afterwards the torque STATE
``saturated_torque(tau, u, period, limit)`` (:func:`~.plant.saturated_torque`), exactly
as ReducedPlant3D.

Readout (:meth:`MujocoPlant3D.observe`): ``mj_forward`` at the torque state; the object's
centre of mass, rotation and twist from its free body (``mj_objectVelocity``); per grasp
the generalized force its constraint rows put on the object's free joint,
``Q = J^T efc_force`` on the object's dofs: the force of the ARM ON THE OBJECT (world,
the free joint's translation) and ``R^T`` its moment about the body origin (the free
joint's rotation dofs are in body axes), moved to the grasp point: ``m_p = R Q_rot -
(p - o) x f``; reported as the model's :class:`~closedchain.model.dynamics3d.
ChainMotion3D` wrenches (force [, moment], world axes at the grasp point). This needs no
knowledge of how MuJoCo parametrises the weld's rotation rows. closure_error: the model's
grasp mismatches (:mod:`closedchain.model.closure3d`) of MuJoCo's own tip and object
frames, largest absolute entry.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, positive, positive_integer
from ..errors import ParameterError
from ..model.closure3d import closure_errors_3d, closure_rate_errors_3d, object_state_3d
from ..model.mechanism3d import Mechanism3D
from ._engine_common import RESET_TOLERANCE, import_engine, mujoco_period
from ._engine_common import torque_limit as _limit
from ._mjcf3d import build_spec
from ._mujoco3d_parts import addresses, closure_error, grasp_wrenches, solimp_of, solref_of
from .mujoco_plant import INTEGRATORS, RIGID_SOLIMP
from .plant3d import Observation3D

__all__ = ["MujocoPlant3D", "MujocoPlantData3D"]


@dataclass
class MujocoPlantData3D:
    """Mutable data of a :class:`MujocoPlant3D`.

    Attributes
    ----------
    mjdata : mujoco.MjData
        MuJoCo's state.
    tau : ndarray, shape (n_q,)
        The torque state, N m.
    failure : str
        Why the last step could not be completed ("" while all is well).
    """

    mjdata: Any
    tau: np.ndarray
    failure: str = ""


@dataclass(frozen=True)
class MujocoPlant3D:
    """A 3-D closed chain simulated by MuJoCo (module docstring), with the saturating torque
    states of :class:`~.plant3d.ReducedPlant3D`.

    Parameters
    ----------
    model : Mechanism3D
        The chain.
    torque_limit : float or array_like, shape (n_q,)
        N m, one for all joints or one per joint (keyword-only, as all below).
    timestep : float
        s (steps per control period: ceil(period / timestep)).
    integrator : str
        One of :data:`~.mujoco_plant.INTEGRATORS`.
    solref : tuple of float, optional
        (timeconst s, dampratio) of the grasp equalities, default (5 timestep, 1).
    solimp : tuple of float
        (dmin, dmax, width m, midpoint, power).
    iterations : int
        The Newton solver's iterations.
    tolerance : float
        The Newton solver's tolerance.

    Raises
    ------
    ParameterError
        Not a Mechanism3D, a bad option (names it and its range), or MuJoCo refused the model.
    MissingDependencyError
        MuJoCo is not installed.
    """

    model: Mechanism3D
    _: KW_ONLY
    torque_limit: object = 1e9
    timestep: float = 1e-4
    integrator: str = "RK4"
    solref: tuple | None = None
    solimp: tuple = RIGID_SOLIMP
    iterations: int = 100
    tolerance: float = 1e-12
    mj_model: Any = field(init=False, repr=False, compare=False, default=None)
    _ids: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.model, Mechanism3D):
            raise ParameterError(f"model = {type(self.model).__name__}: expected a Mechanism3D")
        set_ = object.__setattr__
        n = self.model.joint_count
        set_(self, "torque_limit", _limit(self.torque_limit, n))
        set_(self, "timestep", positive(self.timestep, "timestep", "s"))
        if self.integrator not in INTEGRATORS:
            raise ParameterError(
                f"integrator = {self.integrator!r}: expected one of {', '.join(INTEGRATORS)}"
            )
        set_(self, "solref", solref_of(self.solref, self.timestep))
        set_(self, "solimp", solimp_of(self.solimp))
        set_(self, "iterations", positive_integer(self.iterations, "iterations"))
        set_(self, "tolerance", positive(self.tolerance, "tolerance", "1"))
        mujoco = import_engine("mujoco")
        try:
            m = self._spec(mujoco).compile()
        except ValueError as error:
            first = str(error).strip().splitlines()[0] if str(error).strip() else "?"
            raise ParameterError(f"MuJoCo refused the chain's model: {first}") from None
        set_(self, "mj_model", m)
        self._ids.update(addresses(mujoco, m, self.model))

    def _spec(self, mujoco):
        limits = np.broadcast_to(np.asarray(self.torque_limit, float), (self.model.joint_count,))
        return build_spec(
            mujoco,
            self.model,
            timestep=self.timestep,
            integrator=self.integrator,
            solref=self.solref,
            solimp=self.solimp,
            iterations=self.iterations,
            tolerance=self.tolerance,
            torque_limit=limits,
        )

    def mjcf(self) -> str:
        """The MJCF of the model this plant simulates (MuJoCo's ``MjSpec.to_xml``), for reading:
        MuJoCo writes 6 significant digits, so the plant compiles its spec, not this text
        (reloaded, masses differ by up to 5e-6 kg).

        Returns
        -------
        str
            The XML.
        """
        spec = self._spec(import_engine("mujoco"))
        spec.compile()
        return spec.to_xml()

    @property
    def qpos_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos indices of (q (n_q,), the object's free joint (7,): position, quaternion (w, x, y,
        z)).
        """
        return self._ids["qpos"].copy(), self._ids["object_qpos"].copy()

    @property
    def dof_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """qvel / qacc indices of (q_dot (n_q,), the free joint (6,): origin velocity, world;
        angular velocity, body axes).
        """
        return self._ids["dof"].copy(), self._ids["object_dof"].copy()

    # ------------------------------------------------------------ plant interface
    def reset(self, q, tau, *, q_dot=None) -> MujocoPlantData3D:
        """Data at rest (or with closure-consistent rates): the object's pose and twist from the
        model's chart (:func:`~closedchain.model.closure3d.object_state_3d`).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            Joints, rad.
        tau : array_like, shape (n_q,)
            Torques, N m.
        q_dot : array_like, shape (n_q,), optional
            Rates, rad/s (default zero).

        Returns
        -------
        MujocoPlantData3D
            After ``mj_forward``.

        Raises
        ------
        ParameterError
            q does not close the chain (a grasp mismatch over 1e-6 m or sin of an angle) or
            q_dot does not keep it (1e-6 m/s, rad/s).
        ShapeError
            An argument of the wrong size.
        """
        mujoco = import_engine("mujoco")
        n = self.model.joint_count
        q, tau = as_vector(q, n, "q"), as_vector(tau, n, "tau").copy()
        q_dot = np.zeros(n) if q_dot is None else as_vector(q_dot, n, "q_dot")
        for name, errors, unit in (
            ("q", closure_errors_3d(self.model, q), "m"),
            ("q_dot", closure_rate_errors_3d(self.model, q, q_dot), "m/s"),
        ):
            worst = float(np.abs(errors).max())
            if not worst <= RESET_TOLERANCE:
                raise ParameterError(
                    f"reset: {name} does not close the chain (largest grasp mismatch {worst:.3g} "
                    f"{unit}); expected a closed configuration, e.g. from "
                    "closedchain.model.assembly3d.assemble_3d"
                )
        state = object_state_3d(self.model, q, q_dot)
        rotation = np.asarray(state.rotation)
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, rotation.ravel())
        omega = np.asarray(state.angular_velocity)
        origin_velocity = state.velocity - np.cross(omega, state.com - state.position)
        data = mujoco.MjData(self.mj_model)
        ids = self._ids
        data.qpos[ids["qpos"]] = q
        data.qpos[ids["object_qpos"]] = np.concatenate([state.position, quaternion])
        data.qvel[ids["dof"]] = q_dot
        data.qvel[ids["object_dof"]] = np.concatenate([origin_velocity, rotation.T @ omega])
        data.ctrl[ids["actuators"]] = tau
        mujoco.mj_forward(self.mj_model, data)
        return MujocoPlantData3D(data, tau)

    def step(self, data: MujocoPlantData3D, u, period: float) -> None:
        """Advance by one control period of held torque rate: MuJoCo step i (of n,
        h = period / n) applies the torque state at its midpoint; afterwards
        data.tau = saturated_torque(tau, u, period, limit). An unstable step sets data.failure.

        Parameters
        ----------
        data : MujocoPlantData3D
            Advanced in place.
        u : array_like, shape (n_q,)
            N m/s.
        period : float
            s.
        """
        if data.failure:
            return
        u = as_vector(u, self.model.joint_count, "u")
        mujoco_period(
            self.mj_model, data, u, period, self.timestep, self._ids["actuators"], self.torque_limit
        )

    def _forward(self, data: MujocoPlantData3D):
        if data.failure:
            raise FloatingPointError(data.failure)
        mujoco = import_engine("mujoco")
        data.mjdata.ctrl[self._ids["actuators"]] = data.tau
        mujoco.mj_forward(self.mj_model, data.mjdata)
        return mujoco

    def observe(self, data: MujocoPlantData3D) -> Observation3D:
        """What the plant reports, consistent with the state and the torque state.

        Parameters
        ----------
        data : MujocoPlantData3D
            The plant's data.

        Returns
        -------
        Observation3D
            Joints, the object's centre of mass, rotation and twist (world), the grasp wrenches
            (arm on object, world axes at the grasp point, n_c) and the closure error.

        Raises
        ------
        FloatingPointError
            The last step failed (data.failure).
        """
        mujoco = self._forward(data)
        m, d, ids = self.mj_model, data.mjdata, self._ids
        body = ids["object_body"]
        twist = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, twist, 0)
        return Observation3D(
            d.qpos[ids["qpos"]].copy(),
            d.qvel[ids["dof"]].copy(),
            data.tau.copy(),
            d.xipos[body].copy(),
            d.xmat[body].reshape(3, 3).copy(),
            twist[3:].copy(),
            twist[:3].copy(),
            np.concatenate(grasp_wrenches(self.model, m, ids, d)),
            closure_error(ids, d),
        )

    def accelerations(self, data: MujocoPlantData3D) -> tuple[np.ndarray, np.ndarray]:
        """The accelerations MuJoCo computes at the data's state and torque state, as
        ChainMotion3D (``mj_objectAcceleration``).

        Parameters
        ----------
        data : MujocoPlantData3D
            The plant's data.

        Returns
        -------
        q_ddot : ndarray, shape (n_q,)
            rad/s^2.
        object_acceleration : ndarray, shape (6,)
            The centre of mass's classical acceleration (m/s^2) and the angular acceleration
            (rad/s^2), world.

        Raises
        ------
        FloatingPointError
            The last step failed (data.failure).
        """
        mujoco = self._forward(data)
        m, d = self.mj_model, data.mjdata
        mujoco.mj_rnePostConstraint(m, d)
        acceleration = np.zeros(6)
        mujoco.mj_objectAcceleration(
            m, d, mujoco.mjtObj.mjOBJ_BODY, self._ids["object_body"], acceleration, 0
        )
        linear = acceleration[3:] + np.asarray(self.model.gravity)  # proper -> classical
        return d.qacc[self._ids["dof"]].copy(), np.concatenate([linear, acceleration[:3]])
