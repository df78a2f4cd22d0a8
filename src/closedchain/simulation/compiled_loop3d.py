"""Compiled 3-D closed loop: the 3-D law and the reduced 3-D plant's period in one C call.

:func:`~.compiled_step3d.step_function_3d` writes one control period of
:func:`~.plant3d.simulate_3d` (observe, the law from the controller's own graphs, the
plant's RK4 period under the held torque rate) as one CasADi function; a runtime-length
scan in C rolls it out over every sample of a run, so 1 s at 1 kHz is ONE call into
generated C (:class:`CompiledClosedLoop3D`). The reference (the controller's own
``reference(t)``, sampled in Python) is tabulated once per (trajectory, set-points,
period, length) and reused.

:meth:`CompiledClosedLoop3D.simulate` returns the :class:`~.plant3d.SimulationResult3D` of
:func:`~.plant3d.simulate_3d` (same arguments), with two documented differences: the rows
are computed first and failures found afterwards (the first sample where the state is not
finite raises simulate_3d's FloatingPointError; one whose conditioning bound reaches the
controller's cond limit, or whose u is not finite, is evaluated by the reference controller,
which raises its own error), and ``condition_number`` holds the bound
``||Phi||_F ||Phi^-1||_F`` (between cond_2(Phi) and n cond_2(Phi)) unless
``exact_condition=True`` (the reference's cond_2 per sample, slow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import as_vector, positive, sample_count
from ..control.compiled import Library, reference_size
from ..control.controller3d import TrajectoryForceController3D, check_chart_path
from ..control.controller import condition_number
from ..errors import ParameterError, SingularConfigurationError
from .compiled_step import _hashable
from .compiled_step3d import StepLayout3D, step_library_3d
from .plant3d import ReducedPlant3D, SimulationResult3D

__all__ = ["CompiledClosedLoop3D", "Rollout3D", "reference_table_3d"]


@dataclass(frozen=True)
class Reference3D:
    """The controller's reference at k samples: ``vector`` (k, reference size) the law's
    input; com, com_rate (k, 3) m, m/s; rotation (k, 3, 3); chart, self_motion (k, ·) the
    desired outputs' values; internal (k, n_c - 6)."""

    vector: np.ndarray
    com: np.ndarray
    com_rate: np.ndarray
    rotation: np.ndarray
    chart: np.ndarray
    self_motion: np.ndarray
    internal: np.ndarray


def reference_table_3d(controller, times) -> Reference3D:
    """:class:`Reference3D` of ``controller.reference(t)`` at ``times`` (s); raises where the
    controller's reference does (a rotation beyond the chart's limit).

    Parameters
    ----------
    controller : TrajectoryForceController3D
    times : array_like, shape (k,)
        s.

    Returns
    -------
    Reference3D
        Its arrays have k rows (class docstring).
    """
    samples = [controller.reference(t) for t in times]
    k, n3 = len(samples), len(controller.system.third_order)

    def rows(value, *shape):
        return np.array([value(s) for s in samples], dtype=float).reshape(k, *shape)

    return Reference3D(
        rows(lambda s: s.vector(), reference_size(controller)),
        rows(lambda s: s.sample.position, 3),
        rows(lambda s: s.sample.velocity, 3),
        rows(lambda s: s.sample.rotation, 3, 3),
        rows(lambda s: s.third[0, 3:6], 3),
        rows(lambda s: s.third[0, 6:n3], n3 - 6),
        rows(lambda s: s.internal[0], len(controller.system.internal)),
    )


@dataclass(frozen=True)
class Rollout3D:
    """Raw output of one compiled rollout of k samples: states (k, 3 n) x at each sample
    (x_0 first); u (k, n) N m/s; cond (k,) the bound on cond(Phi); observed (k, ·)
    (:class:`~.compiled_step3d.StepLayout3D`); final: x one period after the last sample.

    Attributes
    ----------
    states : ndarray, shape (k, 3 n_q)
        x = [q, q_dot, tau] at each sample (rad, rad/s, N m), x_0 first.
    u : ndarray, shape (k, n_q)
        Torque rates, N m/s.
    cond : ndarray, shape (k,)
        The bound ``||Phi||_F ||Phi^-1||_F`` on cond(Phi).
    observed : ndarray, shape (k, n_obs)
        :class:`~.compiled_step3d.StepLayout3D`'s observed vector per sample.
    final : ndarray, shape (3 n_q,)
        x one period after the last sample.
    """

    states: np.ndarray
    u: np.ndarray
    cond: np.ndarray
    observed: np.ndarray
    final: np.ndarray


@dataclass(frozen=True)
class CompiledClosedLoop3D:
    """:func:`~.plant3d.simulate_3d` of ``plant`` and ``controller`` compiled (module
    docstring). plant: a :class:`ReducedPlant3D` (its model, substeps and Baumgarte gains
    compiled in, its torque limit an input); controller: a
    :class:`~closedchain.control.TrajectoryForceController3D`; control_period: s; backend:
    "auto", "c" or "vm"; flags: compiler flags (default ``$CLOSEDCHAIN_CFLAGS`` or -O2
    -march=native). The step is compiled once for every run length and period, and found
    again by the model's key in a later process (``library.model_cache``).

    Parameters
    ----------
    plant : ReducedPlant3D
    controller : TrajectoryForceController3D
    control_period : float
        s.
    backend : str
        "auto", "c" or "vm".
    flags : tuple of str, optional
        Compiler flags.

    Attributes
    ----------
    layout : StepLayout3D
        The step's slices.
    library : Library
        The compiled step and rollout (:func:`~.compiled_step3d.step_library_3d`).

    Raises
    ------
    ParameterError
        A plant or controller of another kind, or a control period that is not positive.
    """

    plant: ReducedPlant3D
    controller: TrajectoryForceController3D
    control_period: float = 1e-3
    backend: str = "auto"
    flags: tuple | None = None
    layout: StepLayout3D = field(init=False, repr=False, compare=False)
    library: Library = field(init=False, repr=False, compare=False)
    _tables: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.plant, ReducedPlant3D):
            raise ParameterError(
                f"plant = {type(self.plant).__name__}: the compiled 3-D loop needs a ReducedPlant3D"
            )
        if not isinstance(self.controller, TrajectoryForceController3D):
            raise ParameterError(
                f"controller = {type(self.controller).__name__}: expected a TrajectoryForceController3D"
            )
        object.__setattr__(self, "control_period", positive(self.control_period, "control_period", "s"))
        object.__setattr__(self, "layout", StepLayout3D.of(self.plant))
        object.__setattr__(
            self,
            "library",
            step_library_3d(self.plant, self.controller, backend=self.backend, flags=self.flags),
        )

    def rollout(self, x0, references) -> Rollout3D:
        """Run ``len(references)`` samples from x0 (3 n,) in one call; references (k,
        reference size). No failure checks.

        Parameters
        ----------
        x0 : array_like, shape (3 n_q,)
            [q, q_dot, tau] at the start, rad, rad/s, N m.
        references : array_like, shape (k, reference_size)
            The law's reference input per sample (:attr:`Reference3D.vector`).

        Returns
        -------
        Rollout3D
        """
        references = np.ascontiguousarray(references, dtype=float)
        x0 = np.ascontiguousarray(x0, dtype=float)
        parameters = self.layout.parameters_of(self.control_period, self.plant.torque_limit, len(references))
        after, u, cond, observed = self.library.fast["rollout"](x0, references, parameters)
        states = np.empty_like(after)
        if len(after):
            states[0], states[1:] = x0, after[:-1]
        return Rollout3D(states, u, np.ravel(cond), observed, after[-1].copy() if len(after) else x0.copy())

    def table(self, samples: int) -> Reference3D:
        """:func:`reference_table_3d` of ``samples`` samples (cached per trajectory,
        set-points, period and length).

        Parameters
        ----------
        samples : int
            k, at t = 0, h, ..., (k - 1) h.

        Returns
        -------
        Reference3D
        """
        c = self.controller
        key = (c.trajectory, c.force_setpoint, c.self_motion_setpoint, self.control_period, samples)
        times = np.arange(samples) * self.control_period
        if not _hashable(key):
            return reference_table_3d(c, times)
        if key not in self._tables:
            if len(self._tables) >= 16:
                self._tables.clear()
            self._tables[key] = reference_table_3d(c, times)
        return self._tables[key]

    def _check(self, run: Rollout3D) -> None:
        """Raise the reference's error at the first sample it would fail (module docstring)."""
        finite = np.all(np.isfinite(run.states), axis=1)
        bad_u = ~np.all(np.isfinite(run.u), axis=1) | ~(run.cond < self.controller.cond_limit)
        for k in np.flatnonzero(~finite | bad_u):
            if not finite[k]:
                raise FloatingPointError("the 3-D plant's state became non-finite")
            t = k * self.control_period
            self.controller.evaluate(t, run.states[k])  # raises the reference's error
            if not np.all(np.isfinite(run.u[k])):
                raise SingularConfigurationError(
                    f"t = {t:.6g} s: compiled 3-D law gave u = {run.u[k].tolist()}"
                )

    def simulate(self, *, q0, tau0, duration: float, exact_condition: bool = False) -> SimulationResult3D:
        """:func:`~.plant3d.simulate_3d` from rest at joints q0 (n,) rad with torques tau0
        (n,) N m for ``duration`` s (a whole number of control periods), compiled.

        Parameters
        ----------
        q0 : array_like, shape (n_q,)
            rad.
        tau0 : array_like, shape (n_q,)
            N m.
        duration : float
            s, a whole number of control periods.
        exact_condition : bool
            Report the reference's cond_2(Phi) per sample (slow) instead of the bound.

        Returns
        -------
        SimulationResult3D
            duration / control_period + 1 samples.

        Raises
        ------
        ParameterError
            A duration that is not positive or not a whole number of periods, or a path
            beyond the chart's limit.
        ShapeError
            q0 or tau0 of another length.
        FloatingPointError
            The plant's state became non-finite.
        SingularConfigurationError
            Where the reference controller raises it (its own errors likewise).
        """
        n = self.layout.joints
        duration = positive(duration, "duration", "s")
        steps = sample_count(duration, self.control_period)
        check_chart_path(self.controller.trajectory, self.controller.system.reference_rotation, duration)
        x0 = np.concatenate([as_vector(q0, n, "q"), np.zeros(n), as_vector(tau0, n, "tau")])
        reference = self.table(steps + 1)
        run = self.rollout(x0, reference.vector)
        self._check(run)
        return self._result(run, reference, exact_condition)

    def _result(self, run: Rollout3D, reference: Reference3D, exact_condition: bool) -> SimulationResult3D:
        layout, observed, states = self.layout, run.observed, run.states
        k = len(states)
        joints = [
            self.controller.system.mechanism.joint_names.index(j) for j in self.controller.system.self_motion
        ]
        if exact_condition:
            linearization = self.controller.linearization
            condition = np.array([condition_number(linearization.evaluate(x)[0]) for x in states])
        else:
            condition = run.cond.copy()
        theta = states[:, layout.q]
        return SimulationResult3D(
            time=np.arange(k) * self.control_period,
            theta=theta,
            theta_dot=states[:, layout.q_dot],
            torque=states[:, layout.tau],
            torque_rate=run.u,
            com=observed[:, layout.com],
            com_desired=reference.com.copy(),
            com_rate=observed[:, layout.velocity],
            com_rate_desired=reference.com_rate.copy(),
            rotation=observed[:, layout.rotation].reshape(k, 3, 3).transpose(0, 2, 1),
            rotation_desired=reference.rotation.copy(),
            angular_velocity=observed[:, layout.angular_velocity],
            chart=observed[:, layout.chart],
            chart_desired=reference.chart.copy(),
            self_motion=theta[:, joints],
            self_motion_desired=reference.self_motion.copy(),
            internal=observed[:, layout.internal],
            internal_desired=reference.internal.copy(),
            wrenches=observed[:, layout.wrenches],
            closure_error=observed[:, layout.closure_error][:, 0],
            condition_number=condition,
            control_period=self.control_period,
        )
