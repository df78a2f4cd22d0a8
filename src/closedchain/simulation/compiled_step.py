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
    failover_law_function,
    law_function,
    law_key,
    memory_law_function,
    optimize,
    reference_size,
)
from ._step_memory import law_memory, next_memory
from ._step_layout import StepLayout, gain_vector
from .._checks import as_vector
from ..errors import ParameterError
from ..model._linalg import frobenius_condition, householder_solve
from ..model.closure import Chart
from ..model.internal import internal_matrix
from ..model.mechanism import Mechanism
from ..model.statics import STATIC_COND_LIMIT, static_system, static_target
from .plant import rk4_period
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
    inertia (kg m^2, a rigid object's) where ``inertia`` is given."""
    mech = plant.model
    changes = {"mass": mass} if inertia is None else {"mass": mass, "inertia": inertia}
    return dataclasses.replace(
        plant, model=dataclasses.replace(mech, object=dataclasses.replace(mech.object, **changes))
    )


def _object_of(layout: StepLayout, p) -> tuple:
    """(mass, inertia or None): the plant object's runtime parameters in p."""
    return p[0], (p[layout.inertia] if layout.rigid else None)


def plant_parts(plant: ReducedPlant, internal_forces, simplify: bool) -> tuple:
    """(observe, derivative) of :func:`_parts` alone: the plant's outputs
    ``observe(s, tau, object) -> observed`` with the internal coordinates of the
    definition ``internal_forces``, and its right-hand side ``derivative(s, tau, object) ->
    s'`` (``object`` = [mass (kg), inertia (kg m^2, a rigid object only)]; the
    torque-commanding loop's too: :mod:`.compiled_torque`)."""
    layout = StepLayout.of(plant)
    s, tau, obj = (
        ca.SX.sym("s", 2 * layout.mobility),
        ca.SX.sym("tau", layout.joints),
        ca.SX.sym("object", 1 + int(layout.rigid)),
    )
    splant = with_object_mass(plant, obj[0], obj[1] if layout.rigid else None)
    q, q_dot, pose, pose_dot, wrenches = splant.outputs(s, tau)
    internal = internal_matrix(splant.model, internal_forces, pose) @ wrenches
    observe = ca.Function(
        "observe", [s, tau, obj], [ca.vertcat(q, q_dot, pose, pose_dot, wrenches, internal)], {"cse": True}
    )
    derivative = ca.Function("derivative", [s, tau, obj], [splant.derivative(s, tau)], {"cse": True})
    if simplify:
        observe, derivative = optimize(observe, ("trig",)), optimize(derivative, ("trig",))
    return observe, derivative


def _parts(plant: ReducedPlant, controller, simplify: bool) -> tuple:
    """(observe, derivative, law): :func:`plant_parts` (the plant's outputs and right-hand
    side, of [mass, inertia]) and the controller's law, each rewritten once
    (:func:`~closedchain.control.compiled.optimize`; the trig rule removes the closure's
    angles from the plant) and then inlined where the step calls them."""
    observe, derivative = plant_parts(plant, controller.internal_forces, simplify)
    if isinstance(controller, FailoverController):  # its reduced law (after the switch)
        return observe, derivative, failover_law_function(controller, simplify=simplify)
    law = (
        memory_law_function(controller, simplify=simplify)
        if getattr(controller, "integral", None) is not None
        or getattr(controller, "adaptation", None) is not None
        else law_function(controller, simplify=simplify, runtime_gains=True)
    )
    return observe, derivative, law


def _without(command, dead: int | None):
    """The command the plant applies: ``command`` with the dead joint's rate zero (its
    torque state then holds: :class:`~.failing_plant.FailingPlant`'s rule)."""
    if dead is None:
        return command
    return ca.vertcat(command[:dead], ca.SX(1, 1), command[dead + 1 :])


def step_expressions(
    plant: ReducedPlant,
    controller,
    x,
    reference,
    p,
    *,
    simplify: bool = True,
    layout: StepLayout | None = None,
    dead: int | None = None,
) -> dict:
    """The symbolic step (see the module docstring): x_next, u, cond_phi, observed.
    ``layout`` (default :meth:`StepLayout.of` the plant): with ``slots`` the input delay's
    queue of pending commands. ``dead``: a failed joint's index (its actuator lost: the
    plant applies no rate to it; u is still what the law commands). ``controller``: a
    switching :class:`~closedchain.control.actuator_loss.FailoverController` runs its
    reduced law (the loop after the failure sample)."""
    layout = layout if layout is not None else StepLayout.of(plant)
    observe, derivative, law = _parts(plant, controller, simplify)
    mass, inertia = _object_of(layout, p)
    obj = mass if inertia is None else ca.vertcat(mass, inertia)
    splant = with_object_mass(plant, mass, inertia)
    period, n, noise = p[1], layout.joints, p[layout.noise]
    state, tau = x[layout.chart], x[layout.tau]
    observed = observe(state, tau, obj)
    measured = ca.vertcat(observed[layout.q] + noise[0:n], observed[layout.q_dot] + noise[n:], tau)
    memory = []
    if layout.integral or layout.adaptation or layout.inertial:  # its memory (_step_memory)
        u, cond_phi, xi, xi_b, error, z = law(
            measured, reference, p[layout.gains], law_memory(controller, layout, x)
        )
        memory = next_memory(
            controller,
            layout,
            x,
            tau,
            splant.limits,
            period,
            {"xi": xi, "xi_b": xi_b, "error": error, "z": z, "measured": measured},
        )
    else:
        u, cond_phi = law(measured, reference, p[layout.gains])
    rhs = lambda s, t: derivative(s, t, obj)  # noqa: E731
    if not layout.slots:
        applied = _without(u, dead)
        final = rk4_period(rhs, state, lambda s: splant.torque_at(tau, applied, s), period, splant.substeps)
        return {
            "x_next": ca.vertcat(final, splant.torque_at(tau, applied, period), *memory),
            "u": u,
            "cond_phi": cond_phi,
            "observed": observed,
        }
    # the input delay (simulate's queue): the oldest pending command acts for the
    # remainder r, then the next one for the rest of the period; u joins the queue's end
    pending = x[layout.pending]
    queue = [pending[k * n : (k + 1) * n] for k in range(layout.slots)] + [u]
    r = p[layout.remainder]
    first, second = _without(queue[0], dead), _without(queue[1], dead)
    middle = rk4_period(rhs, state, lambda s: splant.torque_at(tau, first, s), r, splant.substeps)
    tau_middle = splant.torque_at(tau, first, r)
    final = rk4_period(
        rhs, middle, lambda s: splant.torque_at(tau_middle, second, s), period - r, splant.substeps
    )
    return {
        "x_next": ca.vertcat(final, splant.torque_at(tau_middle, second, period - r), *queue[1:], *memory),
        "u": u,
        "cond_phi": cond_phi,
        "observed": observed,
    }


def step_function(
    plant: ReducedPlant,
    controller,
    *,
    simplify: bool = True,
    layout: StepLayout | None = None,
    dead: int | None = None,
) -> ca.Function:
    """``step(x, reference, p) -> (x_next, u, cond_phi, observed)`` (module docstring;
    ``layout``, ``dead``: see :func:`step_expressions`);
    ``simplify=False`` skips :func:`~closedchain.control.compiled.optimize` on its parts
    (CSE only). The whole step is not rewritten again: inlining the parts rebuilds their
    nodes (CasADi folds the law's reciprocal products back into divisions), and a second
    walk over the step's graph cost ~1 s per build for no measured gain in run time."""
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
    """``start(pose, self_motion, t_d, mass) -> (x0, cond)``: the chain at rest with the object
    at ``pose``, the self-motion joints at their angles, held by the static torques of the
    plant (of object ``mass``) with internal coordinates t_d (:func:`~closedchain.model.
    statics.static_system`, solved by Householder QR; ``cond`` bounds cond_2 of its matrix
    as cond_phi does)."""
    mech = plant.model
    mass = ca.SX.sym("mass")
    smech = with_object_mass(plant, mass).model
    pose = ca.SX.sym("pose", mech.object.pose_size)
    motion = ca.SX.sym("self_motion", len(mech.self_motion))
    force = ca.SX.sym("force", mech.internal_count)
    object_chart = Chart(dataclasses.replace(smech, coordinates=None))
    q, _ = object_chart.configuration(ca.vertcat(pose, motion), what="initial_position")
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
        [x0, frobenius_condition(r)],
        ["pose", "self_motion", "force", "mass"],
        ["x0", "cond"],
        {"cse": True},
    )
    return optimize(function)


_CHARTS: dict = {}


def _object_chart(mechanism: Mechanism) -> Chart:
    """The chart of the object pose (and self-motion joints) of ``mechanism`` (kept per
    mechanism object: hashing a Mechanism per run would cost more than the chart)."""
    entry = _CHARTS.get(id(mechanism))
    if entry is None or entry[0] is not mechanism:
        if len(_CHARTS) >= 64:
            _CHARTS.clear()
        entry = _CHARTS[id(mechanism)] = (
            mechanism,
            Chart(
                dataclasses.replace(mechanism, coordinates=None)
                if mechanism.coordinates is not None
                else mechanism
            ),
        )
    return entry[1]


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
    start)."""
    mech = plant.model
    mass = float(mech.object.mass) if mass is None else float(mass)
    pose = as_vector(pose, mech.object.pose_size, "initial_position")
    motion = as_vector(self_motion, len(mech.self_motion), "self_motion start")
    x0, cond = start(pose, motion, np.asarray(force, float), mass)
    # An unreachable pose leaves the compiled inverse kinematics outside acos's or sqrt's
    # domain (NaN, or a singular configuration at the reach's edge), so the numpy
    # reachability check (~0.1 ms, most of a sweep run's start) runs only where the
    # compiled start is not finite and well conditioned: it raises the one-line error.
    if not (cond < STATIC_COND_LIMIT and np.all(np.isfinite(x0))):  # the reference decides
        _object_chart(mech).configuration(np.concatenate([pose, motion]), what="initial_position")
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
    (:func:`step_expressions`)."""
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
