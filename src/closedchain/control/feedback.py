"""Input-output linearizing feedback of the extended chain (Yun & Kumar 1991, Section III).

The Lie derivatives of :class:`~.outputs.ExtendedSystem`'s outputs are *derived* by
:func:`.lie.io_linearize` from the model's own dynamics (through CasADi), never typed
in. The feedback ``u = alpha(x) + beta(x) v`` (eq. (14)) with ``Phi alpha = -b``
(eq. (15)) and ``Phi beta = I`` (eq. (16)) makes every third-order output satisfy
``y''' = v_i`` and every internal-force output ``t' = v_i``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .._checks import as_vector
from ..model._numeric import FastFunction
from ..errors import ParameterError
from .lie import IOLinearization, io_linearize
from .outputs import ChannelKind, ExtendedSystem

if TYPE_CHECKING:  # imported where it is used (__post_init__)
    from .outputs3d import ExtendedSystem3D

__all__ = ["EXPECTED_DEGREES", "LinearizingFeedback", "NormalLayout"]

#: Relative degree each kind of output must have for the outer loop of Section IV.B.
EXPECTED_DEGREES = {ChannelKind.MOTION: 3, ChannelKind.SELF_MOTION: 3, ChannelKind.INTERNAL: 1}


@dataclass(frozen=True)
class NormalLayout:
    """Where each output and its derivatives sit in the normal coordinates z (eq. (17)).

    Attributes
    ----------
    third : ndarray of int, shape (n_third, 3)
        Indices of y, y', y'' of the third-order channels (motion, then self-motion).
    internal : ndarray of int, shape (n_int,)
        Indices of the internal-force channels.
    """

    third: np.ndarray
    internal: np.ndarray


@dataclass(frozen=True)
class LinearizingFeedback:
    """Decoupling matrix and linearizing feedback of the controller's nominal model.

    Every method takes a numeric state ``x`` (3 n_q,) = [q, q_dot, tau] (rad, rad/s, N m)
    and raises ShapeError for another size.

    Parameters
    ----------
    system : ExtendedSystem or ExtendedSystem3D
        The outputs and dynamics (:class:`~.outputs3d.ExtendedSystem3D` for 3-D chains; a
        Mechanism is wrapped in an ExtendedSystem).

    Raises
    ------
    ParameterError
        An output's derived relative degree is not the one its kind needs (3 for motion
        and self-motion, 1 for internal forces).
    """

    system: ExtendedSystem | ExtendedSystem3D
    symbolic: IOLinearization = field(init=False, repr=False, compare=False)
    layout: NormalLayout = field(init=False, repr=False, compare=False)
    _evaluate: FastFunction = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        from .outputs3d import ExtendedSystem3D

        system = (
            self.system
            if isinstance(self.system, (ExtendedSystem, ExtendedSystem3D))
            else ExtendedSystem(self.system)
        )
        object.__setattr__(self, "system", system)
        x = ca.SX.sym("x", system.layout.size)
        derived = io_linearize(*system.dynamics(x), x)
        for channel, degree in zip(system.channels, derived.relative_degrees):
            if degree != EXPECTED_DEGREES[channel.kind]:
                raise ParameterError(
                    f"output {channel.name} ({channel.kind.value}) has relative degree {degree}; "
                    f"the controller needs {EXPECTED_DEGREES[channel.kind]} (relative degrees "
                    f"{dict(zip((c.name for c in system.channels), derived.relative_degrees))})"
                )
        starts = np.cumsum([0, *derived.relative_degrees])[:-1]
        third = [starts[i] + np.arange(3) for i in system.third_order]
        object.__setattr__(
            self,
            "layout",
            NormalLayout(np.array(third, dtype=int).reshape(-1, 3), starts[system.internal].astype(int)),
        )
        evaluate = ca.Function(
            "linearization",
            [x],
            [derived.Phi, derived.drift, derived.normal_coordinates],
            ["x"],
            ["Phi", "drift", "z"],
            {"cse": True},
        )
        object.__setattr__(self, "symbolic", derived)
        object.__setattr__(self, "_evaluate", FastFunction(evaluate))

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """Relative degree of each output in channel order (eq. (11))."""
        return self.symbolic.relative_degrees

    @property
    def state_size(self) -> int:
        """Size of x: 3 n_q."""
        return self.system.layout.size

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Phi, b and z at a state, in one call.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        Phi : ndarray, shape (n_q, n_q)
            Decoupling matrix, eq. (13).
        drift : ndarray, shape (n_q,)
            b, eq. (15).
        z : ndarray, shape (n_z,)
            Normal coordinates T(x), eq. (17); n_z the sum of the relative degrees.
        """
        x = as_vector(x, self.state_size, "x")
        phi, drift, z = self._evaluate(x)
        return np.atleast_2d(phi), np.atleast_1d(drift), np.atleast_1d(z)

    def Phi(self, x) -> np.ndarray:
        """Decoupling matrix Phi, eq. (13); [A; D] for the paper's five-bar.

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q, n_q)
        """
        return self.evaluate(x)[0]

    def drift(self, x) -> np.ndarray:
        """b: L_f^rho_i h_i, the right side of eq. (15) (sign flipped).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q,)
        """
        return self.evaluate(x)[1]

    def normal_coordinates(self, x) -> np.ndarray:
        """Normal coordinates z = T(x), eq. (17).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_z,)
            n_z: the sum of the relative degrees.
        """
        return self.evaluate(x)[2]

    def alpha(self, x) -> np.ndarray:
        """alpha(x): Phi alpha = -b, eq. (15).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q,)
            N m/s.
        """
        phi, drift, _ = self.evaluate(x)
        return -np.linalg.solve(phi, drift)

    def beta(self, x) -> np.ndarray:
        """beta(x): Phi beta = I, eq. (16).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.

        Returns
        -------
        ndarray, shape (n_q, n_q)
        """
        return np.linalg.inv(self.Phi(x))

    def control(self, x, v) -> np.ndarray:
        """The feedback u = alpha(x) + beta(x) v = Phi^-1 (v - b), eq. (14).

        Parameters
        ----------
        x : array_like, shape (3 n_q,)
            [q, q_dot, tau]: rad, rad/s, N m.
        v : array_like, shape (n_q,)
            The new inputs (y_i''' and t' of the channels).

        Returns
        -------
        ndarray, shape (n_q,)
            u, N m/s.
        """
        phi, drift, _ = self.evaluate(x)
        return np.linalg.solve(phi, as_vector(v, len(drift), "v") - drift)
