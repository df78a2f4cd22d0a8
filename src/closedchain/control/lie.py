"""Input-output linearization of a control-affine system, derived symbolically.

For ``x_dot = f(x) + g(x) u`` with outputs ``y = h(x)`` (Isidori; paper Section
III), this module computes with CasADi's algorithmic differentiation:

* the Lie derivatives ``L_f^k h_i`` (paper, after eq. (10)),
* the relative degrees ``rho_i = min{s : L_g L_f^(s-1) h_i != 0}`` (eq. (11)),
* the decoupling matrix ``Phi`` with rows ``L_g L_f^(rho_i-1) h_i`` (eq. (12)),
* the drift ``b`` with entries ``L_f^rho_i h_i`` so that ``y_i^(rho_i) = b_i + Phi_i u``,
* the normal coordinates ``z = T(x)`` (eq. (17)).

Nothing here knows about arms or forces; any model that can be written as
CasADi expressions can be linearized by :func:`io_linearize`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

__all__ = ["IOLinearization", "io_linearize", "lie_derivative"]


def lie_derivative(scalar: ca.SX, vector_field: ca.SX, x: ca.SX) -> ca.SX:
    """Lie derivative L_v s = (d s / d x) v (paper, Section III).

    A forward-mode directional derivative (``casadi.jtimes``): the same values as the
    full Jacobian times ``v`` in about half the operations of the generated code.

    Parameters
    ----------
    scalar : casadi.SX, shape (k, 1)
        s: a scalar or a column.
    vector_field : casadi.SX, shape (n, 1)
        v.
    x : casadi.SX, shape (n, 1)
        The state symbol.

    Returns
    -------
    casadi.SX, shape (k, 1)
    """
    return ca.jtimes(scalar, x, vector_field)


@dataclass(frozen=True)
class IOLinearization:
    """Symbolic result of :func:`io_linearize` (CasADi SX expressions of ``x``).

    Attributes
    ----------
    x : casadi.SX, shape (n, 1)
        The state symbol.
    relative_degrees : tuple of int, shape (m,)
        rho_i per output, eq. (11).
    Phi : casadi.SX, shape (m, m)
        Decoupling matrix, eq. (12).
    drift : casadi.SX, shape (m, 1)
        L_f^rho_i h_i, the terms that alpha cancels, eq. (15).
    normal_coordinates : casadi.SX, shape (n_z, 1)
        T(x), n_z = sum rho_i: h_i, L_f h_i, ..., L_f^(rho_i-1) h_i for each output in
        turn, eq. (17).
    """

    x: ca.SX
    relative_degrees: tuple[int, ...]
    Phi: ca.SX
    drift: ca.SX
    normal_coordinates: ca.SX


def io_linearize(f: ca.SX, g: ca.SX, h: ca.SX, x: ca.SX) -> IOLinearization:
    """Derive relative degrees, decoupling matrix and drift for x' = f + g u, y = h.

    A Lie derivative ``L_g L_f^k h_i`` counts as
    non-zero when, after removing explicit zeros (``casadi.sparsify``), an
    entry remains: a structural test, exact for the polynomial/trigonometric
    models here since CasADi folds ``0 * e`` to 0 while building the graph.

    Parameters
    ----------
    f : casadi.SX, shape (n, 1)
        Drift vector field, an expression of ``x``.
    g : casadi.SX, shape (n, m)
        Input vector fields.
    h : casadi.SX, shape (m, 1)
        Outputs.
    x : casadi.SX, shape (n, 1)
        The state symbol.

    Returns
    -------
    IOLinearization

    Raises
    ------
    ValueError
        Mis-shaped f or g, or an output with no finite relative degree (<= n).
    """
    n, m = x.shape[0], h.shape[0]
    if f.shape != (n, 1) or g.shape[0] != n or g.shape[1] != m:
        raise ValueError(f"f must be ({n}, 1) and g ({n}, {m}); got {f.shape} and {g.shape}")
    degrees, phi_rows, drift_rows, coordinates = [], [], [], []
    for i in range(m):
        current = h[i]
        for rho in range(1, n + 1):
            coordinates.append(current)
            decoupling_row = ca.jacobian(current, x) @ g  # L_g, one row per input
            next_derivative = lie_derivative(current, f, x)
            if ca.sparsify(decoupling_row).nnz() > 0:
                degrees.append(rho)
                phi_rows.append(decoupling_row)
                drift_rows.append(next_derivative)
                break
            current = next_derivative
        else:
            raise ValueError(f"output {i} has no relative degree <= {n}")
    return IOLinearization(
        x=x,
        relative_degrees=tuple(degrees),
        Phi=ca.vertcat(*phi_rows),
        drift=ca.vertcat(*drift_rows),
        normal_coordinates=ca.vertcat(*coordinates),
    )
