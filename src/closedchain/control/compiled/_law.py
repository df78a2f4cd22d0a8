"""The public compiled classes: :class:`CompiledLaw` and :class:`CompiledController`."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ..._checks import as_vector
from ...errors import SingularConfigurationError
from ...model import FiveBar
from ..controller import (DEFAULT_COND_LIMIT, ConstantForce, ControlOutput,
                          TrajectoryForceController)
from ..linearizing import STATE_SIZE, LinearizingFeedback
from ..outer_loop import OuterLoop
from ._codegen import Library, build_library
from ._symbolic import REFERENCE_SIZE, law_function


def _reference_vector(sample) -> np.ndarray:
    return np.concatenate([sample.position, sample.velocity, sample.acceleration, sample.jerk])


@dataclass(frozen=True)
class CompiledLaw:
    """The compiled control law u(x, reference, force) of the controller's nominal ``model``.

    ``law(x, reference, force)`` returns u (4,) N m/s for x (8,) (rad, rad/s,
    N m), reference (8,) = [p_d, v_d, a_d, j_d] and force (4,) = [F_d, dF_d/dt];
    it raises :class:`SingularConfigurationError` where the reference
    controller would (cond(Phi) >= ``cond_limit``, also for the desired
    left-arm Jacobian) and on a non-finite result. :meth:`evaluate` returns
    ``(u, cond_phi, cond_gamma)`` unchecked (see the package docstring).

    backend: "auto", "c" or "vm" (see :func:`build_library`); flags: compiler flags.
    """

    model: FiveBar
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    cond_limit: float = DEFAULT_COND_LIMIT
    backend: str = "auto"
    flags: tuple[str, ...] | None = None
    function: ca.Function = field(init=False, repr=False, compare=False)
    library: Library = field(init=False, repr=False, compare=False)
    _fast: Callable = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        function = law_function(self.model, self.outer_loop)
        library = build_library([function], backend=self.backend, flags=self.flags)
        object.__setattr__(self, "library", library)
        object.__setattr__(self, "function", library.functions["law"])
        object.__setattr__(self, "_fast", library.fast["law"])

    @property
    def kind(self) -> str:
        """"c-extension", "c" or "vm" (see :class:`Library`)."""
        return self.library.kind

    def evaluate(self, x, reference, force) -> tuple[np.ndarray, float, float]:
        """(u (4,), cond_phi, cond_gamma) without any check (inputs are not validated)."""
        return self._fast(x, reference, force)

    def __call__(self, x, reference, force) -> np.ndarray:
        """u (4,) N m/s; raises where the reference controller would (see the class docstring)."""
        u, cond_phi, cond_gamma = self._fast(x, reference, force)
        limit = self.cond_limit
        if cond_phi < limit and cond_gamma < limit:
            return u
        return self._slow_check(x, reference, u, cond_phi, cond_gamma)

    def _slow_check(self, x, reference, u, cond_phi, cond_gamma) -> np.ndarray:
        """The reference's decision where the cheap bounds do not settle it."""
        x = as_vector(x, STATE_SIZE, "x")
        reference = as_vector(reference, REFERENCE_SIZE, "reference")
        phi = _linearization(self.model).Phi(x)
        cond = float(np.linalg.cond(phi))
        if not cond < self.cond_limit:
            raise SingularConfigurationError(
                f"decoupling matrix Phi is singular at theta_L = ({x[0]:.6g}, {x[1]:.6g}) rad: "
                f"cond(Phi) = {cond:.3g} > limit {self.cond_limit:.3g} (an arm is stretched "
                "or folded)")
        self.model.left_arm.inverse_kinematics_derivatives(   # raises like the reference
            reference[0:2], reference[2:4], reference[4:6], reference[6:8],
            cond_limit=self.cond_limit)
        if not np.all(np.isfinite(u)):
            raise SingularConfigurationError(f"compiled control law gave u = {u.tolist()}")
        return u


@functools.lru_cache(maxsize=16)
def _linearization(model: FiveBar) -> LinearizingFeedback:
    return LinearizingFeedback(model)


@dataclass(frozen=True)
class CompiledController:
    """Drop-in compiled twin of :class:`TrajectoryForceController`: ``controller(t, x)``, ``evaluate``.

    The trajectory and force set-point are sampled in Python at ``t``; the law
    is compiled. Where the cheap conditioning bounds flag a problem the
    reference controller itself is evaluated, so errors (and their messages)
    are the reference's. Build from a controller with :meth:`from_controller`.
    """

    model: FiveBar
    trajectory: object
    outer_loop: OuterLoop = field(default_factory=OuterLoop)
    force_setpoint: Callable = field(default_factory=ConstantForce)
    cond_limit: float = DEFAULT_COND_LIMIT
    backend: str = "auto"
    law: CompiledLaw = field(init=False, repr=False, compare=False)
    reference_controller: TrajectoryForceController = field(init=False, repr=False,
                                                            compare=False)

    def __post_init__(self):
        object.__setattr__(self, "law", CompiledLaw(self.model, self.outer_loop,
                                                    self.cond_limit, self.backend))
        object.__setattr__(self, "reference_controller", TrajectoryForceController(
            self.model, self.trajectory, self.outer_loop, self.force_setpoint,
            self.cond_limit))

    @classmethod
    def from_controller(cls, controller: TrajectoryForceController, *,
                        backend: str = "auto") -> "CompiledController":
        return cls(controller.model, controller.trajectory, controller.outer_loop,
                   controller.force_setpoint, controller.cond_limit, backend)

    def inputs(self, t: float) -> tuple[np.ndarray, np.ndarray, object, np.ndarray]:
        """(reference (8,), force (4,), the trajectory sample, F_d (2,)) at time ``t`` (s)."""
        sample = self.trajectory.sample(t)
        force_d, force_d_dot = (np.asarray(f, dtype=float) for f in self.force_setpoint(t))
        return (_reference_vector(sample), np.concatenate([force_d, force_d_dot]), sample,
                force_d)

    def _checked(self, t: float, x, reference, force) -> tuple[np.ndarray, float]:
        u, cond_phi, cond_gamma = self.law.evaluate(x, reference, force)
        if not (cond_phi < self.cond_limit and cond_gamma < self.cond_limit):
            self.reference_controller.evaluate(t, x)     # raises the reference's error
            if not np.all(np.isfinite(u)):
                raise SingularConfigurationError(
                    f"t = {t:.6g} s: compiled law gave u = {u.tolist()}")
        return u, cond_phi

    def evaluate(self, t: float, x) -> ControlOutput:
        """The :class:`~closedchain.control.Controller` protocol, for :func:`closedchain.simulate`.

        ``condition_number`` is the bound ``||Phi||_F ||Phi^-1||_F`` (between
        cond_2(Phi) and 4 cond_2(Phi)); v, z and theta_desired are not reported.
        """
        reference, force, sample, force_d = self.inputs(t)
        u, cond_phi = self._checked(t, x, reference, force)
        return ControlOutput(sample, force_d, u=u, condition_number=cond_phi)

    def __call__(self, t: float, x) -> np.ndarray:
        """Torque rates u (4,) N m/s at time t (s) and state x (8,)."""
        reference, force, _, _ = self.inputs(t)
        return self._checked(t, x, reference, force)[0]
