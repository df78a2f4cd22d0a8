"""Compiled closed loop: plant + saturating torque integrators + controller in one C call.

One control period of :func:`closedchain.simulate` on a
:class:`~closedchain.simulation.ReducedPlant` is written as a CasADi SX function
from the same code the numpy loop runs:

    step(x (8), reference (8), force (4)) -> (x_next (8), u (4), cond (2), observed (12))

* ``u`` from :func:`closedchain.control.compiled.law_expressions` (the controller's
  nominal model) at the sampled state ``x = [theta_L, theta_L_dot, tau]``;
* the mechanical state advanced by the plant's own
  :func:`~closedchain.simulation.rk4_period` with ``plant.derivative`` and
  ``plant.torque_at`` (the clip of :func:`~closedchain.simulation.saturated_torque`),
  ``plant.substeps`` RK4 steps per period, ``u`` held (zero-order hold);
* the torque state ``tau_next = plant.torque_at(tau, u, period)``;
* ``cond = (cond_phi, cond_gamma)``, the conditioning bounds of the law, and
  ``observed`` = (theta3, theta4, their rates, p, p_dot, F1, F2) of the plant's
  model at ``x``: what :meth:`ReducedPlant.observe` reports.

``step.mapaccum`` rolls it out over all samples of a run, so 1 s at 1 kHz is
ONE call into generated C (:class:`CompiledClosedLoop`); the trigonometric
simplification and the compilation are those of :mod:`closedchain.control.compiled`.
The desired trajectory and force set-point are sampled in Python once per
(path, duration) into a table that later runs reuse.

:meth:`CompiledClosedLoop.simulate` returns the same
:class:`~closedchain.simulation.SimulationResult` as :func:`closedchain.simulate`
(agreement ~1e-13 relative), with two documented differences: the rows are
computed first and failures found afterwards (the first sample the cheap
conditioning bounds, a non-finite value or the reach test flags is re-checked
with the reference plant and controller, so status, message and the truncated
arrays are the reference's), and ``condition_number`` holds the bound
``||Phi||_F ||Phi^-1||_F`` (between cond_2(Phi) and 4 cond_2(Phi)) unless
``exact_condition=True`` (which evaluates the reference's cond per sample, slow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import as_vector, positive
from ..control import TrajectoryForceController
from ..control.compiled import (FORCE_SIZE, REFERENCE_SIZE, Library, build_library,
                                frobenius_condition, householder_solve, law_expressions,
                                simplify_trigonometry)
from ..errors import ClosedChainError, ParameterError
from ..model.arm import REACH_MARGIN
from .plant import ReducedPlant, ReducedPlantData, rk4_period
from .result import SimulationResult
from .simulate import starting_torques

__all__ = ["COND_SLACK", "CompiledClosedLoop", "reach_clearance", "reference_table",
           "simulate_compiled", "start_expressions", "step_function", "suspect_samples"]

#: The law's closed-form cond(Gamma) may exceed the reference's SVD value by rounding:
#: a sample is suspect from (1 - COND_SLACK) x the limit on.
COND_SLACK = 1e-6

#: FiveBar.equilibrium_torques' default limit on cond([A; D]).
EQUILIBRIUM_COND_LIMIT = 1e10
OBSERVED = ("theta3", "theta4", "theta3_dot", "theta4_dot", "x", "y", "vx", "vy",
            "F1x", "F1y", "F2x", "F2y")


def step_function(plant: ReducedPlant, controller: TrajectoryForceController,
                  control_period: float, *, simplify: bool = True) -> ca.Function:
    """One control period as an SX function (see the module docstring)."""
    if plant.method != "rk4":
        raise ParameterError(f"compiled closed loop: plant method = {plant.method!r}; "
                             "only 'rk4' is compiled")
    x = ca.SX.sym("x", 8)
    reference = ca.SX.sym("reference", REFERENCE_SIZE)
    force = ca.SX.sym("force", FORCE_SIZE)
    law = law_expressions(controller.model, controller.outer_loop, x, reference, force)
    u = law["u"]
    state, tau = x[0:4], x[4:8]
    final = rk4_period(plant.derivative, state, lambda s: plant.torque_at(tau, u, s),
                       control_period, plant.substeps)
    x_next = ca.vertcat(final, plant.torque_at(tau, u, control_period))
    observed = ca.vertcat(*plant.outputs(x[0:4], tau))
    function = ca.Function("step", [x, reference, force],
                           [x_next, u, ca.vertcat(law["cond_phi"], law["cond_gamma"]), observed],
                           ["x", "reference", "force"], ["x_next", "u", "cond", "observed"],
                           {"cse": True})
    return simplify_trigonometry(function) if simplify else function


def start_function(plant: ReducedPlant) -> ca.Function:
    """``start(p (2), F_d (2)) -> (x0 (8), cond)``: the object at rest at ``p`` held with F_I = F_d.

    theta_L by the left arm's inverse kinematics (theta1 wrapped to (-pi, pi]
    as the numeric version does), the torques of
    :meth:`FiveBar.equilibrium_torques` ([A; D] tau = [-B(theta_L, 0); F_d]) by
    Householder QR; ``cond`` bounds cond_2([A; D]) as ``cond_phi`` does.
    """
    p, force = ca.SX.sym("p", 2), ca.SX.sym("force", 2)
    x0, cond = start_expressions(plant.model, p, force)
    function = ca.Function("start", [p, force], [x0, cond], ["p", "force"], ["x0", "cond"],
                           {"cse": True})
    return simplify_trigonometry(function)


def start_expressions(model, p: ca.SX, force: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Symbolic (x0 (8), cond) of :func:`start_function` for ``model`` (whose parameters may
    themselves be symbols, as in the sweep's runtime object mass)."""
    q = model.left_arm.inverse_kinematics(p)
    theta_L = ca.vertcat(ca.atan2(ca.sin(q[0]), ca.cos(q[0])), q[1])
    zero = ca.SX.zeros(2)
    phi = ca.vertcat(model.A(theta_L), model.D(theta_L))
    tau, r = householder_solve(phi, ca.vertcat(-model.B(theta_L, zero), force))
    return ca.vertcat(theta_L, zero, tau), frobenius_condition(r)


def reference_table(controller: TrajectoryForceController, times) -> tuple[np.ndarray, np.ndarray]:
    """(references (n, 8), forces (n, 4)) of the controller's trajectory and set-point at ``times``."""
    references = np.empty((len(times), REFERENCE_SIZE))
    forces = np.empty((len(times), FORCE_SIZE))
    for k, t in enumerate(times):
        sample = controller.trajectory.sample(t)
        references[k, 0:2], references[k, 2:4] = sample.position, sample.velocity
        references[k, 4:6], references[k, 6:8] = sample.acceleration, sample.jerk
        force_d, force_d_dot = controller.force_setpoint(t)
        forces[k, 0:2], forces[k, 2:4] = force_d, force_d_dot
    return references, forces


def _hashable(value) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


@dataclass(frozen=True)
class Rollout:
    """Raw output of one compiled rollout of ``n`` samples (time-major arrays).

    states (n, 8): x at each sample (x_0 first); u (n, 4) N m/s; cond (n, 2):
    (cond_phi, cond_gamma); observed (n, 12): see :data:`OBSERVED`;
    final (8,): the state one period after the last sample.
    """

    states: np.ndarray
    u: np.ndarray
    cond: np.ndarray
    observed: np.ndarray
    final: np.ndarray


@dataclass(frozen=True)
class CompiledClosedLoop:
    """The sampled-data loop of :func:`closedchain.simulate` compiled for ``plant`` and ``controller``.

    plant: a :class:`ReducedPlant` (method "rk4"; its model, torque limit and
    substeps are compiled in). controller: a :class:`TrajectoryForceController`
    (its nominal model, outer loop and cond limit). control_period: s.
    backend: "auto", "c" or "vm" (see :func:`closedchain.control.compiled.build_library`).
    A rollout of ``n`` samples is compiled on first use for that ``n`` (~0.8 s,
    then cached on disk). No input delay (``simulate``'s ``input_delay`` = 0).
    """

    plant: ReducedPlant
    controller: TrajectoryForceController
    control_period: float = 1e-3
    backend: str = "auto"
    step: ca.Function = field(init=False, repr=False, compare=False)
    _libraries: dict = field(init=False, repr=False, compare=False, default_factory=dict)
    _tables: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.plant, ReducedPlant):
            raise ParameterError(f"plant = {type(self.plant).__name__}: the compiled closed "
                                 "loop needs a ReducedPlant")
        if not isinstance(self.controller, TrajectoryForceController):
            raise ParameterError(f"controller = {type(self.controller).__name__}: the compiled "
                                 "closed loop compiles a TrajectoryForceController")
        object.__setattr__(self, "control_period",
                           positive(self.control_period, "control_period", "s"))
        object.__setattr__(self, "step", step_function(self.plant, self.controller,
                                                       self.control_period))

    def library(self, samples: int | None) -> Library:
        """The compiled ``rollout`` of ``samples`` control samples (None: ``start``), built on first use."""
        if samples not in self._libraries:
            function = (start_function(self.plant) if samples is None else
                        self.step.mapaccum("rollout", samples))
            self._libraries[samples] = build_library([function], backend=self.backend)
        return self._libraries[samples]

    def initial_state(self, initial_position, initial_torques="equilibrium") -> np.ndarray:
        """x0 (8,) of :func:`closedchain.simulate`: at rest at ``initial_position`` (2,) m.

        Raises as the reference does (unreachable start, singular equilibrium,
        torques over the limit); the default "equilibrium" torques are computed
        by the compiled ``start`` function, other choices by the reference.
        """
        plant, controller = self.plant, self.controller
        position = as_vector(initial_position, 2, "initial_position")
        if not (isinstance(initial_torques, str) and initial_torques == "equilibrium"):
            theta = plant.model.inverse_kinematics(position)
            tau = starting_torques(plant, controller, theta[0:2], initial_torques)
            return np.concatenate([theta[0:2], np.zeros(2), tau])
        plant.model.right_arm.check_reachable(position, what="object position")
        plant.model.left_arm.check_reachable(position)
        force_d, _ = controller.force_setpoint(0.0)
        x0, cond = self.library(None).fast["start"](position, np.asarray(force_d, dtype=float))
        if not cond < EQUILIBRIUM_COND_LIMIT:   # the reference decides (and raises)
            theta = plant.model.inverse_kinematics(position)
            x0[4:8] = starting_torques(plant, controller, theta[0:2], initial_torques)
        starting_torques(plant, controller, x0[0:2], x0[4:8])   # the torque-limit check
        return x0

    def rollout(self, x0, references, forces) -> Rollout:
        """Run ``len(references)`` samples from x0 (8,) in one call.

        references (n, 8) = [p_d, v_d, a_d, j_d] and forces (n, 4) = [F_d, dF_d/dt]
        per sample. No failure checks: see :meth:`simulate`.
        """
        references = np.ascontiguousarray(references, dtype=float)
        forces = np.ascontiguousarray(forces, dtype=float)
        samples = references.shape[0]
        if references.shape != (samples, REFERENCE_SIZE) or forces.shape != (samples, FORCE_SIZE):
            raise ParameterError(f"references {references.shape} and forces {forces.shape}: "
                                 f"expected (n, {REFERENCE_SIZE}) and (n, {FORCE_SIZE})")
        x0 = np.ascontiguousarray(x0, dtype=float)
        after, u, cond, observed = self.library(samples).fast["rollout"](x0, references, forces)
        states = np.empty_like(after)
        states[0] = x0
        states[1:] = after[:-1]
        return Rollout(states, u, cond, observed, after[-1].copy())

    def table(self, samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Reference and force table of ``samples`` samples (cached per trajectory and set-point)."""
        controller = self.controller
        key = (controller.trajectory, controller.force_setpoint, samples)
        if not (_hashable(controller.trajectory) and _hashable(controller.force_setpoint)):
            return reference_table(controller, np.arange(samples) * self.control_period)
        if key not in self._tables:
            references, forces = reference_table(controller,
                                                 np.arange(samples) * self.control_period)
            references.setflags(write=False)
            forces.setflags(write=False)
            self._tables[key] = (references, forces)
        return self._tables[key]

    def simulate(self, *, initial_position, duration: float, initial_torques="equilibrium",
                 exact_condition: bool = False) -> SimulationResult:
        """:func:`closedchain.simulate` of this plant and controller, compiled.

        Same arguments and result as the reference (see the module docstring
        for ``condition_number``); bad arguments and an unreachable or singular
        start raise before the run, as there.
        """
        controller, period = self.controller, self.control_period
        duration = positive(duration, "duration", "s")
        if period > duration:
            raise ParameterError(
                f"control_period = {period:g} s: expected at most the duration {duration:g} s")
        samples = int(round(duration / period)) + 1
        x0 = self.initial_state(initial_position, initial_torques)
        references, forces = self.table(samples)
        run = self.rollout(x0, references, forces)
        suspects = self._suspects(run, references)
        if len(suspects) and suspects[0] == 0:
            controller.evaluate(0.0, x0)   # the reference's singular-start error, if any
        end, message = self._first_failure(run, suspects)
        return self._result(run, references, forces, end, message, exact_condition)

    # ----------------------------------------------------------- internals
    def _suspects(self, run: Rollout, references: np.ndarray) -> np.ndarray:
        """Samples the cheap tests cannot clear (a superset of the reference's failures)."""
        return suspect_samples(self.plant, self.controller, run.states, run.u, run.cond,
                               run.observed, references)

    def _first_failure(self, run: Rollout, suspects: np.ndarray) -> tuple[int, str]:
        """(number of good samples, message): the reference plant's and controller's checks
        at each suspect sample in turn."""
        for k in suspects:
            t = k * self.control_period
            data = ReducedPlantData(run.states[k, 0:4].copy(), run.states[k, 4:8].copy())
            try:
                seen = self.plant.observe(data)
            except (ClosedChainError, FloatingPointError) as error:
                return int(k), f"t = {t:.6g} s: {error}"
            try:
                self.controller.evaluate(t, seen.controller_state)
            except ClosedChainError as error:
                return int(k), str(error)
        return len(run.states), ""

    def _result(self, run: Rollout, references, forces, end: int, message: str,
                exact_condition: bool) -> SimulationResult:
        observed, states = run.observed[:end], run.states[:end]
        force_left, force_right = observed[:, 8:10], observed[:, 10:12]
        if exact_condition:
            linearization = self.controller.linearization
            condition = np.array([np.linalg.cond(linearization.Phi(x)) for x in states])
        else:
            condition = run.cond[:end, 0].copy()
        return SimulationResult(
            time=np.arange(end) * self.control_period,
            position=observed[:, 4:6].copy(), position_desired=references[:end, 0:2].copy(),
            velocity=observed[:, 6:8].copy(), velocity_desired=references[:end, 2:4].copy(),
            theta=np.column_stack([states[:, 0:2], observed[:, 0:2]]),
            theta_dot=np.column_stack([states[:, 2:4], observed[:, 2:4]]),
            torque=states[:, 4:8].copy(), torque_rate=run.u[:end].copy(),
            force_left=force_left.copy(), force_right=force_right.copy(),
            interaction_force=force_left - force_right,
            interaction_force_desired=forces[:end, 0:2].copy(),
            condition_number=condition, closure_error=np.zeros(end),
            torque_limit=self.plant.torque_limit, control_period=self.control_period,
            reports_closure=False, status="success" if not message else "failed",
            message=message)


def reach_clearance(arm) -> tuple[float, float]:
    """(low, high) m: distances from ``arm``'s base clear of its reach annulus's edges by
    max(1e-9, 10 REACH_MARGIN) x the outer reach; a point outside is suspect."""
    inner, outer = arm.reach
    band = max(1e-9 * outer, 10 * REACH_MARGIN * outer)
    return inner + band, outer - band


def suspect_samples(plant: ReducedPlant, controller: TrajectoryForceController, states, u, cond,
                    observed, references) -> np.ndarray:
    """Indices of the samples the cheap tests cannot clear (a superset of the reference's
    failures): a non-finite value, a conditioning bound at the limit (COND_SLACK), the
    object or the desired point near the edge of reach. Rows of (n, 8), (n, 4), (n, 2),
    (n, 12), (n, 8) arrays, as a rollout returns them."""
    limit = controller.cond_limit
    finite = (np.isfinite(states).all(axis=1) & np.isfinite(observed).all(axis=1)
              & np.isfinite(u).all(axis=1) & np.isfinite(cond).all(axis=1))
    flagged = ~finite | ~(cond[:, 0] < limit) | ~(cond[:, 1] < (1.0 - COND_SLACK) * limit)
    flagged |= _near_reach(plant.model.right_arm, observed[:, 4:6])
    flagged |= _near_reach(controller.model.left_arm, references[:, 0:2])
    return np.flatnonzero(flagged)


def _near_reach(arm, points: np.ndarray) -> np.ndarray:
    """Points (n, 2) m outside :func:`reach_clearance` of ``arm`` (or not finite)."""
    low, high = reach_clearance(arm)
    distance = np.hypot(points[:, 0] - arm.base[0], points[:, 1] - arm.base[1])
    with np.errstate(invalid="ignore"):
        return ~((distance > low) & (distance < high))


_LOOPS: dict = {}


def simulate_compiled(plant: ReducedPlant, controller: TrajectoryForceController, *,
                      initial_position, duration: float, control_period: float = 1e-3,
                      initial_torques="equilibrium", backend: str = "auto",
                      exact_condition: bool = False) -> SimulationResult:
    """:func:`closedchain.simulate` through a (cached) :class:`CompiledClosedLoop`."""
    key = (plant, controller, float(control_period), backend)
    loop = _LOOPS.get(key) if _hashable(key) else None
    if loop is None:
        loop = CompiledClosedLoop(plant, controller, control_period, backend)
        if _hashable(key):
            if len(_LOOPS) >= 32:
                _LOOPS.clear()
            _LOOPS[key] = loop
    return loop.simulate(initial_position=initial_position, duration=duration,
                         initial_torques=initial_torques, exact_condition=exact_condition)

