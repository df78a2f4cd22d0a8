"""The control law's CasADi SX graph (see :mod:`closedchain.control.compiled`).

Built from the controller's own symbolic linearization (:class:`~..feedback.
LinearizingFeedback`: Phi, drift and normal coordinates derived by :func:`..lie.
io_linearize` from the model), its channel gains and the same outer-loop formula
(:func:`..outer_loop.outer_inputs`), so nothing is written twice.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ParameterError
from ...model._linalg import frobenius_condition, householder_solve
from ...model._ops import wrap_angle as _wrap_angle
from ..outer_loop import ChannelGains, outer_inputs
from ._rewrite import optimize

__all__ = [
    "gain_size",
    "law_expressions",
    "law_function",
    "law_key",
    "reference_size",
    "symbolic_gains",
    "wrap_angle",
]


def reference_size(controller) -> int:
    """Entries of the law's reference input ``[y_d, y_d', y_d'', y_d''', t_d, t_d']``:
    4 per third-order channel, 2 per internal channel.

    Parameters
    ----------
    controller : TrajectoryForceController
        Its system's third-order and internal channels.

    Returns
    -------
    int
        4 n_third + 2 n_int.
    """
    system = controller.system
    return 4 * len(system.third_order) + 2 * len(system.internal)


def wrap_angle(angle: ca.SX) -> ca.SX:
    """``(angle + pi) % (2 pi) - pi`` with numpy's floating ``%`` (fmod, then sign fix):
    :func:`closedchain.model._ops.wrap_angle` on a symbol.

    Parameters
    ----------
    angle : casadi.SX
        rad.

    Returns
    -------
    casadi.SX
        The angle in [-pi, pi), rad, of angle's shape.
    """
    return _wrap_angle(angle)


def symbolic_gains(gains: ca.SX, third: int, internal: int) -> ChannelGains:
    """The outer loop's :class:`~..outer_loop.ChannelGains` as slices of a runtime gain
    vector ``[k0, k1, k2 (third each), k_F (internal)]`` (1/s^3, 1/s^2, 1/s, 1/s).

    Parameters
    ----------
    gains : casadi.SX, shape (3 third + internal, 1)
        The runtime gain vector.
    third : int
        n_third, the third-order channels.
    internal : int
        n_int, the internal channels.

    Returns
    -------
    ChannelGains
        k0, k1, k2 (n_third, 1) and k_F (n_int, 1), slices of ``gains``.
    """
    k0, k1, k2 = (gains[k * third : (k + 1) * third] for k in range(3))
    # SX slices where the numpy law has arrays: the outer loop's formula is the same on both
    return ChannelGains(k0, k1, k2, gains[3 * third : 3 * third + internal])  # type: ignore[arg-type]


def law_expressions(
    controller,
    x: ca.SX,
    reference: ca.SX,
    gains: ca.SX | None = None,
    *,
    v_motion=None,
    linearized: tuple | None = None,
) -> dict:
    """The controller at the symbolic state x (3 n_q, 1) and reference (reference_size, 1):
    u (n_q, 1) by Householder QR of Phi, v, z and ``cond_phi = ||Phi||_F ||Phi^-1||_F``
    (between cond_2(Phi) and n cond_2(Phi)). ``gains``: the outer loop's gains as a runtime
    vector (:func:`symbolic_gains`; default the controller's, compiled in). ``v_motion``:
    ``v_motion(error, error_dot, error_ddot, reference_dddot) -> v`` of the motion
    channels, replacing the paper's there (the integral action's law); the result then
    also holds ``error`` (n_third,), the wrapped e. ``linearized``: (Phi, drift, z) at x
    in place of the controller's own (the mass estimator's, at its estimate).

    Parameters
    ----------
    controller : TrajectoryForceController
        Its linearization, channels and (default) gains.
    x : casadi.SX, shape (3 n_q, 1)
        [q, q_dot, tau]: rad, rad/s, N m.
    reference : casadi.SX, shape (reference_size, 1)
        ``[y_d, y_d', y_d'', y_d''', t_d, t_d']`` (:func:`reference_size`).
    gains : casadi.SX, shape (3 n_third + n_int, 1), optional
        Runtime gains (:func:`symbolic_gains`); None: the controller's.
    v_motion : callable, optional
        ``v_motion(error, error_dot, error_ddot, reference_dddot) -> v`` of the motion
        channels.
    linearized : tuple of casadi.SX, optional
        (Phi (n_q, n_q), drift (n_q, 1), z) in place of the controller's.

    Returns
    -------
    dict of str to casadi.SX
        "u" (n_q, 1) N m/s, "v" (n_q, 1), "z" (the normal coordinates), "cond_phi" (1, 1)
        and "error" (n_third, 1) (m, rad).
    """
    linearization, system = controller.linearization, controller.system
    symbolic = linearization.symbolic
    phi, drift, z = (
        linearized
        if linearized is not None
        else ca.Function(
            "linearization", [symbolic.x], [symbolic.Phi, symbolic.drift, symbolic.normal_coordinates]
        )(x)
    )
    third, internal = system.third_order, system.internal
    n3, ni = len(third), len(internal)
    rows = [reference[k * n3 : (k + 1) * n3] for k in range(4)]
    t_d, t_d_dot = reference[4 * n3 : 4 * n3 + ni], reference[4 * n3 + ni : 4 * n3 + 2 * ni]
    layout = linearization.layout
    y = [ca.vertcat(*[z[int(i)] for i in layout.third[:, k]]) for k in range(3)]
    error = rows[0] - y[0]
    angular = [system.channels[i].angular for i in third]
    error = ca.vertcat(*[wrap_angle(error[k]) if angular[k] else error[k] for k in range(n3)])
    forces = ca.vertcat(*[z[int(i)] for i in layout.internal])
    channel_gains = controller.gains if gains is None else symbolic_gains(gains, n3, ni)
    v_third, v_force = outer_inputs(
        channel_gains, error, rows[1] - y[1], rows[2] - y[2], rows[3], forces, t_d, t_d_dot
    )
    if v_motion is not None:
        motion = v_motion(error, rows[1] - y[1], rows[2] - y[2], rows[3])
        v_third = ca.vertcat(motion, v_third[motion.shape[0] :])
    v: list = [None] * (n3 + ni)  # every slot filled below (third and internal channels)
    for k, i in enumerate(third):
        v[i] = v_third[k]
    for k, i in enumerate(internal):
        v[i] = v_force[k]
    v = ca.vertcat(*v)
    u, r = householder_solve(phi, v - drift)
    return {"u": u, "v": v, "z": z, "cond_phi": frobenius_condition(r), "error": error}


def law_key(controller, *, runtime_gains: bool = False):
    """What the law's graph depends on (the controller's kind, model, outputs and outer loop:
    planar motion and internal definition, 3-D self-motion joints and chart reference; not
    its task, which enters through the reference input, nor with ``runtime_gains`` its
    outer loop), or None if that is not hashable.
    Controllers of equal keys have the same law: built once per process.

    Parameters
    ----------
    controller : TrajectoryForceController
    runtime_gains : bool
        Leave the outer loop out (its gains a runtime input).

    Returns
    -------
    tuple or None
        (kind name, model, outer loop or None, motion, internal forces, self-motion,
        orientation reference, integral, adaptation); None where not hashable.
    """
    loop = None if runtime_gains else controller.outer_loop
    key = (
        type(controller).__name__,
        controller.model,
        loop,
        *(
            getattr(controller, name, None)
            for name in (
                "motion",
                "internal_forces",
                "self_motion",
                "orientation_reference",
                "integral",
                "adaptation",
            )
        ),
    )
    try:
        hash(key)
    except TypeError:
        return None
    return key


_LAWS: dict = {}


def gain_size(controller) -> int:
    """Entries of the law's runtime gain vector: 3 per third-order channel, 1 per internal.

    Parameters
    ----------
    controller : TrajectoryForceController
        Its system's third-order and internal channels.

    Returns
    -------
    int
        3 n_third + n_int.
    """
    system = controller.system
    return 3 * len(system.third_order) + len(system.internal)


def law_function(
    controller, *, simplify: bool = True, name: str = "law", runtime_gains: bool = False
) -> ca.Function:
    """``law(x (3 n_q), reference) -> (u (n_q), cond_phi)`` as a CasADi SX function
    (``runtime_gains``: ``law(x, reference, gains)``, the outer loop's gains an input,
    :func:`symbolic_gains`, so that one graph serves every gain design);
    ``simplify=False`` skips :func:`~._rewrite.optimize` (CSE only). Cached per
    :func:`law_key`. A controller with a memory (integral action, mass adaptation) is
    refused with one line: this law is a function of the state alone (the compiled step
    carries the memory: :func:`~._memory_law.memory_law_function`).

    Parameters
    ----------
    controller : TrajectoryForceController
    simplify : bool
        Rewrite the graph (:func:`~._rewrite.optimize`).
    name : str
        The function's name (the generated C symbol).
    runtime_gains : bool
        The outer loop's gains a third input (3 n_third + n_int, :func:`gain_size`).

    Returns
    -------
    casadi.Function
        ``name(x (3 n_q), reference (reference_size)[, gains]) -> (u (n_q) N m/s,
        cond_phi (1))``.

    Raises
    ------
    ParameterError
        A controller with integral action or adaptation.
    """
    if (
        getattr(controller, "integral", None) is not None
        or getattr(controller, "adaptation", None) is not None
    ):
        raise ParameterError(
            "integral action / [adaptation]: the compiled law (u of the state "
            "alone) carries no controller state; run these controllers with "
            "simulate_compiled or simulate"
        )
    key = law_key(controller, runtime_gains=runtime_gains)
    if key is not None and (key, simplify, name, runtime_gains) in _LAWS:
        return _LAWS[key, simplify, name, runtime_gains]
    function = _law_function(controller, simplify, name, runtime_gains)
    if key is not None:
        if len(_LAWS) >= 32:
            _LAWS.clear()
        _LAWS[key, simplify, name, runtime_gains] = function
    return function


def _law_function(controller, simplify: bool, name: str, runtime_gains: bool) -> ca.Function:
    x = ca.SX.sym("x", controller.state_size)
    reference = ca.SX.sym("reference", reference_size(controller))
    gains = ca.SX.sym("gains", gain_size(controller)) if runtime_gains else None
    out = law_expressions(controller, x, reference, gains)
    inputs, names = ([x, reference], ["x", "reference"])
    if gains is not None:
        inputs, names = inputs + [gains], names + ["gains"]
    function = ca.Function(name, inputs, [out["u"], out["cond_phi"]], names, ["u", "cond_phi"], {"cse": True})
    return optimize(function) if simplify else function
