"""The failure's and the reduced output set's methods (base classes of
:class:`~closedchain.control.actuator_loss.ActuatorFailure` and
:class:`~closedchain.control.actuator_loss.InternalSelection`, which document them), and
the reduced decoupling matrix Phi_R of :mod:`closedchain.control.actuator_loss`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from ..model.mechanism import Mechanism
from .outputs import ExtendedSystem

if TYPE_CHECKING:
    from .actuator_loss import ActuatorFailure


class _FailureChecks:
    """ActuatorFailure's checks against a mechanism and a chain's outputs; the fields are
    ActuatorFailure's."""

    # ActuatorFailure's fields, declared for the type checker
    time: float
    joint: str
    keep: tuple[str, ...] | None

    def joint_index(self, mechanism: Mechanism) -> int:
        """The dead joint's index in q (0-based).

        Parameters
        ----------
        mechanism : Mechanism

        Returns
        -------
        int

        Raises
        ------
        ParameterError
            The mechanism lacks the joint (names it and the joints it has).
        """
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
        (enough actuators left for the third-order outputs) and the run's ``duration``.

        Parameters
        ----------
        system : ExtendedSystem
        duration : float or None
            s; the failure must happen within it (None: not checked).

        Returns
        -------
        int
            The dead joint's index in q.

        Raises
        ------
        ParameterError
            With one line: a joint the mechanism lacks, a time at or after ``duration``,
            fewer actuators left than third-order outputs, or a ``keep`` that is not
            ``n_q - 1 - n_third`` distinct internal coordinates.
        """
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


class _SelectionRecord:
    """InternalSelection's cond and JSON record; the fields are InternalSelection's."""

    # InternalSelection's fields, declared for the type checker
    failure: ActuatorFailure
    kept: tuple[str, ...]
    dropped: tuple[str, ...]
    worst_cond: tuple[tuple[tuple[str, ...], float], ...]
    samples: int

    @property
    def cond(self) -> float:
        """The chosen subset's worst cond(Phi_R) over the design states."""
        return dict(self.worst_cond)[self.kept]

    def as_dict(self) -> dict:
        """JSON-ready: the failure, the kept and dropped coordinates, every subset's cond.

        Returns
        -------
        dict
            time_s, joint, mode, switch, chosen_by, kept_internal, dropped_internal,
            worst_cond_by_subset ("a+b" -> cond), design_samples.
        """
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
