"""The symbolic closed-loop step (private: moved unchanged from :mod:`.compiled_step`, which
stays under 400 lines; :func:`~.compiled_step.step_function` wraps it in a function): the
plant's parts (:func:`plant_parts`), the law of a controller and :func:`step_expressions`."""

from __future__ import annotations

import casadi as ca

from ..control.actuator_loss import FailoverController
from ..control.compiled import failover_law_function, law_function, memory_law_function, optimize
from ..model.internal import internal_matrix
from ._step_layout import StepLayout
from ._step_memory import law_memory, next_memory
from .plant import rk4_period
from .reduced_plant import ReducedPlant


def _object_of(layout: StepLayout, p) -> tuple:
    """(mass, inertia or None): the plant object's runtime parameters in p."""
    return p[0], (p[layout.inertia] if layout.rigid else None)


def plant_parts(plant: ReducedPlant, internal_forces, simplify: bool) -> tuple:
    """(observe, derivative) of :func:`_parts` alone: the plant's outputs
    ``observe(s, tau, object) -> observed`` with the internal coordinates of the
    definition ``internal_forces``, and its right-hand side ``derivative(s, tau, object) ->
    s'`` (``object`` = [mass (kg), inertia (kg m^2, a rigid object only)]; the
    torque-commanding loop's too: :mod:`.compiled_torque`)."""
    from .compiled_step import with_object_mass  # (the public module imports this one)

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
    from .compiled_step import with_object_mass  # (the public module imports this one)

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
