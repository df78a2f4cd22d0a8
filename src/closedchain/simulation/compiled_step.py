"""One control period of the closed loop as a CasADi function: the compiled loop's and the
sweep's single step, from the same code the numpy loop runs.

    step(x, reference, p) -> (x_next, u, cond_phi, observed)

* ``x = [s (2 mobility), tau (n_q), pending commands, controller memory]``: the reduced
  plant's chart state and torque state, an input delay's queue, and an
  :class:`~closedchain.control.augmented.AugmentedController`'s integrators, mass
  estimate or inertial least squares (theta and its covariance) (:mod:`._step_memory`:
  the rules of its numpy law; :class:`StepLayout` names every slice);
* ``reference``: the law's reference input (:func:`closedchain.control.compiled.reference_size`);
* ``p = [plant object mass (kg), control period (s), noise on q (n_q) rad, noise on q_dot
  (n_q) rad/s, the outer loop's gains, the delay's remainder (s), plant object inertia
  (kg m^2, a rigid object only)]``: runtime parameters, so that one compiled step serves
  every mass and inertia, every period and every gain design of a sweep (the compiled
  loop passes the plant's mass and inertia, its period, no noise and its controller's
  gains: :func:`gain_vector`); the RK4 substeps and the delay's whole periods (the
  queue's length) stay compiled in;
* ``observed = [q, q_dot, pose, pose_dot, wrenches, internal]`` at x: what
  :meth:`ReducedPlant.observe` reports, from the plant's own :meth:`~ReducedPlant.outputs`,
  and the internal coordinates ``t = E(pose) w`` that :func:`closedchain.simulate` records;
* u from :func:`closedchain.control.compiled.law_function` at the measured state
  ``[q + noise, q_dot + noise, tau]``; the chart state advanced by the plant's own
  :func:`~.plant.rk4_period` with ``plant.derivative`` and ``plant.torque_at`` (u held);
  the torque state by ``plant.torque_at(tau, u, period)``. With an input delay
  ``m h + r`` (:func:`~.simulate.delay_periods`) the queue holds the m + 1 commands not yet
  applied; as in :func:`~.simulate.simulate` the oldest acts for r s and the next for the
  rest of the period (a start with none pending: torque rate 0).

:func:`step_library` compiles the step with its runtime-length rollout (a
:class:`~closedchain.control.compiled.Scan`: one compilation serves every run length) and
:func:`start_function` (x0 of a start at rest); :mod:`.compiled_checks` decides, with the
reference plant and controller and the run limits, where a rollout stopped being valid.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import casadi as ca
import numpy as np

from ..control.actuator_loss import FailoverController
from ..control.compiled import (
    Library,
    Scan,
    build_library,
    failover_key,
    law_key,
    optimize,
    reference_size,
)
from ._step_graph import step_expressions
from ._step_layout import StepLayout, gain_vector
from .._checks import as_vector
from ..errors import ParameterError
from ..model._linalg import frobenius_condition, householder_solve
from ..model.closure import Chart
from ..model.mechanism import Mechanism
from ..model.statics import STATIC_COND_LIMIT, static_system, static_target
from .reduced_plant import ReducedPlant
from .simulate import start_state, start_torques

__all__ = [
    "StepLayout",
    "compiled_start",
    "gain_vector",
    "start_function",
    "step_function",
    "step_library",
    "with_object_mass",
]


def with_object_mass(plant: ReducedPlant, mass, inertia=None) -> ReducedPlant:
    """``plant`` with its object's mass replaced (a number or a CasADi symbol), and its
    inertia (kg m^2, a rigid object's) where ``inertia`` is given.

    Parameters
    ----------
    plant : ReducedPlant
    mass : float or casadi.SX
        kg.
    inertia : float or casadi.SX, optional
        kg m^2; None: the object's own.

    Returns
    -------
    ReducedPlant
        A copy (its model's object replaced).
    """
    mech = plant.model
    changes = {"mass": mass} if inertia is None else {"mass": mass, "inertia": inertia}
    return dataclasses.replace(
        plant, model=dataclasses.replace(mech, object=dataclasses.replace(mech.object, **changes))
    )


def step_function(
    plant: ReducedPlant,
    controller,
    *,
    simplify: bool = True,
    layout: StepLayout | None = None,
    dead: int | None = None,
) -> ca.Function:
    """``step(x, reference, p) -> (x_next, u, cond_phi, observed)`` (module docstring;
    ``layout``, ``dead``: see ``step_expressions`` (the private ``_step_graph``));
    ``simplify=False`` skips :func:`~closedchain.control.compiled.optimize` on its parts
    (CSE only). The whole step is not rewritten again: inlining the parts rebuilds their
    nodes (CasADi folds the law's reciprocal products back into divisions), and a second
    walk over the step's graph cost ~1 s per build for no measured gain in run time.

    Parameters
    ----------
    plant : ReducedPlant
        Method "rk4"; its model, torque limit and substeps are compiled in.
    controller : TrajectoryForceController or FailoverController
        A memory (integral action, an estimator) runs in the step's state.
    simplify : bool
        Rewrite the parts (:func:`~closedchain.control.compiled.optimize`).
    layout : StepLayout, optional
        Default :meth:`StepLayout.of` the plant (``slots``: an input delay's queue).
    dead : int, optional
        A failed joint's index (the plant applies no rate to it).

    Returns
    -------
    casadi.Function
        ``step(x (n_x), reference (reference_size), p (n_p)) -> (x_next (n_x), u (n_q)
        N m/s, cond (1), observed (n_obs))``, n_x, n_p and n_obs :class:`StepLayout`'s
        ``state``, ``parameters`` and ``observed``.

    Raises
    ------
    ParameterError
        A plant method other than "rk4".
    """
    if plant.method != "rk4":
        raise ParameterError(f"compiled closed loop: plant method = {plant.method!r}; only 'rk4' is compiled")
    layout = layout if layout is not None else StepLayout.of(plant)
    x = ca.SX.sym("x", layout.state)
    reference = ca.SX.sym("reference", reference_size(controller))
    p = ca.SX.sym("p", layout.parameters)
    out = step_expressions(plant, controller, x, reference, p, simplify=simplify, layout=layout, dead=dead)
    return ca.Function(
        "step",
        [x, reference, p],
        [out["x_next"], out["u"], out["cond_phi"], out["observed"]],
        ["x", "reference", "p"],
        ["x_next", "u", "cond", "observed"],
        {"cse": True},
    )


def start_function(plant: ReducedPlant, controller) -> ca.Function:
    """``start(pose, self_motion, t_d, mass) -> (x0, cond, slack)``: the chain at rest with the
    object at ``pose``, the self-motion joints at their angles, held by the static torques of
    the plant (of object ``mass``) with internal coordinates t_d (:func:`~closedchain.model.
    statics.static_system`, solved by Householder QR; ``cond`` bounds cond_2 of its matrix
    as cond_phi does); ``slack``: each arm's reach slack in the inverse kinematics
    (:meth:`~closedchain.model.closure.Chart.configuration_and_slack`, the numeric reach
    check's own quantity: positive where it accepts the pose).

    Parameters
    ----------
    plant : ReducedPlant
    controller : TrajectoryForceController
        Its internal-force definition.

    Returns
    -------
    casadi.Function
        ``start(pose (pose_size) m [, rad], self_motion (n_self) rad, force (n_int) N,
        mass (1) kg) -> (x0 (2 mobility + n_q), cond (1), slack (n_arms) m)``.
    """
    mech = plant.model
    mass = ca.SX.sym("mass")
    smech = with_object_mass(plant, mass).model
    pose = ca.SX.sym("pose", mech.object.pose_size)
    motion = ca.SX.sym("self_motion", len(mech.self_motion))
    force = ca.SX.sym("force", mech.internal_count)
    object_chart = Chart(dataclasses.replace(smech, coordinates=None))
    q, _, slack = object_chart.configuration_and_slack(ca.vertcat(pose, motion), what="initial_position")
    columns, offset = static_system(smech, ca.vertcat(*q), pose, controller.internal_forces)
    tau, r = householder_solve(columns, static_target(smech, force) - offset)
    # the numeric inverse kinematics (the reference's start) wraps the angles it solves
    # for to (-pi, pi] as atan2(sin, cos); an arm chart integrates them from there
    wrapped = list(q)
    for arm in mech.arms:
        start = mech.joint_slice(arm.name).start
        for k in object_chart.free[arm.name]:
            wrapped[start + k] = ca.atan2(ca.sin(q[start + k]), ca.cos(q[start + k]))
    chart = plant.chart.from_configuration(wrapped, [pose[i] for i in range(pose.shape[0])])
    x0 = ca.vertcat(*chart, ca.SX.zeros(plant.chart.size), tau)
    function = ca.Function(
        "start",
        [pose, motion, force, mass],
        [x0, frobenius_condition(r), ca.vertcat(*slack)],
        ["pose", "self_motion", "force", "mass"],
        ["x0", "cond", "slack"],
        {"cse": True},
    )
    return optimize(function)


_CHARTS: dict = {}

#: Relative to an arm's reach (its links' lengths summed), the compiled reach slack above
#: which the numeric reach check is skipped: the compiled and numeric slacks differ by
#: rounding (a few ulps of the reach), 1e-9 leaves the numeric check every pose near the
#: margin (REACH_MARGIN, 1e-12 of the reach) and the boundary.
CLEAR_SLACK = 1e-9


def _object_chart(mechanism: Mechanism) -> tuple[Chart, np.ndarray]:
    """The chart of the object pose (and self-motion joints) of ``mechanism`` and the
    compiled slack (m, per arm) above which its reach check is skipped (kept per mechanism
    object: hashing a Mechanism per run would cost more than the chart)."""
    entry = _CHARTS.get(id(mechanism))
    if entry is None or entry[0] is not mechanism:
        if len(_CHARTS) >= 64:
            _CHARTS.clear()
        chart = Chart(
            dataclasses.replace(mechanism, coordinates=None)
            if mechanism.coordinates is not None
            else mechanism
        )
        reach = np.array([sum(link.length for link in arm.links) for arm in mechanism.arms], float)
        entry = _CHARTS[id(mechanism)] = (mechanism, chart, CLEAR_SLACK * reach)
    return entry[1], entry[2]


def compiled_start(
    start: Callable,
    plant: ReducedPlant,
    controller: Callable,
    pose,
    self_motion,
    force,
    *,
    mass: float | None = None,
    reference_plant: Callable | None = None,
) -> np.ndarray:
    """x0 (state,) of a start at rest at ``pose`` held by the static torques of ``plant``
    (of object ``mass``: default the plant's) with internal set-point ``force``, from the
    compiled ``start``; raises as :func:`~.simulate.start_state` does (an unreachable pose,
    singular statics, torques over the limit). ``controller()`` and ``reference_plant()``
    (default ``plant``): the reference controller with set-point ``force`` and the numeric
    plant of that mass, built only where the reference must decide (an ill-conditioned
    start).

    Parameters
    ----------
    start : callable
        The compiled ``start`` (:func:`start_function`), as a library's fast call.
    plant : ReducedPlant
    controller : callable
        ``controller()`` -> the reference controller.
    pose : array_like, shape (pose_size,)
        m [, rad].
    self_motion : array_like, shape (n_self,)
        rad.
    force : array_like, shape (n_int,)
        The internal set-point, N.
    mass : float, optional
        kg (default the plant's object's).
    reference_plant : callable, optional
        ``reference_plant()`` -> the numeric plant of that mass (default ``plant``).

    Returns
    -------
    ndarray, shape (2 mobility + n_q,)
        [chart state, tau]: rad, rad/s (or m, m/s), N m.

    Raises
    ------
    ParameterError
        Torques over the limit (and the reference's errors).
    ShapeError
        A pose or self-motion of another length.
    UnreachableError
        An unreachable pose.
    """
    mech = plant.model
    mass = float(mech.object.mass) if mass is None else float(mass)
    pose = as_vector(pose, mech.object.pose_size, "initial_position")
    motion = as_vector(self_motion, len(mech.self_motion), "self_motion start")
    x0, cond, slack = start(pose, motion, np.asarray(force, float), mass)
    # The numpy reachability check raises the reference's one-line UnreachableError. A cond
    # threshold cannot stand in for it (inside the reach margin, 1e-12 of the reach, the
    # compiled start is finite with a cond that scales with the links: 1e7 for the paper's
    # 1 m arms, 1e5 for 5 cm ones; a review found both); the compiled start's reach slack,
    # the check's own quantity, can: the check runs wherever it is not clearly positive.
    chart, clear = _object_chart(mech)
    if not (slack > clear).all():  # near the margin, beyond it, or NaN: the check decides
        chart.configuration(np.concatenate([pose, motion]), what="initial_position")
    well = cond < STATIC_COND_LIMIT and np.isfinite(x0).all()
    if not well:  # the reference decides
        numeric = reference_plant() if reference_plant is not None else plant
        q, pose, tau = start_state(numeric, controller(), pose, self_motion=motion)
        data = numeric.reset(q, pose, tau)
        return np.concatenate([data.state, data.tau])
    start_torques(plant, None, None, None, x0[2 * plant.chart.size :])  # the limits
    return x0


def _hashable(value) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


_LIBRARIES: dict = {}


def step_library(
    plant: ReducedPlant,
    controller,
    *,
    backend: str = "auto",
    layout: StepLayout | None = None,
    dead: int | None = None,
) -> Library:
    """The compiled ``step``, ``start`` and the rollout scan ``rollout(x0, references (n,
    ·), p (n, ·)) -> (x after each step (n, state), u (n, n_q), cond (n, 1), observed (n,
    ·))`` of ``plant`` and ``controller``: one compilation (cached in this process and on
    disk) for every run length, period, plant mass and noise, and for every controller of
    the same law (:func:`~closedchain.control.compiled.law_key`: the task and the outer
    loop's gains are inputs) and every object mass and inertia of the plant (runtime
    inputs of the step, the mass also of ``start``: the key holds the plant with them set
    to 1, so a mass or inertia sweep builds one graph). ``layout``: the step's (default
    :meth:`StepLayout.of` the plant; its ``slots`` hold an input delay's pending
    commands). ``dead``, a FailoverController: the loop after an actuator failure
    (``step_expressions`` (the private ``_step_graph``)).

    Parameters
    ----------
    plant : ReducedPlant
    controller : TrajectoryForceController or FailoverController
    backend : str
        "auto", "c" or "vm".
    layout : StepLayout, optional
    dead : int, optional
        As :func:`step_function`'s.

    Returns
    -------
    Library
        Its ``step``, ``start`` and the scan ``rollout``.
    """
    layout = layout if layout is not None else StepLayout.of(plant)
    law = (
        failover_key(controller)
        if isinstance(controller, FailoverController)
        else law_key(controller, runtime_gains=True)
    )
    key = (with_object_mass(plant, 1.0, 1.0 if layout.rigid else None), law, backend, layout, dead)
    if key[1] is not None and _hashable(key) and key in _LIBRARIES:
        return _LIBRARIES[key]
    library = build_library(
        [step_function(plant, controller, layout=layout, dead=dead), start_function(plant, controller)],
        backend=backend,
        scans=[Scan("rollout", "step")],
    )
    if key[1] is not None and _hashable(key):
        if len(_LIBRARIES) >= 32:
            _LIBRARIES.clear()
        _LIBRARIES[key] = library
    return library
