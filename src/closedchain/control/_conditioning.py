"""Diagnosis of an ill-conditioned decoupling matrix (private:
:mod:`closedchain.control.controller` is the API).

The outputs that lose rank (:func:`rank_loss`) and the note naming a mis-scaled object
mass as the cause (:class:`_MassNote`, a base class of
:class:`~closedchain.control.controller.TrajectoryForceController` whose fields it reads:
``cond_limit``, ``system``), both for the one-line error of its conditioning check.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from .._checks import mass_scale_note
from .feedback import LinearizingFeedback
from .outputs import ExtendedSystem


def rank_loss(matrix, names) -> list[str]:
    """The outputs that lose rank in a matrix whose rows are outputs.

    Those whose share of the left singular vector of the smallest singular value exceeds
    1/sqrt(2 n).

    Parameters
    ----------
    matrix : array_like, shape (n, n)
    names : sequence of str, shape (n,)
        The outputs' names.

    Returns
    -------
    list of str
        All of them for a non-finite matrix.
    """
    matrix = np.asarray(matrix, dtype=float)
    if not np.all(np.isfinite(matrix)):
        return list(names)
    left, _, _ = np.linalg.svd(matrix)
    weights = np.abs(left[:, -1])
    return [name for name, w in zip(names, weights) if w > 1.0 / np.sqrt(2 * len(names))]


class _MassNote:
    """The object mass as the cause of an ill-conditioned Phi; the fields are
    TrajectoryForceController's."""

    # TrajectoryForceController's field and property, declared for the type checker
    cond_limit: float

    if TYPE_CHECKING:

        @property
        def system(self) -> ExtendedSystem: ...

    def mass_note(self, x, *, name: str = "object_mass") -> str | None:
        """The model's object mass named as the cause of an ill-conditioned Phi, if it is.

        When the same state with a mass that balances the motion and force rows is fine
        (:func:`~closedchain._checks.mass_scale_note`). Derives the linearization at that
        mass: for error messages only.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        name : str
            How the mass is named.

        Returns
        -------
        str or None
            The note; None when the geometry is the cause.
        """
        system = self.system
        mechanism = system.mechanism
        rows = list(system.third_order) + list(system.internal)
        x = np.asarray(x, dtype=float)

        def phi_at(mass):
            model = dataclasses.replace(mechanism, object=dataclasses.replace(mechanism.object, mass=mass))
            phi = LinearizingFeedback(ExtendedSystem(model, system.motion, system.internal_forces)).Phi(x)
            return phi[rows]

        motion = len(system.third_order)
        return mass_scale_note(
            phi_at,
            float(mechanism.object.mass),
            self.cond_limit,
            name,
            split=(motion, motion + len(system.internal)),
        )
