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
from ._failure_checks import _FailureChecks, _reduced, _SelectionRecord
from ._wrapped import _WrappedController
from ..model.mechanism import JointRef
from .controller import ControlOutput, TrajectoryForceController, condition_number, rank_loss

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
class ActuatorFailure(_FailureChecks):
    """One actuator lost (frozen).

    Attributes
    ----------
    time : float
        s (>= 0) from the start of the run.
    joint : str
        ``arm.k`` (:class:`~closedchain.model.JointRef`; the paper's joint 3 is ``right.1``).
    mode : FailureMode or str
        "zero" or "stuck" (:class:`FailureMode`).
    switch : bool
        Whether the controller switches to the reduced output set at ``time`` (False: it
        keeps commanding the dead joint, the comparison run).
    keep : tuple of str or None
        The internal coordinates kept after the switch (None: the best-conditioned
        subset, :func:`select_internal`).

    Raises
    ------
    ParameterError
        A negative time, a joint not ``arm.k``, an unknown mode, a non-bool switch or a
        keep that is not names.
    """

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
        """Whether time ``t`` (s, float) is at or after the failure (to
        :data:`TIME_TOLERANCE` relative).

        Parameters
        ----------
        t : float

        Returns
        -------
        bool
        """
        return t >= self.time * (1.0 - TIME_TOLERANCE) - 1e-15


@dataclass(frozen=True)
class InternalSelection(_SelectionRecord):
    """The reduced output set after ``failure`` (frozen; :func:`select_internal`).

    Attributes
    ----------
    failure : ActuatorFailure
    rows : tuple of int
        The outputs (indices in the controller's channel order): every third-order
        output and the ``kept`` internal coordinates.
    columns : tuple of int
        The inputs: the live joints, indices in q.
    kept, dropped : tuple of str
        The internal coordinates' names.
    worst_cond : tuple of (tuple of str, float)
        Per candidate subset (names) the largest cond(Phi_R) over the design states; the
        chosen one has the smallest.
    samples : int
        How many design states.
    """

    failure: ActuatorFailure
    rows: tuple[int, ...]
    columns: tuple[int, ...]
    kept: tuple[str, ...]
    dropped: tuple[str, ...]
    worst_cond: tuple[tuple[tuple[str, ...], float], ...]
    samples: int


def reduced_rate(phi, drift, v, selection: InternalSelection):
    """u of the reduced law (module docstring): ``Phi_R u_alive = v_R - b_R`` on the
    ``selection``'s rows and live columns, zero at the dead joint, from Phi, the drift b
    and the outer loop's v at the state: numpy arrays, or CasADi SX (the compiled step's
    reduced law; the solve by the back-end's own, :mod:`closedchain.model._ops`).

    Parameters
    ----------
    phi : ndarray or casadi.SX, shape (n_q, n_q)
        Phi at the state.
    drift, v : ndarray or casadi.SX, shape (n_q,)
        b and the outer loop's v at the state (SX: columns).
    selection : InternalSelection

    Returns
    -------
    ndarray or casadi.SX, shape (n_q,)
        Torque rates u, N m/s (SX: a column, (n_q, 1)).
    """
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
    has the smallest worst-case condition number over the design matrices ``phi``. Ties go
    to the first subset in channel order; ``failure.keep`` names the subset instead (every
    subset's cond is still reported).

    Parameters
    ----------
    controller : TrajectoryForceController
    failure : ActuatorFailure
    phi : array_like, shape (m, n_q, n_q)
        The controller's Phi at the m design states (e.g.
        ``controller.linearization.Phi(x)`` along the remaining desired path).

    Returns
    -------
    InternalSelection

    Raises
    ------
    ParameterError
        ``phi`` of another shape, a failure :meth:`ActuatorFailure.check` refuses, or no
        subset below the controller's cond limit over the design states.
    """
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
    docstring; frozen). Same protocol as the controller: ``evaluate(t, x)`` with x
    (3 n_q,) = [q, q_dot, tau] (rad, rad/s, N m); after the switch ``u`` (n_q,) N m/s is
    zero at the dead joint and ``force_controlled`` marks the kept internal coordinates.

    Attributes
    ----------
    controller : TrajectoryForceController
        Its model, outer loop, reference.
    failure : ActuatorFailure
        Known to the controller at its time.
    selection : InternalSelection or None
        The reduced output set (:func:`select_internal`); required when
        ``failure.switch``, ignored otherwise (the controller then keeps its full law and
        keeps commanding the dead joint).

    Raises
    ------
    ParameterError
        An argument of the wrong type, a failure :meth:`ActuatorFailure.check` refuses, or
        a selection made for another failure.
    """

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
        """Whether the reduced law is in force at time t (s): switching, and t at or
        after the failure.

        Parameters
        ----------
        t : float

        Returns
        -------
        bool
        """
        return self.failure.switch and self.failure.active(t)

    def evaluate(self, t: float, x) -> ControlOutput:
        """Controller output: the full law before the failure (or always, without
        switching), the reduced law after it.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ControlOutput

        Raises
        ------
        SingularConfigurationError
            The matrix it inverts (Phi, or Phi_R after the switch) has cond over the limit.
        """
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
        """Torque rates at a time and state.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q,)
            u, N m/s.
        """
        u = self.evaluate(t, x).u
        assert u is not None
        return u
