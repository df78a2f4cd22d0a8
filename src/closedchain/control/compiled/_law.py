"""The public compiled classes: :class:`CompiledLaw` and :class:`CompiledController`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ...errors import SingularConfigurationError
from ..controller import ControlOutput, TrajectoryForceController
from ._codegen import Library, build_library
from ._symbolic import law_function, reference_size

__all__ = ["CompiledController", "CompiledLaw"]


@dataclass(frozen=True)
class CompiledLaw:
    """The compiled control law u(x, reference) of a :class:`TrajectoryForceController`.

    ``law(x, reference)`` returns u (n_q,) N m/s for x (3 n_q,) = [q, q_dot, tau] (rad,
    rad/s, N m) and reference = ``ChannelReference.vector()``: ``[y_d, y_d', y_d'', y_d''',
    t_d, t_d']``. It raises :class:`SingularConfigurationError` where the reference
    controller would (cond(Phi) >= its ``cond_limit``) and on a non-finite result.
    :meth:`evaluate` returns ``(u, cond_phi)`` unchecked (see the package docstring).

    backend: "auto", "c" or "vm" (see :func:`build_library`); flags: compiler flags.

    Parameters
    ----------
    controller : TrajectoryForceController
        The reference controller (its law is compiled; it decides at the slow path).
    backend : str
        "auto", "c" or "vm".
    flags : tuple of str, optional
        Compiler flags (default ``$CLOSEDCHAIN_CFLAGS`` or :data:`DEFAULT_FLAGS`).

    Attributes
    ----------
    function : casadi.Function
        The compiled ``law`` (``casadi.external``, or the SX function on the VM).
    library : Library
        The library holding it.
    """

    controller: TrajectoryForceController
    backend: str = "auto"
    flags: tuple[str, ...] | None = None
    function: ca.Function = field(init=False, repr=False, compare=False)
    library: Library = field(init=False, repr=False, compare=False)
    _fast: Callable = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        library = build_library([law_function(self.controller)], backend=self.backend, flags=self.flags)
        object.__setattr__(self, "library", library)
        object.__setattr__(self, "function", library.functions["law"])
        object.__setattr__(self, "_fast", library.fast["law"])

    @property
    def kind(self) -> str:
        """ "c-extension", "c" or "vm" (see :class:`Library`)."""
        return self.library.kind

    @property
    def reference_size(self) -> int:
        return reference_size(self.controller)

    def evaluate(self, x, reference) -> tuple[np.ndarray, float]:
        """(u (n_q,), cond_phi) without any check (inputs are not validated).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        reference : array_like, shape (reference_size,)
            ``ChannelReference.vector()`` (:func:`~._symbolic.reference_size`).

        Returns
        -------
        u : ndarray, shape (n_q,)
            Torque rates, N m/s.
        cond_phi : float
            ``||Phi||_F ||Phi^-1||_F`` (dimensionless).
        """
        return self._fast(x, reference)

    def __call__(self, x, reference) -> np.ndarray:
        """u (n_q,) N m/s; raises where the reference controller would (class docstring).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        reference : array_like, shape (reference_size,)
            ``ChannelReference.vector()`` (:func:`~._symbolic.reference_size`).

        Returns
        -------
        ndarray, shape (n_q,)
            Torque rates, N m/s.

        Raises
        ------
        SingularConfigurationError
            cond(Phi) at the controller's ``cond_limit`` (the reference's error) or a
            non-finite u.
        """
        u, cond_phi = self._fast(x, reference)
        if cond_phi < self.controller.cond_limit and np.all(np.isfinite(u)):
            return u
        x = np.asarray(x, dtype=float)
        phi, _, _ = self.controller.linearization.evaluate(x)
        self.controller.check_conditioning(0.0, x, phi)  # raises the reference's error
        if not np.all(np.isfinite(u)):
            raise SingularConfigurationError(f"compiled control law gave u = {u.tolist()}")
        return u


@dataclass(frozen=True)
class CompiledController:
    """Drop-in compiled twin of a :class:`TrajectoryForceController`: ``evaluate(t, x)``.

    The reference (trajectory, set-points) is sampled in Python at ``t`` by the reference
    controller's own generator; the law is compiled. Where the cheap conditioning bound
    flags a problem, the reference controller itself is evaluated, so errors (and their
    messages) are the reference's.

    Parameters
    ----------
    controller : TrajectoryForceController
        The reference controller.
    backend : str
        "auto", "c" or "vm" (:func:`build_library`).

    Attributes
    ----------
    law : CompiledLaw
        The compiled law of ``controller``.
    """

    controller: TrajectoryForceController
    backend: str = "auto"
    law: CompiledLaw = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "law", CompiledLaw(self.controller, self.backend))

    @classmethod
    def from_controller(
        cls, controller: TrajectoryForceController, *, backend: str = "auto"
    ) -> "CompiledController":
        """The compiled twin of ``controller``.

        Parameters
        ----------
        controller : TrajectoryForceController
        backend : str
            "auto", "c" or "vm".

        Returns
        -------
        CompiledController
        """
        return cls(controller, backend)

    @property
    def force_setpoint(self):
        return self.controller.force_setpoint

    @property
    def internal_forces(self):
        return self.controller.internal_forces

    def evaluate(self, t: float, x) -> ControlOutput:
        """The :class:`~closedchain.control.Controller` protocol, for :func:`closedchain.simulate`.

        ``condition_number`` is the bound ``||Phi||_F ||Phi^-1||_F`` (between cond_2(Phi)
        and n cond_2(Phi)); v and z are not reported.

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ControlOutput
            u (n_q,) N m/s, the condition bound, the sampled reference and set-point.

        Raises
        ------
        SingularConfigurationError
            Where the reference controller raises it (its own errors likewise), or a
            non-finite u.
        """
        reference = self.controller.reference.sample(t)
        u, cond_phi = self.law.evaluate(x, reference.vector())
        if not (cond_phi < self.controller.cond_limit and np.all(np.isfinite(u))):
            self.controller.evaluate(t, x)  # raises the reference's error
            if not np.all(np.isfinite(u)):
                raise SingularConfigurationError(f"t = {t:.6g} s: compiled law gave u = {u.tolist()}")
        return ControlOutput(
            reference.sample,
            reference.internal[0],
            u=u,
            condition_number=cond_phi,
            outputs_desired=reference.third,
        )

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (n_q,) N m/s at time t (s) and state x (3 n_q,).

        Parameters
        ----------
        t : float
            s.
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q,)
            N m/s.
        """
        return self.evaluate(t, x).u  # type: ignore[return-value]  # u is set (not torque)
