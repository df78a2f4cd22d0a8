"""One control period of the 3-D closed loop as a CasADi function, from the code
:func:`~.plant3d.simulate_3d` runs.

    step3d(x, reference, p) -> (x_next, u, cond_phi, observed)

* ``x = [q, q_dot, tau]`` (3 n): the :class:`~.plant3d.ReducedPlant3D`'s state and torque
  state, which is also what the controller measures;
* ``reference``: the law's reference input (:func:`closedchain.control.compiled.reference_size`,
  ``ChannelReference.vector()`` of the 3-D controller);
* ``p = [control period (s), torque limit (n) N m]`` (runtime: one compilation serves
  every period and torque limit);
* ``observed`` (:class:`StepLayout3D` names its slices): what
  :meth:`~.plant3d.ReducedPlant3D.observe` reports, from the plant's own
  :meth:`~.plant3d.ReducedPlant3D.outputs_function`, the internal coordinates
  ``t = E(R) w`` (:func:`~closedchain.model.internal3d.internal_matrix_3d`) and the
  controller's chart of the rotation (:meth:`~closedchain.control.outputs3d.
  ExtendedSystem3D.pose_outputs`, what ``simulate_3d`` records from the controller's z);
* u and cond_phi from :func:`closedchain.control.compiled.law_function` (the controller's
  own :class:`~closedchain.control.feedback.LinearizingFeedback` graphs) at x; the period by
  the plant's :meth:`~.plant3d.ReducedPlant3D.period_graph` (its RK4 of its
  ``derivative`` with the saturating torque, u held).

The step is an MX function that *calls* three SX functions (law, derivative, observe),
each rewritten once (:func:`~closedchain.control.compiled.optimize`): the generated C
holds the plant's right-hand side once, called 4 x substeps times, instead of as many
inlined copies (for two Pandas and 4 substeps that is 16 copies of the constrained
dynamics: a C file several times larger and a compile that grows faster than its size).

:func:`step_library_3d` compiles it with its runtime-length rollout (a
:class:`~closedchain.control.compiled.Scan`) behind the model cache
(:func:`~closedchain.control.compiled.model_library`, keyed by :func:`step_key_3d`: the
URDF files' bytes, the plant's and controller's data, closedchain's source), so a second
process loads the compiled library without deriving the law.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..control.compiled import (
    Library,
    Scan,
    law_function,
    law_key,
    model_key,
    model_library,
    optimize,
    reference_size,
)
from ..errors import ParameterError
from ..model.internal3d import internal_matrix_3d
from .plant3d import ReducedPlant3D

__all__ = ["StepLayout3D", "step_function_3d", "step_key_3d", "step_library_3d"]


@dataclass(frozen=True)
class StepLayout3D:
    """Named slices of the 3-D step's vectors (module docstring): joints n, constraints
    n_c; observed = [com (3), rotation (9, column-major), velocity (3), angular velocity
    (3), wrenches (n_c), internal (n_c - 6), closure error (1), chart (3)].

    Attributes
    ----------
    joints : int
        n (= n_q): x = [q, q_dot, tau] has 3 n entries.
    constraints : int
        n_c, the grasps' constraint count.
    """

    joints: int
    constraints: int

    @classmethod
    def of(cls, plant: ReducedPlant3D) -> "StepLayout3D":
        """The layout of a plant's step.

        Parameters
        ----------
        plant : ReducedPlant3D

        Returns
        -------
        StepLayout3D
            Its model's joint and constraint counts.
        """
        return cls(plant.model.joint_count, plant.model.constraint_count)

    @property
    def state(self) -> int:
        return 3 * self.joints

    @property
    def q(self) -> slice:
        return slice(0, self.joints)

    @property
    def q_dot(self) -> slice:
        return slice(self.joints, 2 * self.joints)

    @property
    def tau(self) -> slice:
        return slice(2 * self.joints, 3 * self.joints)

    @property
    def parameters(self) -> int:
        """p = [control period (s), torque limit (n) N m]."""
        return 1 + self.joints

    def parameters_of(self, period: float, torque_limit, samples: int) -> np.ndarray:
        """p (samples, parameters) of a control ``period`` (s) and ``torque_limit`` (N m,
        one or one per joint).

        Parameters
        ----------
        period : float
            The control period, s.
        torque_limit : float or array_like, shape (n_q,)
            N m.
        samples : int
            Rows (one per sample).

        Returns
        -------
        ndarray, shape (samples, 1 + n_q)
            Each row ``[period, torque limit per joint]``.
        """
        p = np.empty((samples, self.parameters))
        p[:, 0] = period
        p[:, 1:] = np.broadcast_to(np.asarray(torque_limit, dtype=float), (self.joints,))
        return p

    def _block(self, index: int) -> slice:
        sizes = (3, 9, 3, 3, self.constraints, self.constraints - 6, 1, 3)
        start = sum(sizes[:index])
        return slice(start, start + sizes[index])

    com = property(lambda self: self._block(0), doc="centre of mass (3,) m")
    rotation = property(lambda self: self._block(1), doc="rotation (9,), column-major")
    velocity = property(lambda self: self._block(2), doc="centre of mass velocity (3,) m/s")
    angular_velocity = property(lambda self: self._block(3), doc="(3,) rad/s, world")
    wrenches = property(lambda self: self._block(4), doc="grasp wrenches (n_c,) N, N m")
    internal = property(lambda self: self._block(5), doc="t = E(R) w (n_c - 6,)")
    closure_error = property(lambda self: self._block(6), doc="largest grasp mismatch (1,)")
    chart = property(lambda self: self._block(7), doc="the controller's Gibbs chart (3,)")

    @property
    def observed(self) -> int:
        return self._block(7).stop


def _observe_function(plant: ReducedPlant3D, controller) -> ca.Function:
    """``observe(x (3 n)) -> observed`` (:class:`StepLayout3D`), SX, CSE."""
    layout = StepLayout3D.of(plant)
    x = ca.SX.sym("x", layout.state)
    q = x[layout.q]
    com, rotation, velocity, omega, wrenches, closure = plant.outputs_function()(
        q, x[layout.q_dot], x[layout.tau]
    )
    internal = internal_matrix_3d(plant.model, rotation) @ wrenches
    _, chart = controller.system.pose_outputs(q)
    return ca.Function(
        "observe",
        [x],
        [ca.vertcat(com, ca.vec(rotation), velocity, omega, wrenches, internal, closure, chart)],
        {"cse": True},
    )


def step_function_3d(plant: ReducedPlant3D, controller, *, simplify: bool = True, parts: bool = False):
    """``step3d(x, reference, p) -> (x_next, u, cond, observed)`` (module docstring), an MX
    function calling the law, the plant's derivative and the observation (SX);
    ``simplify=False`` skips :func:`~closedchain.control.compiled.optimize` (CSE only).
    ``parts=True``: (step3d, law, derivative, observe), the functions it calls.

    Parameters
    ----------
    plant : ReducedPlant3D
        Its model, substeps and stabilization are compiled in.
    controller : TrajectoryForceController3D
        Its law (:func:`~closedchain.control.compiled.law_function`).
    simplify : bool
        Rewrite the SX parts (:func:`~closedchain.control.compiled.optimize`).
    parts : bool
        Also return the functions the step calls.

    Returns
    -------
    casadi.Function or tuple of casadi.Function
        ``step3d`` (x (3 n_q), reference, p (1 + n_q)) -> (x_next (3 n_q), u (n_q) N m/s,
        cond, observed); with ``parts``, (step3d, law, derivative, observe).

    Raises
    ------
    ParameterError
        A plant that is not a ReducedPlant3D, or a controller of another joint count.
    """
    if not isinstance(plant, ReducedPlant3D):
        raise ParameterError(f"plant = {type(plant).__name__}: the compiled 3-D loop needs a ReducedPlant3D")
    if plant.model.joint_count != controller.system.mechanism.joint_count:
        raise ParameterError(
            f"controller: {controller.system.mechanism.joint_count} joints, "
            f"expected the plant's {plant.model.joint_count}"
        )
    layout = StepLayout3D.of(plant)
    law = law_function(controller, simplify=simplify)
    derivative, observe = plant.derivative_function(), _observe_function(plant, controller)
    if simplify:
        derivative, observe = optimize(derivative), optimize(observe)
    x = ca.MX.sym("x", layout.state)
    reference = ca.MX.sym("reference", reference_size(controller))
    p = ca.MX.sym("p", layout.parameters)
    u, cond = law(x, reference)
    final, tau = plant.period_graph(x[: 2 * layout.joints], x[layout.tau], u, p[0], derivative, p[1:])
    step = ca.Function(
        "step3d",
        [x, reference, p],
        [ca.vertcat(final, tau), u, cond, observe(x)],
        ["x", "reference", "p"],
        ["x_next", "u", "cond", "observed"],
    )
    return (step, law, derivative, observe) if parts else step


def step_key_3d(plant: ReducedPlant3D, controller, *, simplify: bool = True) -> str | None:
    """The model cache's key of the step (:func:`~closedchain.control.compiled.model_key`):
    the plant (mechanism, substeps, stabilization; not its torque limit, an input), the
    controller's law key
    (its model, outer loop, self-motion joints, chart reference), ``simplify``, the bytes of
    every URDF file of both mechanisms and closedchain's source. None where the
    controller's law key is not hashable or a part has no value ``repr`` (then nothing is
    cached by model).

    Parameters
    ----------
    plant : ReducedPlant3D
    controller : TrajectoryForceController3D
    simplify : bool
        As :func:`step_function_3d`'s.

    Returns
    -------
    str or None
        24 hex characters, or None.
    """
    law = law_key(controller)
    if law is None:
        return None
    files = sorted({arm.urdf for mech in (plant.model, controller.system.mechanism) for arm in mech.arms})
    return model_key("step3d", plant.model, plant.substeps, plant.stabilization, law, simplify, files=files)


def step_library_3d(
    plant: ReducedPlant3D, controller, *, backend: str = "auto", flags=None, simplify: bool = True
) -> Library:
    """The compiled ``step3d`` and its rollout ``rollout(x0, references (k, ·), p (k, ·)) ->
    (x after each step (k, 3 n), u (k, n), cond (k, 1), observed (k, ·))``, and the
    functions the step calls (``law``, ``derivative``, ``observe``: generated once, the
    step calls them; exported for timing and checks): one compilation
    for every run length and period, found by :func:`step_key_3d` in this process and on
    disk (``Library.model_cache`` says whether the law was derived now).

    Parameters
    ----------
    plant : ReducedPlant3D
    controller : TrajectoryForceController3D
    backend : str
        "auto", "c" or "vm" (:func:`~closedchain.control.compiled.build_library`).
    flags : sequence of str, optional
        Compiler flags (default ``$CLOSEDCHAIN_CFLAGS`` or -O2 -march=native).
    simplify : bool
        As :func:`step_function_3d`'s.

    Returns
    -------
    Library
        Its functions ``step3d``, ``law``, ``derivative``, ``observe`` and the scan
        ``rollout``.
    """
    key = step_key_3d(plant, controller, simplify=simplify)

    def build() -> list:
        return list(step_function_3d(plant, controller, simplify=simplify, parts=True))

    return model_library(key, build, scans=[Scan("rollout", "step3d")], backend=backend, flags=flags)
