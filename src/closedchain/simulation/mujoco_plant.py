"""The five-bar as a MuJoCo model: an independent plant with links of small mass.

:func:`fivebar_mjcf` writes the MJCF of any :class:`~closedchain.model.FiveBar`;
:class:`MujocoPlant` drives it through the :class:`~.plant.Plant` protocol, so
:func:`~.simulate.simulate` runs the paper's controller on MuJoCo exactly as on
the reduced model. MuJoCo is an optional extra, imported lazily: this module
imports without it, and constructing a :class:`MujocoPlant` without it raises
an ImportError saying how to install it.

The model (plane x-y, gravity (0, -g, 0), every joint a hinge about z)::

    world ── left_link1 (hinge theta1 at (0, 0, 0))
               └─ left_link2 (hinge theta2 at the left elbow)
                    └─ object (hinge "object" at the left tip; point mass m)
          ── right_link1 (hinge theta3 at (l0, 0, 0))
               └─ right_link2 (hinge theta4 at the right elbow; site right_tip)
    equality connect: object origin == right tip (the loop closure)

The joints (theta1, theta2, theta3, theta4, phi) hold the paper's angles (theta1,
theta3 absolute from +x, theta2, theta4 relative elbow angles), and phi the
object's rotation relative to left link 2, which nothing drives (the object is
a point mass with a tiny inertia, pivoting freely); in qpos/qvel MuJoCo
orders them by the tree, (theta1, theta2, phi, theta3, theta4):
:meth:`MujocoPlant.joint_addresses` gives the addresses. Each link carries
``link_mass`` at its centre with the inertia of a thin rod, m l^2/12 about z
(1e-2 of that about the rod's axis, for a valid inertia); the object carries
``object_mass`` at the tip with inertia 1e-8 ``object_mass`` kg m^2 (radius of
gyration 0.1 mm). No damping, no joint limits, no contacts (contype =
conaffinity = 0, contacts disabled). Four motors (gear 1, ctrlrange +/- the
torque limit) act on the arm joints. The bodies are written at a closed
reference pose (the joint ``ref``), so qpos0 satisfies the closure and the
compiler's anchor of the connect constraint on the right link is the right tip.

Solver settings, and why. Measured with the paper's controller on the line
(1 s) and the circle (2 s), control period 1 ms, links of 1 g, against
:class:`~.plant.ReducedPlant` (RK4, 4 substeps); "dp" is the largest object
position difference after 0.5 s, "dF" the largest interaction-force difference
after 0.1 s, "closure" the largest distance between right tip and object:

* ``timestep = 1e-4`` s, ``integrator = "RK4"``: ten MuJoCo steps per control
  period. dp = 8.1e-6 m (line), 3.2e-6 m (circle); dF = 0.098 N, 0.0096 N.
  Both are the links' mass, not the integration: they scale linearly with
  ``link_mass`` (8.1e-7 m, 0.0097 N on the line at 1e-4 kg; 8.1e-5 m, 0.97 N
  at 1e-2 kg) and do not change at timestep 5e-5 s. ``implicitfast`` (half the
  cost) leaves dp = 1.4e-5 m on the circle, so RK4.
* Connect ``solref = (2 timestep, 1)``: the stiffest reference MuJoCo accepts
  (it raises timeconst to 2 timestep otherwise), critically damped: drift is
  pulled back with a 0.2 ms time constant.
* Connect ``solimp = (0.9999, 0.9999, 0.001, 0.5, 2)``: impedance d = 0.9999,
  MuJoCo's maximum, at every violation. At an instant the solver then delivers
  all but 3e-5..5e-5 of the rigid constraint force (measured against the
  rigid KKT solution of the same model), and the closure error stays below
  5.1e-7 m on both paths (1.3e-7 m at timestep 5e-5 s; it grows as 1/link_mass,
  since the regularization scales with the light right arm's inverse inertia:
  5e-6 m at 1e-4 kg). MuJoCo's defaults, solimp (0.9, 0.95, ...) and solref
  (0.02, 1), lose 2.5 % of the static force, and in the loop the closure opens
  by 1.5 m on the line: useless for force control.
* ``solver = "Newton"``, ``iterations = 100``, ``tolerance = 1e-12``: with only
  the three equality rows the constraint problem is quadratic and Newton
  solves it in one iteration; the tight tolerance costs nothing.

Cost: one control period (ten RK4 steps) takes ~0.15 ms, one readout ~0.03 ms
(Xeon core); the controller costs more than either.

Torque within a control period: the torque state is the controller's dynamic
extension, tau(s) = :func:`~.plant.saturated_torque` (tau_k, u, s, limit) for
s in [0, period]. Before each MuJoCo step the motors get tau at the MIDPOINT
of that step (held over the RK4 stages): for the linear ramp this applies the
exact impulse of the step, so the torque enters with second-order accuracy
(with the torque at each step's start, the half-step lag leaves dp = 1.3e-6 m
on the line that no longer shrinks with the link mass). The period is split into
ceil(period / timestep) equal steps: if the period is not a multiple of the
timestep, the MuJoCo model's timestep is shortened to period / n.

Readout (:meth:`MujocoPlant.observe`): the motors are set to the torque state at
the sample and ``mj_forward`` + ``mj_rnePostConstraint`` make every derived
quantity consistent with the current state and that torque. F2 (right arm on
the object) is ``efc_force`` of the connect rows: the constraint is r =
anchor(object) - anchor(right tip), its Jacobian J_object - J_right, so the
force on the object (body1) is +efc_force, in world coordinates. F1 = m a + m g
e_y - F2 (Newton for the object), with a the object's acceleration from MuJoCo
(``mj_objectAcceleration``, which reports a - gravity, i.e. a + g e_y, at the
object's origin). Planar: x, y components.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import as_vector, positive
from ..errors import MissingDependencyError, ParameterError
from ..model import FiveBar
from .plant import Observation, saturated_torque

__all__ = ["MujocoPlant", "MujocoPlantData", "fivebar_mjcf", "INSTALL_MESSAGE"]

INSTALL_MESSAGE = "MuJoCo is not installed: pip install 'closedchain[mujoco]'"

INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
#: Near-rigid impedance: MuJoCo's largest d (0.9999) at every violation.
RIGID_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Object inertia per kg of object mass, kg m^2 / kg (radius of gyration 0.1 mm).
OBJECT_GYRATION2 = 1e-8
#: Inertia of a link about its own axis, relative to m l^2 / 12 (thin rod).
ROD_AXIAL = 1e-2


def _mujoco():
    """The mujoco module, or an ImportError (MissingDependencyError) saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise MissingDependencyError(INSTALL_MESSAGE) from None
    return mujoco


def reference_pose(model: FiveBar, samples: int = 96) -> np.ndarray:
    """A closed pose (theta1..theta4) (4,) rad far from singular: the MJCF's qpos0.

    Searches object positions on a polar grid of the left arm's angles (with the
    model's left elbow sign) for the one maximizing min(|sin theta2|, |sin theta4|).
    Raises :class:`ParameterError` when the two arms reach no common point.
    """
    (l1, l2), (l3, l4), l0 = model.left_links, model.right_links, model.base_separation
    t1 = np.linspace(-math.pi, math.pi, 2 * samples, endpoint=False)
    t2 = model.elbow_signs[0] * np.linspace(0.02, math.pi - 0.02, samples)
    t1, t2 = (a.ravel() for a in np.meshgrid(t1, t2))
    x = l1 * np.cos(t1) + l2 * np.cos(t1 + t2)
    y = l1 * np.sin(t1) + l2 * np.sin(t1 + t2)
    cos4 = ((x - l0) ** 2 + y**2 - l3**2 - l4**2) / (2.0 * l3 * l4)
    score = np.minimum(np.abs(np.sin(t2)), np.sqrt(np.clip(1.0 - cos4**2, 0.0, None)))
    score[np.abs(cos4) >= 1.0] = -1.0
    best = int(np.argmax(score))
    if not score[best] > 1e-3:
        raise ParameterError(
            f"the arms reach no common point (base_separation {l0:g} m, left links "
            f"{l1:g} + {l2:g} m, right links {l3:g} + {l4:g} m): the five-bar cannot close")
    theta_L = np.array([t1[best], t2[best]])
    return np.concatenate([theta_L, model.right_angles(theta_L)])


def _f(value: float) -> str:
    return repr(float(value))


def _quat_z(angle: float) -> str:
    return f"{_f(math.cos(angle / 2))} 0 0 {_f(math.sin(angle / 2))}"


def _link(name, joint, pos, angle, length, mass, inner="", rgba="0.3 0.5 0.8 1"):
    izz = mass * length**2 / 12.0
    return (
        f'<body name="{name}" pos="{pos}" quat="{_quat_z(angle)}">'
        f'<joint name="{joint}" ref="{_f(angle)}"/>'
        f'<inertial pos="{_f(length / 2)} 0 0" mass="{_f(mass)}" '
        f'diaginertia="{_f(ROD_AXIAL * izz)} {_f(izz)} {_f(izz)}"/>'
        f'<geom type="capsule" fromto="0 0 0 {_f(length)} 0 0" size="0.02" rgba="{rgba}"/>'
        f"{inner}</body>")


def fivebar_mjcf(model: FiveBar, *, link_mass: float = 1e-3, torque_limit: float = 150.0,
                 timestep: float = 1e-4, integrator: str = "RK4", solref=None,
                 solimp=RIGID_SOLIMP, iterations: int = 100, tolerance: float = 1e-12) -> str:
    """MJCF (a string, no assets) of the five-bar ``model`` with links of ``link_mass`` kg.

    torque_limit: ctrlrange +/- N m of the four motors.  timestep: s.
    integrator: one of RK4, implicitfast, implicit, Euler.  solref: (timeconst s,
    dampratio) of the closure (default (2 timestep, 1)).  solimp: its impedance
    (default near-rigid, :data:`RIGID_SOLIMP`).  iterations, tolerance: the
    Newton solver's. See the module docstring for the layout and the defaults.
    """
    link_mass = positive(link_mass, "link_mass", "kg")
    torque_limit = positive(torque_limit, "torque_limit", "N m")
    timestep = positive(timestep, "timestep", "s")
    if integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r}: expected one of {', '.join(INTEGRATORS)}")
    solref = (2.0 * timestep, 1.0) if solref is None else tuple(float(v) for v in solref)
    solimp = tuple(float(v) for v in solimp)
    if len(solref) != 2 or len(solimp) != 5:
        raise ParameterError(f"solref = {solref!r}, solimp = {solimp!r}: expected 2 and 5 numbers")
    theta = reference_pose(model)
    (l1, l2), (l3, l4) = model.left_links, model.right_links
    m_obj = model.object_mass
    i_obj = OBJECT_GYRATION2 * m_obj
    obj = (f'<body name="object" pos="{_f(l2)} 0 0"><joint name="object" ref="0"/>'
           f'<inertial pos="0 0 0" mass="{_f(m_obj)}" diaginertia="{_f(i_obj)} {_f(i_obj)} '
           f'{_f(i_obj)}"/><geom type="sphere" size="0.05" rgba="0.9 0.3 0.2 1"/>'
           f'<site name="object" size="0.01"/></body>')
    left = _link("left_link1", "theta1", "0 0 0", theta[0], l1, link_mass,
                 _link("left_link2", "theta2", f"{_f(l1)} 0 0", theta[1], l2, link_mass, obj))
    tip = f'<site name="right_tip" pos="{_f(l4)} 0 0" size="0.01"/>'
    right = _link("right_link1", "theta3", f"{_f(model.base_separation)} 0 0", theta[2], l3,
                  link_mass, _link("right_link2", "theta4", f"{_f(l3)} 0 0", theta[3], l4,
                                   link_mass, tip, "0.3 0.8 0.5 1"), "0.3 0.8 0.5 1")
    motors = "".join(
        f'<motor name="tau{i + 1}" joint="theta{i + 1}" gear="1" ctrllimited="true" '
        f'ctrlrange="{_f(-torque_limit)} {_f(torque_limit)}"/>' for i in range(4))
    return (
        '<mujoco model="closedchain_fivebar">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{_f(timestep)}" integrator="{integrator}" '
        f'gravity="0 {_f(-model.gravity)} 0" solver="Newton" iterations="{int(iterations)}" '
        f'tolerance="{_f(tolerance)}"><flag contact="disable"/></option>'
        '<default><joint type="hinge" axis="0 0 1" damping="0" armature="0" limited="false"/>'
        '<geom contype="0" conaffinity="0" group="1"/></default>'
        f"<worldbody>{left}{right}</worldbody>"
        '<equality><connect name="closure" body1="object" body2="right_link2" anchor="0 0 0" '
        f'solref="{_f(solref[0])} {_f(solref[1])}" '
        f'solimp="{" ".join(_f(v) for v in solimp)}"/></equality>'
        f"<actuator>{motors}</actuator>"
        "</mujoco>")


@dataclass
class MujocoPlantData:
    """Mutable data of a :class:`MujocoPlant`: the MjData and the torque state tau (4,) N m.

    failure: why the last step could not be completed ("" while all is well).
    """

    mjdata: Any
    tau: np.ndarray
    failure: str = ""


@dataclass(frozen=True)
class MujocoPlant:
    """The five-bar simulated by MuJoCo, with the saturating torque states of the dynamic extension.

    model: the mechanism (the object's mass may differ from the controller's).
    torque_limit: N m, every joint.  link_mass: kg per link (the paper's links are
    massless; 1e-3 kg against a 10 kg object perturbs the dynamics by ~1e-4).
    timestep, integrator, solref, solimp, iterations, tolerance: MuJoCo's, see
    :func:`fivebar_mjcf` and the module docstring.
    """

    model: FiveBar
    torque_limit: float = 150.0
    link_mass: float = 1e-3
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
        mujoco = _mujoco()
        limit = self.torque_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ParameterError(f"torque_limit = {limit!r}: expected a positive number (N m)")
        object.__setattr__(self, "torque_limit", float(limit))
        for name in ("solref", "solimp"):
            value = getattr(self, name)
            if value is not None:
                try:
                    object.__setattr__(self, name, tuple(float(v) for v in value))
                except (TypeError, ValueError):
                    raise ParameterError(f"{name} = {value!r}: expected numbers") from None
        iterations = self.iterations
        if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
            raise ParameterError(f"iterations = {iterations!r}: expected a positive integer")
        mj_model = mujoco.MjModel.from_xml_string(self.mjcf())
        object.__setattr__(self, "mj_model", mj_model)
        obj = mujoco.mjtObj
        self._ids.update(
            object_body=mujoco.mj_name2id(mj_model, obj.mjOBJ_BODY, "object"),
            object_site=mujoco.mj_name2id(mj_model, obj.mjOBJ_SITE, "object"),
            tip_site=mujoco.mj_name2id(mj_model, obj.mjOBJ_SITE, "right_tip"),
            closure=mujoco.mj_name2id(mj_model, obj.mjOBJ_EQUALITY, "closure"),
        )
        joints = [mujoco.mj_name2id(mj_model, obj.mjOBJ_JOINT, name)
                  for name in ("theta1", "theta2", "theta3", "theta4", "object")]
        # qpos/qvel addresses of (theta1..theta4, phi): the tree puts phi after theta2.
        self._ids["qpos"] = np.array([mj_model.jnt_qposadr[j] for j in joints])
        self._ids["dof"] = np.array([mj_model.jnt_dofadr[j] for j in joints])

    def joint_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel indices (5,) each of (theta1, theta2, theta3, theta4, phi)."""
        return self._ids["qpos"].copy(), self._ids["dof"].copy()

    def mjcf(self) -> str:
        """The MJCF this plant simulates."""
        return fivebar_mjcf(self.model, link_mass=self.link_mass, torque_limit=self.torque_limit,
                            timestep=self.timestep, integrator=self.integrator,
                            solref=self.solref, solimp=self.solimp, iterations=self.iterations,
                            tolerance=self.tolerance)

    # ------------------------------------------------------------ Plant protocol
    def reset(self, theta_L, tau) -> MujocoPlantData:
        """Data at rest with left-arm angles ``theta_L`` (2,) rad, torques ``tau`` (4,) N m.

        qpos = (theta_L, the right angles closing the chain, phi = 0), qvel = 0.
        """
        mujoco = _mujoco()
        theta_L = as_vector(theta_L, 2, "theta_L")
        tau = as_vector(tau, 4, "tau").copy()
        data = mujoco.MjData(self.mj_model)
        data.qpos[self._ids["qpos"]] = np.concatenate(
            [theta_L, self.model.right_angles(theta_L), [0.0]])
        data.qvel[:] = 0.0
        data.ctrl[:] = tau
        mujoco.mj_forward(self.mj_model, data)
        return MujocoPlantData(data, tau)

    def substeps(self, period: float) -> int:
        """MuJoCo steps per control period: ceil(period / timestep) (each period / n s)."""
        return max(1, math.ceil(period / self.timestep - 1e-9))

    def step(self, data: MujocoPlantData, u, period: float) -> None:
        """Advance by one control period of held torque rate ``u`` (4,) N m/s.

        MuJoCo step i (of n, h = period / n) applies tau((i + 1/2) h), the torque
        state at its midpoint; afterwards data.tau = tau(period).
        """
        if data.failure:
            return
        mujoco = _mujoco()
        u = as_vector(u, 4, "u")
        m, d = self.mj_model, data.mjdata
        n = self.substeps(period)
        h = period / n
        if m.opt.timestep != h:
            m.opt.timestep = h
        warnings = mujoco.mjtWarning
        bad = (warnings.mjWARN_BADQACC, warnings.mjWARN_BADQVEL, warnings.mjWARN_BADQPOS)
        before = [d.warning[w].number for w in bad]
        midpoints = ((np.arange(n) + 0.5) * h)[:, None]
        for torque in saturated_torque(data.tau, u, midpoints, self.torque_limit):
            d.ctrl[:] = torque
            mujoco.mj_step(m, d)
        if [d.warning[w].number for w in bad] != before or not (
                np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            data.failure = ("MuJoCo's state became non-finite or unstable during the last "
                            "control period (an arm passed a stretched or folded pose?)")
        data.tau = saturated_torque(data.tau, u, period, self.torque_limit)

    def observe(self, data: MujocoPlantData) -> Observation:
        """Joint angles/rates from qpos/qvel, object motion, F2 from the closure's constraint force,
        F1 = m a + m g e_y - F2, and the closure error |right tip - object| (m)."""
        if data.failure:
            raise FloatingPointError(data.failure)
        mujoco = _mujoco()
        m, d, ids = self.mj_model, data.mjdata, self._ids
        d.ctrl[:] = data.tau
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        motion = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, ids["object_body"], motion, 0)
        velocity = motion[3:5].copy()
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, ids["object_body"], motion, 0)
        specific = motion[3:5]          # a - gravity = a + g e_y (what an accelerometer reads)
        force_right = self.closure_force(data)
        mass = float(m.body_mass[ids["object_body"]])
        tip, obj = d.site_xpos[ids["tip_site"]], d.site_xpos[ids["object_site"]]
        return Observation(
            theta=d.qpos[ids["qpos"][0:4]],
            theta_dot=d.qvel[ids["dof"][0:4]],
            torque=data.tau.copy(),
            position=d.xpos[ids["object_body"], 0:2].copy(),
            velocity=velocity,
            force_left=mass * specific - force_right,
            force_right=force_right,
            closure_error=float(np.linalg.norm(tip - obj)),
        )

    def closure_force(self, data: MujocoPlantData) -> np.ndarray:
        """F2 (2,) N, the right arm's force on the object: efc_force of the closure's rows.

        Reads the current constraint solution (call after mj_forward).
        """
        mujoco = _mujoco()
        d = data.mjdata
        rows = np.flatnonzero((d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
                              & (d.efc_id == self._ids["closure"]))
        if rows.size != 3:
            raise RuntimeError(f"expected 3 constraint rows for the closure, found {rows.size}")
        return d.efc_force[rows[0:2]].copy()
