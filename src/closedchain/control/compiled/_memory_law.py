"""The compiled law of a controller with a memory (:class:`~..augmented.AugmentedController`):
integral action and the estimators' linearization, from the formulas its numpy law
calls (:mod:`..integral`; :class:`~..adaptive.ParametricLinearization`'s and
:class:`~..inertial.InertialRegression`'s own graphs). The updates of the memory run in
the compiled step (:mod:`closedchain.simulation.compiled_step`)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...errors import ParameterError
from ._rewrite import optimize
from ._symbolic import gain_size, law_expressions, law_key, reference_size, symbolic_gains

__all__ = ["inertial_size", "integral_gain_size", "memory_law_function", "memory_size"]


def integral_gain_size(controller) -> int:
    """Entries of the integral action's runtime gains (4 per motion channel; 0 without).

    Parameters
    ----------
    controller : AugmentedController or TrajectoryForceController

    Returns
    -------
    int
        4 n_motion, or 0.
    """
    gains = getattr(controller, "integral_gains", None)
    return 0 if gains is None else int(np.size(gains))


def inertial_size(controller) -> int:
    """p: the inertial least squares' parameters (0 without it).

    Parameters
    ----------
    controller : AugmentedController or TrajectoryForceController

    Returns
    -------
    int
    """
    inertial = getattr(controller, "inertial", None)
    return 0 if inertial is None else int(inertial.functions[0].size1_in(1))


def memory_size(controller) -> tuple[int, int]:
    """(integral, adaptation): the law's memory input, ``[xi (n_motion), started,
    saturated]`` with integral action (n_motion + 2) and ``[phi_hat]`` with the mass
    estimator (1) or ``theta`` (p) with the inertial least squares (the clipped estimate
    the law linearizes with).

    Parameters
    ----------
    controller : AugmentedController or TrajectoryForceController

    Returns
    -------
    integral : int
        n_motion + 2, or 0 without integral action.
    adaptation : int
        1 (the mass estimator), p (the inertial least squares) or 0.
    """
    integral = integral_gain_size(controller) // 4
    return (
        integral + 2 if integral else 0,
        1 if getattr(controller, "parametric", None) is not None else inertial_size(controller),
    )


_LAWS: dict = {}


def memory_law_function(controller, *, simplify: bool = True) -> ca.Function:
    """``law(x (3 n_q), reference, gains, memory) -> (u (n_q), cond_phi, xi (n_motion),
    xi_b (n_motion), error (n_motion), z)`` of a controller with integral action and/or
    the mass estimator (:mod:`..adaptive`) or the inertial least squares
    (:mod:`..inertial`): ``gains`` = the outer loop's (:func:`~._symbolic.symbolic_gains`)
    then the integral action's four columns (k0, k1, k2, k3), each n_motion; ``memory`` =
    [xi, started, saturated at the previous sample] (integral action), then [phi_hat
    (1/kg)] or theta (p,: the clipped inertial estimate) (the estimate the law linearizes
    with); out the xi the law used, the bumpless xi_b (the "hold" anti-windup's reference,
    :mod:`..integral`), the motion channels' error e (the integrator's input) and the
    normal coordinates z at phi_hat with dz/dphi appended (the mass estimator's inputs;
    empty without it). Cached per :func:`~._symbolic.law_key` with runtime gains (the
    anti-windup rule and the estimator's options are compiled in).

    Parameters
    ----------
    controller : AugmentedController
        With integral action and/or an estimator.
    simplify : bool
        Rewrite the graph (:func:`~._rewrite.optimize`).

    Returns
    -------
    casadi.Function
        ``memory_law(x, reference, gains, memory) -> (u, cond_phi, xi, xi_b, error, z)``
        (above).

    Raises
    ------
    ParameterError
        A controller with neither integral action nor adaptation.
    """
    adaptation = getattr(controller, "adaptation", None)
    if getattr(controller, "integral", None) is None and adaptation is None:
        raise ParameterError("the compiled memory law needs integral action or [adaptation]")
    key = law_key(controller, runtime_gains=True)
    if key is not None and (key, simplify) in _LAWS:
        return _LAWS[key, simplify]
    function = _memory_law(controller)
    function = optimize(function) if simplify else function
    if key is not None:
        if len(_LAWS) >= 32:
            _LAWS.clear()
        _LAWS[key, simplify] = function
    return function


def _memory_law(controller) -> ca.Function:
    from ..integral import bumpless_integral, integral_in_use, integral_input
    from ..outputs import ChannelKind

    system = controller.system
    n3, ni, motion = len(system.third_order), len(system.internal), system.count(ChannelKind.MOTION)
    base = gain_size(controller)
    sizes = memory_size(controller)
    x = ca.SX.sym("x", controller.state_size)
    reference = ca.SX.sym("reference", reference_size(controller))
    gains = ca.SX.sym("gains", base + integral_gain_size(controller))
    memory = ca.SX.sym("memory", sum(sizes))
    channel = symbolic_gains(gains, n3, ni)
    used = {"xi": ca.SX(0, 1), "xi_b": ca.SX(0, 1)}
    v_motion, linearized, extra = None, None, ca.SX(0, 1)
    if sizes[0]:
        columns = [gains[base + j * motion : base + (j + 1) * motion] for j in range(4)]

        def v_motion(error, error_dot, error_ddot, dddot):
            e, e_dot, e_ddot = error[0:motion], error_dot[0:motion], error_ddot[0:motion]
            bumpless = bumpless_integral(
                channel.k0[0:motion], channel.k1[0:motion], channel.k2[0:motion], e, e_dot, e_ddot
            )
            used["xi_b"] = bumpless
            used["xi"] = integral_in_use(
                memory[0:motion],
                bumpless,
                started=memory[motion],
                saturated=memory[motion + 1],
                anti_windup=controller.integral.anti_windup,
            )
            return integral_input(columns, dddot[0:motion], e, e_dot, e_ddot, used["xi"])

    if sizes[1] and controller.parametric is not None:
        phi, drift, z, dz = controller.parametric.function(x, memory[sizes[0]])
        linearized, extra = (phi, drift, z), ca.vertcat(z, dz)
    elif sizes[1]:
        linearized = tuple(controller.inertial.functions[0](x, memory[sizes[0] :]))
    out = law_expressions(controller, x, reference, gains[0:base], v_motion=v_motion, linearized=linearized)
    return ca.Function(
        "memory_law",
        [x, reference, gains, memory],
        [out["u"], out["cond_phi"], used["xi"], used["xi_b"], out["error"][0:motion], extra],
        ["x", "reference", "gains", "memory"],
        ["u", "cond_phi", "xi", "xi_b", "error", "z"],
        {"cse": True},
    )
