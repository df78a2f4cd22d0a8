"""The compiled reduced law of a :class:`~..actuator_loss.FailoverController` after its
switch: the base controller's own linearization and outer loop
(:func:`~._symbolic.law_expressions`: its v) and the reduced solve of
:func:`~..actuator_loss.reduced_rate`, on CasADi symbols. The compiled closed loop runs
it from the failure sample on (:mod:`closedchain.simulation.compiled_loop`)."""

from __future__ import annotations

import casadi as ca

from ...errors import ParameterError
from ...model._linalg import frobenius_condition, householder_solve
from ._rewrite import optimize
from ._symbolic import gain_size, law_expressions, law_key, reference_size

__all__ = ["failover_key", "failover_law_function"]


def failover_key(failover):
    """What the reduced law depends on: the base law's key (runtime gains), the failure and
    the reduced output set; None if that is not hashable.

    Parameters
    ----------
    failover : FailoverController
        Its base controller, failure and reduced selection.

    Returns
    -------
    tuple or None
        (base law key, failure, selected rows, selected columns), or None.
    """
    base = law_key(failover.controller, runtime_gains=True)
    selection = failover.selection
    key = (base, failover.failure, selection.rows, selection.columns)
    try:
        hash(key)
    except TypeError:
        return None
    return None if base is None else key


_LAWS: dict = {}


def failover_law_function(failover, *, simplify: bool = True) -> ca.Function:
    """``law(x (3 n_q), reference, gains) -> (u (n_q), cond_phi)``: the reduced law of
    ``failover`` (a switching FailoverController; u zero at the dead joint, N m/s;
    ``cond_phi`` = ``||Phi_R||_F ||Phi_R^-1||_F``, the bound the compiled loop's checks
    read), with the outer loop's gains a runtime input
    (:func:`~._symbolic.symbolic_gains`). Cached per :func:`failover_key`.

    Parameters
    ----------
    failover : FailoverController
        A switching one (``failure.switch``).
    simplify : bool
        Rewrite the graph (:func:`~._rewrite.optimize`).

    Returns
    -------
    casadi.Function
        ``failover_law(x (3 n_q), reference (reference_size), gains (3 n_third + n_int))
        -> (u (n_q) N m/s, cond_phi (1))``.

    Raises
    ------
    ParameterError
        A failure that does not switch, or a base controller with integral action or
        adaptation.
    """
    from ..actuator_loss import reduced_rate

    if not failover.failure.switch:
        raise ParameterError(
            "failover_law_function: a failure with switch = false keeps the "
            "full law; expected a switching FailoverController"
        )
    base = failover.controller
    if getattr(base, "integral", None) is not None or getattr(base, "adaptation", None) is not None:
        raise ParameterError(
            "[actuator_failure] with integral action or [adaptation]: the "
            "compiled loop switches the paper's law only; run it with simulate"
        )
    key = failover_key(failover)
    if key is not None and (key, simplify) in _LAWS:
        return _LAWS[key, simplify]
    x = ca.SX.sym("x", base.state_size)
    reference = ca.SX.sym("reference", reference_size(base))
    gains = ca.SX.sym("gains", gain_size(base))
    symbolic = base.linearization.symbolic
    phi, drift, z = ca.Function(
        "linearization", [symbolic.x], [symbolic.Phi, symbolic.drift, symbolic.normal_coordinates]
    )(x)
    v = law_expressions(base, x, reference, gains, linearized=(phi, drift, z))["v"]
    u = reduced_rate(phi, drift, v, failover.selection)
    rows, columns = failover.selection.rows, failover.selection.columns
    reduced = ca.vertcat(*[ca.horzcat(*[phi[int(i), int(j)] for j in columns]) for i in rows])
    _, r = householder_solve(reduced, ca.SX.zeros(len(rows)))  # its R: the solve's own
    function = ca.Function(
        "failover_law",
        [x, reference, gains],
        [u, frobenius_condition(r)],
        ["x", "reference", "gains"],
        ["u", "cond_phi"],
        {"cse": True},
    )
    function = optimize(function) if simplify else function
    if key is not None:
        if len(_LAWS) >= 32:
            _LAWS.clear()
        _LAWS[key, simplify] = function
    return function
