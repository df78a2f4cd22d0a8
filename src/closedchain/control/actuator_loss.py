"""One actuator lost mid-run: the failure, the reduced output set, and the switching law.

A redundantly actuated chain has more actuators (n_q) than third-order outputs (the pose
and the self-motion joints): the surplus controls the internal wrenches. When one joint's
actuator fails at a known time (:class:`ActuatorFailure`: its torque goes to zero, or
sticks at its value), its torque state is a known constant from then on (zero, or the
value at the failure time) and its rate is zero. The extended system (:mod:`.outputs`)
then reads, for the same outputs y and with u_j = 0,

    y^(rho) = b(x) + Phi(x)[:, alive] u_alive,

with the same drift b (the dead joint's torque enters it through the measured torque
state x) and the decoupling matrix of :func:`.lie.io_linearize` without the dead joint's
column: a square system again once one internal coordinate is given up. The reduced
output set keeps every third-order output and ``n_q - 1 - n_third`` of the internal
coordinates (:func:`select_internal`); :class:`FailoverController` switches to it at the
failure time and applies eq. (14) to it: ``Phi_R u_alive = v_R - b_R``. Nothing is
derived again: Phi, b and z are the controller's own (rows and a column of them), and v is
its outer loop's.

The kept subset is the one whose reduced decoupling matrix is best conditioned in the
worst case over the design states (the remaining desired path, at rest: Phi depends on
the configuration only): a choice made once, before the run, so that the switched law
stays well conditioned until the end rather than only at the switch.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .._checks import as_vector, instance_of, non_negative
from ..errors import ParameterError, SingularConfigurationError
from ..model._ops import ops_for
from ._wrapped import _WrappedController
from ..model.mechanism import JointRef, Mechanism
from .controller import ControlOutput, TrajectoryForceController, condition_number, rank_loss
from .outputs import ExtendedSystem

__all__ = [
    "ActuatorFailure",
    "FailoverController",
    "FailureMode",
    "InternalSelection",
    "reduced_rate",
    "select_internal",
]

#: Relative tolerance on the failure time: a sample at t >= time (1 - 1e-9) is after it
#: (control samples k h and sums of periods differ from the declared time by rounding).
TIME_TOLERANCE = 1e-9


class FailureMode(str, Enum):
    """What a failed actuator's torque does: ZERO (it goes to zero at the failure time) or
    STUCK (it holds its value at the failure time)."""

    ZERO = "zero"
    STUCK = "stuck"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class ActuatorFailure:
    """One actuator lost (frozen). time: s (>= 0) from the start of the run. joint: the
    joint ``arm.k`` (the project's joint reference, :class:`~closedchain.model.JointRef`;
    the paper's joint 3 is ``right.1``). mode: "zero" or "stuck" (:class:`FailureMode`).
    switch: whether the controller switches to the reduced output set at ``time`` (False:
    it keeps commanding the dead joint, the comparison run). keep: the internal coordinates
    to keep after the switch (names; None: the best-conditioned subset,
    :func:`select_internal`)."""

    time: float
    joint: str
    mode: FailureMode | str = FailureMode.ZERO
    switch: bool = True
    keep: tuple[str, ...] | None = None

    def __post_init__(self):
        object.__setattr__(self, "time", non_negative(self.time, "actuator_failure time", "s"))
        try:
            object.__setattr__(self, "joint", str(JointRef.parse(self.joint)))
        except ParameterError:
            raise ParameterError(
                f"actuator_failure joint = {self.joint!r}: expected 'arm.k' (an "
                "arm name and a 1-based joint number)"
            ) from None
        try:
            object.__setattr__(self, "mode", FailureMode(self.mode))
        except ValueError:
            raise ParameterError(
                f"actuator_failure mode = {self.mode!r}: expected 'zero' or 'stuck'"
            ) from None
        if not isinstance(self.switch, bool):
            raise ParameterError(f"actuator_failure switch = {self.switch!r}: expected true or false")
        if self.keep is not None:
            if isinstance(self.keep, str) or not all(isinstance(k, str) for k in self.keep):
                raise ParameterError(
                    f"actuator_failure keep = {self.keep!r}: expected a list of internal coordinate names"
                )
            object.__setattr__(self, "keep", tuple(self.keep))

    def active(self, t: float) -> bool:
        """Whether time ``t`` (s) is at or after the failure."""
        return t >= self.time * (1.0 - TIME_TOLERANCE) - 1e-15

    def joint_index(self, mechanism: Mechanism) -> int:
        """The dead joint's index in q (ParameterError naming it if the mechanism lacks it)."""
        try:
            return mechanism.joint_index(self.joint)
        except ParameterError as error:
            raise ParameterError(
                f"actuator_failure joint = {self.joint!r}: not a joint of the "
                f"mechanism ({error}); expected one of "
                f"{', '.join(mechanism.joint_names)}"
            ) from None

    def check(self, system: ExtendedSystem, duration: float | None = None) -> int:
        """The dead joint's index, after checking the failure against the chain's outputs
        (enough actuators left for the third-order outputs) and the run's ``duration`` (s;
        the failure must happen within it). Raises ParameterError with one line."""
        index = self.joint_index(system.mechanism)
        if duration is not None and not self.time < duration:
            raise ParameterError(
                f"actuator_failure time = {self.time:g} s: expected a time "
                f"within the run, 0 <= time < duration {duration:g} s"
            )
        third = len(system.third_order)
        left = system.layout.joints - 1
        if left < third:
            names = [system.channels[i].name for i in system.third_order]
            raise ParameterError(
                f"actuator_failure joint = {self.joint!r}: {left} actuators would remain for "
                f"{third} motion outputs ({', '.join(names)}): the motion is no longer "
                "controllable"
            )
        internal = [system.channels[i].name for i in system.internal]
        if self.keep is not None and (
            len(set(self.keep)) != len(self.keep)
            or len(self.keep) != left - third
            or not set(self.keep) <= set(internal)
        ):
            raise ParameterError(
                f"actuator_failure keep = {list(self.keep)!r}: expected {left - third} distinct "
                f"internal coordinates of {', '.join(internal)} (the actuators left after the "
                "motion outputs)"
            )
        return index


@dataclass(frozen=True)
class InternalSelection:
    """The reduced output set after ``failure``: outputs ``rows`` (indices in the
    controller's channel order: every third-order output and the ``kept`` internal
    coordinates), inputs ``columns`` (the live joints, indices in q). kept, dropped: the
    internal coordinates' names. worst_cond: per candidate subset (names) the largest
    cond(Phi_R) over the design states; the chosen one has the smallest. samples: how many
    design states."""

    failure: ActuatorFailure
    rows: tuple[int, ...]
    columns: tuple[int, ...]
    kept: tuple[str, ...]
    dropped: tuple[str, ...]
    worst_cond: tuple[tuple[tuple[str, ...], float], ...]
    samples: int

    @property
    def cond(self) -> float:
        """The chosen subset's worst cond(Phi_R) over the design states."""
        return dict(self.worst_cond)[self.kept]

    def as_dict(self) -> dict:
        """JSON-ready: the failure, the kept and dropped coordinates, every subset's cond."""
        return {
            "time_s": self.failure.time,
            "joint": self.failure.joint,
            "mode": self.failure.mode.value,  # type: ignore[attr-defined]  # enum after init
            "switch": self.failure.switch,
            "chosen_by": "cond" if self.failure.keep is None else "keep",
            "kept_internal": list(self.kept),
            "dropped_internal": list(self.dropped),
            "worst_cond_by_subset": {"+".join(names) or "-": cond for names, cond in self.worst_cond},
            "design_samples": self.samples,
        }


def _reduced(phi: np.ndarray, rows, columns) -> np.ndarray:
    """Phi_R: the decoupling matrix's ``rows`` (outputs) and ``columns`` (live joints),
    for one (n_q, n_q) matrix or a stack (m, n_q, n_q)."""
    phi = np.asarray(phi, dtype=float)
    return phi[..., list(rows), :][..., list(columns)]


def reduced_rate(phi, drift, v, selection: InternalSelection):
    """u (n_q,) N m/s of the reduced law (module docstring): ``Phi_R u_alive = v_R - b_R``
    on the ``selection``'s rows and live columns, zero at the dead joint, from Phi (n_q,
    n_q), the drift b (n_q,) and the outer loop's v (n_q,) at the state: numpy arrays, or
    CasADi SX (the compiled step's reduced law; the solve by the back-end's own,
    :mod:`closedchain.model._ops`)."""
    ops = ops_for(phi, drift, v)
    rows, columns = [int(i) for i in selection.rows], [int(j) for j in selection.columns]
    reduced = ops.matrix([[phi[i, j] for j in columns] for i in rows])
    alive = ops.solve(reduced, ops.vector([v[i] - drift[i] for i in rows]))
    u = [0.0] * phi.shape[0]
    for k, j in enumerate(columns):
        u[j] = alive[k]
    return ops.vector(u)


def select_internal(
    controller: TrajectoryForceController, failure: ActuatorFailure, phi
) -> InternalSelection:
    """The internal coordinates to keep after ``failure``: of every subset of
    ``n_q - 1 - n_third`` internal coordinates, the one whose reduced decoupling matrix
    has the smallest worst-case condition number over the design matrices ``phi`` (m, n_q,
    n_q): the controller's Phi at the design states (e.g. ``controller.linearization.Phi(x)``
    along the remaining desired path). Ties go to the first subset in channel order;
    ``failure.keep`` names the subset instead (every subset's cond is still reported).
    Raises ParameterError when no subset stays below the controller's cond limit there."""
    instance_of(controller, TrajectoryForceController, "controller")
    instance_of(failure, ActuatorFailure, "failure")
    system = controller.system
    dead = failure.check(system)
    n = system.layout.joints
    phi = np.asarray(phi, dtype=float)
    if phi.ndim == 2:
        phi = phi[None]
    if phi.ndim != 3 or phi.shape[1:] != (n, n) or not len(phi):
        raise ParameterError(f"phi: expected design matrices of shape (m, {n}, {n}), got {phi.shape}")
    third, internal = list(system.third_order), list(system.internal)
    columns = tuple(k for k in range(n) if k != dead)
    size = len(columns) - len(third)
    names = [c.name for c in system.channels]
    candidates = []
    for subset in itertools.combinations(internal, size):
        rows = tuple(sorted(third + list(subset)))
        reduced = _reduced(phi, rows, columns)
        finite = np.isfinite(reduced).all(axis=(1, 2))
        conds = np.full(len(phi), np.inf)
        if finite.any():
            singular = np.linalg.svd(reduced[finite], compute_uv=False)
            with np.errstate(divide="ignore"):
                conds[finite] = singular[:, 0] / singular[:, -1]
        candidates.append((rows, tuple(names[i] for i in subset), float(np.max(conds))))
    rows, kept, worst = (
        min(candidates, key=lambda c: c[2])
        if failure.keep is None
        else next(c for c in candidates if set(c[1]) == set(failure.keep))
    )
    if not worst < controller.cond_limit:
        raise ParameterError(
            f"actuator_failure joint = {failure.joint!r}: without it no subset of "
            f"{size} internal coordinates keeps the reduced decoupling matrix regular over the "
            f"design states (best worst-case cond {worst:.3g} > {controller.cond_limit:.3g})"
        )
    dropped = tuple(names[i] for i in internal if names[i] not in kept)
    return InternalSelection(
        failure, rows, columns, kept, dropped, tuple((c[1], c[2]) for c in candidates), len(phi)
    )


@dataclass(frozen=True)
class FailoverController(_WrappedController):
    """The paper's law until the failure, the reduced law after it (see the module
    docstring). controller: the :class:`TrajectoryForceController` (its model, outer loop,
    reference). failure: the :class:`ActuatorFailure`, known to the controller at its time.
    selection: the reduced output set (:func:`select_internal`); required when
    ``failure.switch``, ignored otherwise (the controller then keeps its full law and keeps
    commanding the dead joint). Same protocol as the controller: ``evaluate(t, x)`` with x
    (3 n_q,) = [q, q_dot, tau] (rad, rad/s, N m); after the switch ``u`` (n_q,) N m/s is
    zero at the dead joint and ``force_controlled`` marks the kept internal coordinates."""

    controller: TrajectoryForceController
    failure: ActuatorFailure
    selection: InternalSelection | None = None
    _mask: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        instance_of(self.controller, TrajectoryForceController, "controller")
        instance_of(self.failure, ActuatorFailure, "failure")
        self.failure.check(self.controller.system)
        system = self.controller.system
        kept = set(system.internal)
        if self.failure.switch:
            instance_of(self.selection, InternalSelection, "selection")
            assert self.selection is not None  # instance_of raised otherwise (this narrows for mypy)
            if self.selection.failure != self.failure:
                raise ParameterError(
                    f"selection: made for another failure ({self.selection.failure}); expected {self.failure}"
                )
            kept = set(self.selection.rows)
        object.__setattr__(self, "_mask", np.array([i in kept for i in system.internal]))

    @property
    def cond_limit(self) -> float:
        return self.controller.cond_limit

    def switched(self, t: float) -> bool:
        """Whether the reduced law is in force at time t (s)."""
        return self.failure.switch and self.failure.active(t)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output at time t (s) and state x (3 n_q,): the full law before the
        failure (or always, without switching), the reduced law after it. Raises
        SingularConfigurationError when the matrix it inverts has cond over the limit."""
        if not self.switched(t):
            return self.controller.evaluate(t, x)
        base, selection = self.controller, self.selection
        assert selection is not None  # required with switching (__post_init__)
        x = as_vector(x, base.state_size, "x")
        phi, drift, z = base.linearization.evaluate(x)
        reduced = _reduced(phi, selection.rows, selection.columns)
        cond = condition_number(reduced)
        if not cond < base.cond_limit:
            names = [base.system.channels[i].name for i in selection.rows]
            raise SingularConfigurationError(
                f"t = {t:.6g} s: the reduced decoupling matrix (joint {self.failure.joint} "
                f"lost) is singular: cond = {cond:.3g} > limit {base.cond_limit:.3g} "
                f"(outputs losing rank: {', '.join(rank_loss(reduced, names))})"
            )
        reference = base.reference.sample(t)
        n = len(drift)
        # the outer loop's v of every channel: the law with Phi = I and b = 0 returns u = v
        _, v = base.law(x, reference, np.eye(n), np.zeros(n), z)
        u = reduced_rate(phi, drift, v, selection)
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            u=u,
            condition_number=cond,
            v=v,
            z=z,
            outputs_desired=reference.third,
            force_controlled=self._mask.copy(),
        )

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (n_q,) N m/s at time t (s) and state x (3 n_q,)."""
        u = self.evaluate(t, x).u
        assert u is not None
        return u
