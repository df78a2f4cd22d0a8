"""Frictional contacts in a scenario: the ``[friction]`` table, the pre-run check of the
online squeeze along the desired path, and the friction margins of a run.

``[friction]`` declares one point contact per grasp (normal in the object frame pointing
into the object, ``mu``, ``crush_limit`` N) and the set-point mode: ``"online"`` (the
force channels follow the least squeeze of :class:`~closedchain.control.friction.
FrictionSetpoint`, solved at every control sample) or ``"constant"`` (the controller
keeps ``[controller] force_setpoint``; the contacts are only measured). ``margin`` (N) is
the friction margin the online squeeze keeps, ``mu f_n - |f_t| >= margin``.

A run's margins are measured on the *plant's* grasp wrenches (its ``wrenches``: what the
reduced model's constrained dynamics, MuJoCo's constraint rows or Pinocchio's constraint
forces report), with each normal turned by the plant's object angle
(:func:`friction_report`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.friction import FrictionSetpoint
from ..errors import ParameterError
from ..model.contact import Contact, check_contacts, contact_normal, friction_margin
from ..model.mechanism import Mechanism

__all__ = [
    "FRICTION_SETPOINTS",
    "FrictionReport",
    "FrictionSpec",
    "check_friction_path",
    "friction_document",
    "friction_metrics",
    "friction_report",
    "friction_spec",
    "infeasible_samples",
]

#: How the internal-force set-point is chosen when contacts are declared.
FRICTION_SETPOINTS = ("online", "constant")


@dataclass(frozen=True)
class FrictionSpec:
    """A scenario's ``[friction]`` table.

    Attributes
    ----------
    contacts : tuple of Contact
        One :class:`~closedchain.model.contact.Contact` per grasp.
    setpoint : str
        "online" | "constant" (module docstring).
    margin : float
        N, kept by the online squeeze.

    Raises
    ------
    ParameterError
        Another set-point mode.
    """

    contacts: tuple
    setpoint: str = "online"
    margin: float = 0.5

    def __post_init__(self):
        if self.setpoint not in FRICTION_SETPOINTS:
            raise ParameterError(
                f"[friction] setpoint = {self.setpoint!r}: expected one of "
                f"{', '.join(map(repr, FRICTION_SETPOINTS))}"
            )
        object.__setattr__(self, "contacts", tuple(self.contacts))

    def setpoint_for(self, model: Mechanism, trajectory, definition) -> FrictionSetpoint:
        """The online set-point for the controller's ``model``, task and internal basis.

        Parameters
        ----------
        model : Mechanism
            The controller's nominal model.
        trajectory : Trajectory
            The desired object motion.
        definition : str or InternalForces
            The internal coordinates' definition.

        Returns
        -------
        FrictionSetpoint
        """
        return FrictionSetpoint(model, trajectory, self.contacts, definition, self.margin)


def friction_spec(table, mechanism: Mechanism) -> FrictionSpec | None:
    """The :class:`FrictionSpec` of a validated ``[friction]`` table (schema.FrictionFile)
    for ``mechanism`` (one contact per grasp, checked), or None without one.

    Parameters
    ----------
    table : FrictionFile or None
        The validated table.
    mechanism : Mechanism

    Returns
    -------
    FrictionSpec or None

    Raises
    ------
    ParameterError
        Contacts that do not match the grasps (:func:`~closedchain.model.contact.check_contacts`).
    """
    if table is None:
        return None
    contacts = tuple(Contact(c.grasp, tuple(c.normal), c.mu, c.crush_limit) for c in table.contact)
    return FrictionSpec(check_contacts(mechanism, contacts), table.setpoint, table.margin)


def friction_document(spec: FrictionSpec) -> dict:
    """The ``[friction]`` table of ``spec`` (TOML-ready; :func:`friction_spec` reads it).

    Parameters
    ----------
    spec : FrictionSpec

    Returns
    -------
    dict
        setpoint, margin (N), contact (grasp, normal, mu, crush_limit N).
    """
    return {
        "setpoint": spec.setpoint,
        "margin": spec.margin,
        "contact": [
            {"grasp": c.grasp, "normal": list(c.normal), "mu": c.mu, "crush_limit": c.crush_limit}
            for c in spec.contacts
        ],
    }


def infeasible_samples(setpoint: FrictionSetpoint, times) -> tuple:
    """((t s, contact name, violation N), ...) at every time of ``times`` where no squeeze
    keeps the contacts in their cones and under their crush limits (one entry per contact
    violated at that sample).

    Parameters
    ----------
    setpoint : FrictionSetpoint
    times : array_like, shape (k,)
        s.

    Returns
    -------
    tuple of (float, str, float)
        (t s, contact name, violation N) entries.
    """
    flags = []
    for t in np.asarray(times, dtype=float):
        solution = setpoint.solve(float(t))
        if not solution.feasible:
            flags += [
                (float(t), c.grasp, float(v))
                for c, v in zip(setpoint.contacts, solution.violation)
                if v > 0.0
            ]
    return tuple(flags)


def check_friction_path(setpoint: FrictionSetpoint, times) -> None:
    """Raise ParameterError (one line: the time, the contact, which limit, by how much) at
    the first sample of ``times`` where the online squeeze is infeasible.

    Parameters
    ----------
    setpoint : FrictionSetpoint
    times : array_like, shape (k,)
        s.

    Raises
    ------
    ParameterError
        At the first infeasible sample.
    """
    for t in np.asarray(times, dtype=float):
        solution = setpoint.solve(float(t))
        if solution.feasible:
            continue
        tolerance = 1e-3 * float(solution.violation.max())
        which = []
        for contact, slack in zip(setpoint.contacts, solution.slack):  # type: ignore[arg-type]
            if slack[:-1].max() > tolerance:
                which.append(
                    f"contact {contact.grasp!r} inside its friction cone (mu = "
                    f"{contact.mu:g}, margin {setpoint.margin:g} N)"
                )
            if slack[-1] > tolerance:
                which.append(f"contact {contact.grasp!r} below its crush limit ({contact.crush_limit:g} N)")
        raise ParameterError(
            f"[friction] desired path at t = {t:.6g} s: no squeeze keeps {' and '.join(which)} "
            f"(least violation {solution.violation.max():.3g} N); slow the motion, raise mu or "
            "crush_limit, or lower the margin"
        )


@dataclass(frozen=True)
class FrictionReport:
    """Friction margins of a run, on the plant's grasp wrenches (n samples, n_contacts).

    Attributes
    ----------
    time : ndarray, shape (n,)
        s.
    margin : ndarray, shape (n, n_contacts)
        mu f_n - |f_t|, N, positive inside the cone.
    normal_force : ndarray, shape (n, n_contacts)
        f_n, N.
    crush_margin : ndarray, shape (n, n_contacts)
        crush_limit - f_n, N.
    moment : ndarray, shape (n, n_contacts)
        The grasp's moment, N m (0 for pins; a point contact transmits none).
    contacts : tuple of str
        The contacts' names.
    infeasible : tuple of (float, str, float)
        (t s, contact, violation N) samples where the online squeeze had no feasible
        solution (empty for a constant set-point).
    """

    time: np.ndarray
    margin: np.ndarray
    normal_force: np.ndarray
    crush_margin: np.ndarray
    moment: np.ndarray
    contacts: tuple
    infeasible: tuple = ()

    def metrics(self) -> dict:
        """JSON-ready summary: per contact the minimum friction margin (N) and when, the
        largest normal force (N); the infeasible samples.

        Returns
        -------
        dict
            ``contacts`` (per contact), ``min_friction_margin_N``, ``infeasible``.
        """
        rows = {}
        for k, name in enumerate(self.contacts):
            worst = int(np.argmin(self.margin[:, k])) if len(self.time) else 0
            rows[name] = {
                "min_friction_margin_N": float(self.margin[worst, k]) if len(self.time) else None,
                "min_friction_margin_time_s": float(self.time[worst]) if len(self.time) else None,
                "max_normal_force_N": float(self.normal_force[:, k].max()) if len(self.time) else None,
                "max_abs_moment_Nm": float(np.abs(self.moment[:, k]).max()) if len(self.time) else None,
            }
        return {
            "contacts": rows,
            "min_friction_margin_N": float(self.margin.min()) if self.margin.size else None,
            "infeasible": [{"time_s": t, "contact": c, "violation_N": v} for t, c, v in self.infeasible],
        }


def friction_report(
    result, mechanism: Mechanism, spec: FrictionSpec, *, setpoint: FrictionSetpoint | None = None
) -> FrictionReport:
    """The friction margins of ``result`` (a SimulationResult of the plant ``mechanism``)
    at every sample, with the online ``setpoint``'s infeasible samples (None: none).

    Parameters
    ----------
    result : SimulationResult
        The run (its ``pose`` and ``grasp_wrench``).
    mechanism : Mechanism
        The plant's.
    spec : FrictionSpec
    setpoint : FrictionSetpoint, optional

    Returns
    -------
    FrictionReport
    """
    contacts = check_contacts(mechanism, spec.contacts)
    n = len(result.time)
    margin, normal_force, crush, moment = (np.zeros((n, len(contacts))) for _ in range(4))
    for k, contact in enumerate(contacts):
        wrench = result.grasp_wrench(k)
        normals = np.array(
            [contact_normal(mechanism, contact, pose) for pose in result.pose], dtype=float
        ).reshape(n, 2)
        margin[:, k] = friction_margin(wrench[:, 0:2], normals, contact.mu)
        normal_force[:, k] = np.sum(wrench[:, 0:2] * normals, axis=1)
        crush[:, k] = contact.crush_limit - normal_force[:, k]
        if wrench.shape[1] > 2:
            moment[:, k] = wrench[:, 2]
    flags = infeasible_samples(setpoint, result.time) if setpoint is not None else ()
    return FrictionReport(
        np.asarray(result.time), margin, normal_force, crush, moment, tuple(c.grasp for c in contacts), flags
    )


def friction_metrics(result, mechanism: Mechanism, spec: FrictionSpec, force_setpoint) -> dict:
    """``metrics.json``'s ``friction`` of a run (:meth:`FrictionReport.metrics`), with the
    infeasible samples of its set-point where that is the online squeeze.

    Parameters
    ----------
    result : SimulationResult
    mechanism : Mechanism
        The plant's.
    spec : FrictionSpec
    force_setpoint : callable
        The controller's set-point (a FrictionSetpoint or a constant one).

    Returns
    -------
    dict
    """
    online = force_setpoint if isinstance(force_setpoint, FrictionSetpoint) else None
    return friction_report(result, mechanism, spec, setpoint=online).metrics()
