"""The online squeeze: the least internal force that keeps every contact from slipping or
crushing, solved as a QP at every control sample, with its rate.

The object wrench the desired motion needs now (the controller's nominal model: the
object's Newton-Euler terms :func:`~closedchain.model.planar.object_terms`) is
``g = M_o(p) p'' + h_o(p, p')`` (pose size; N, N m), from the trajectory's pose,
velocity and acceleration. Every grasp wrench that gives it is
``w(t) = W_g g + N t`` (:func:`~closedchain.model.internal.wrench_map`): W_g g is the
particular solution with zero internal coordinates and N t the internal (squeezing)
wrench of coordinates t in the controller's basis (``virtual_linkage``: member tensions,
N, negative = squeeze, and each rigid grasp's own moment, N m; ``paper``: differences of
consecutive grasp wrenches). The set-point t_d solves

    min_t   |w(t)|^2 = |W_g g + N t|^2               (N^2; strictly convex: N injective)
    s.t.    (+-tau_k - mu_k n_k) . f_k(t) <= -margin  (Coulomb cone of contact k, exact)
            n_k . f_k(t) <= crush_limit_k              (crush limit)
            m_k(t) = 0   for every rigid grasp         (a point contact transmits no moment)

with f_k, m_k the force and moment rows of w(t) at grasp k and n_k, tau_k its normal
and tangent in the world frame at the desired pose (:mod:`closedchain.model.contact`).
"Smallest squeeze" is this least-squares one: |w|^2 splits into the part fixed by g and
|internal part|^2, so it is the internal wrench of least 2-norm that the cones, the crush
limits and the zero moments admit (without constraints: none). Rigid grasps are kept (the
shipped box's 3-R arms) and their moments constrained to zero, rather than pin grasps,
so that the contact is a point contact *because the controller's moment channels hold the
moment at its set-point 0*; with pins there is nothing to constrain.

The rate ``t_d'`` the force channels need (their loop is first order in t) comes from
the sensitivity of the QP solution along the path: every QP datum is a function of the
pose jet, differentiated in time by forward-mode AD (``jtimes`` with ``(p', p'', p''')``:
the jerk enters here), and the KKT system of the active constraints, differentiated,

    [P  A^T] [t' ]   [-q' - P' t - A'^T lambda]
    [A  0  ] [lam'] = [ b' - A' t              ]

gives t' at the cost of one small linear solve (a central difference along the path would
cost two more QPs per sample). Where the active set is degenerate (more active rows than
unknowns: a symmetric grasp at rest has both contacts on their margins) the multipliers
are not unique and the rate is one-sided: there, and only there, it is the forward
difference over :data:`DIFFERENCE_STEP` (one more QP). At an instant where the active set
changes the rate jumps.

When no t satisfies the constraints (the request is infeasible) the sample is re-solved
with a slack per inequality row (weight :data:`SLACK_WEIGHT`): the least-violation
squeeze, flagged in :class:`SqueezeSolution` with the contacts whose rows it violates.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._checks import has_methods, non_negative
from ..errors import MissingDependencyError, ParameterError
from ..model._numeric import FastFunction
from ..model._ops import ops_for
from ..model.contact import check_contacts, cone_rows, contact_normal, friction_margin, planar_tangents
from ..model.internal import check_internal_definition, grasp_offsets, wrench_map
from ..model.mechanism import GraspKind, Mechanism
from ..model.planar import object_terms
from ..trajectories import Trajectory
from ._squeeze_qp import SLACK_WEIGHT, _least_violation, _qpsolvers, kkt_rate

__all__ = ["FrictionSetpoint", "SLACK_WEIGHT", "SqueezeSolution", "squeeze_data_function"]

#: Step (s) of the forward difference that gives the rate where the active set is
#: degenerate (e.g. both contacts of a symmetric grasp at rest on their margins).
DIFFERENCE_STEP = 1e-6
#: Solutions kept per set-point (about 1 kB each).
CACHE_SIZE = 8192
_MATRICES = ("P", "dP", "G", "dG", "A", "dA", "N", "normals")


@dataclass(frozen=True)
class SqueezeSolution:
    """The set-point at one sample.

    Attributes
    ----------
    time : float
        The sample's time, s.
    internal : ndarray, shape (n_int,)
        t_d, N [N m].
    rate : ndarray, shape (n_int,)
        t_d', N/s [N m/s].
    feasible : bool
        A squeeze satisfying every constraint exists.
    violation : ndarray, shape (n_contacts,)
        How far the least-violation squeeze exceeds each contact's cone or crush rows, N
        (0 where feasible).
    forces : ndarray, shape (n_contacts, 2)
        The contact forces the set-point gives for the desired motion (world frame), N.
    normals : ndarray, shape (n_contacts, 2)
        Their unit normals (dimensionless).
    margin : ndarray, shape (n_contacts,)
        mu f_n - |f_t| of those forces, N.
    solve_time : float
        The solver's call, s.
    slack : ndarray, shape (n_contacts, rows), or None
        The least-violation squeeze's excess on each contact's rows, N (friction rows,
        then the crush row; None where feasible).
    """

    time: float
    internal: np.ndarray
    rate: np.ndarray
    feasible: bool
    violation: np.ndarray
    forces: np.ndarray
    normals: np.ndarray
    margin: np.ndarray
    solve_time: float = 0.0
    slack: np.ndarray | None = None


@functools.lru_cache(maxsize=16)
def squeeze_data_function(mechanism: Mechanism, definition, contacts: tuple, margin: float) -> ca.Function:
    """``data(jet (4 pose size)) -> (P, q, G, h, A, b, a, N, normals)`` and the time
    derivatives of the first six (``dP, dq, dG, dh, dA, db``) along the jet: the QP of the
    module docstring in qpsolvers' form (min 1/2 t^T P t + q^T t, G t <= h, A t = b; A has
    one row per rigid grasp, none for pins), the particular wrench a = W_g g (n_c,), the
    internal basis N (n_c, n_int) and the world normals (2, n_contacts)."""
    size = mechanism.object.pose_size
    jet = ca.SX.sym("jet", 4 * size)
    ops = ops_for(jet)
    pose, rate, accel = ([jet[k * size + i] for i in range(size)] for k in range(3))
    mass_matrix, bias = object_terms(mechanism.object, pose, rate, mechanism.gravity, ops)
    wrench = ca.vertcat(
        *[sum((mass_matrix[i][j] * accel[j] for j in range(size)), bias[i]) for i in range(size)]
    )
    w_g, basis = wrench_map(mechanism, definition, pose)
    a = w_g @ wrench
    rows_g, rows_h, rows_a, rows_b, normals = [], [], [], [], []
    for contact, start, grasp in zip(contacts, grasp_offsets(mechanism), mechanism.grasps):
        normal = contact_normal(mechanism, contact, pose)
        normals.append(ca.vertcat(*normal))
        c_rows, c_bounds = cone_rows(normal, planar_tangents(normal), contact.mu, contact.crush_limit, margin)
        c_matrix = ca.vertcat(*[ca.horzcat(*row) for row in c_rows])
        rows_g.append(c_matrix @ basis[start : start + 2, :])
        rows_h.append(ca.vertcat(*c_bounds) - c_matrix @ a[start : start + 2])
        if grasp.kind is GraspKind.RIGID:
            rows_a.append(basis[start + 2, :])
            rows_b.append(-a[start + 2])
    p_matrix = 2.0 * basis.T @ basis
    values = [p_matrix, 2.0 * basis.T @ a, ca.vertcat(*rows_g), ca.vertcat(*rows_h)]
    if rows_a:
        values += [ca.vertcat(*rows_a), ca.vertcat(*rows_b)]
    rates = ca.vertcat(jet[size:], ca.SX.zeros(size))
    derivatives = [ca.jtimes(value, jet, rates) for value in values]
    names = ["P", "q", "G", "h", "A", "b"][: len(values)]
    return ca.Function(
        "squeeze_data",
        [jet],
        [*values, a, basis, ca.horzcat(*normals), *derivatives],
        ["jet"],
        [*names, "a", "N", "normals", *("d" + n for n in names)],
        {"cse": True},
    )


@dataclass(frozen=True)
class FrictionSetpoint:
    """The online internal-force set-point: ``setpoint(t) -> (t_d, t_d')`` (n_int,) each,
    the least squeeze that keeps every contact in its cone and under its crush limit for
    the motion ``trajectory`` needs at t (module docstring).

    Attributes
    ----------
    model : Mechanism
        The controller's nominal model (its object mass, inertia and gravity give the
        needed wrench).
    trajectory : Trajectory
        The desired object motion (``sample(t)``, t in s).
    contacts : tuple of Contact
        One :class:`~closedchain.model.contact.Contact` per grasp (normal, mu, crush
        limit N).
    internal_forces : str
        The internal coordinates' definition (the controller's).
    margin : float
        The friction margin required (mu f_n - |f_t| >= margin), N.
    solver : str
        A qpsolvers back-end.

    Raises
    ------
    ParameterError
        ``model`` not a Mechanism, a trajectory without ``sample``, bad contacts, an
        internal definition that does not apply, a negative margin.
    MissingDependencyError
        qpsolvers, or the named solver, is not installed.
    """

    model: Mechanism
    trajectory: Trajectory
    contacts: tuple
    internal_forces: str = "virtual_linkage"
    margin: float = 0.5
    solver: str = "quadprog"
    _data: FastFunction = field(init=False, repr=False, compare=False)
    _cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)
    _force_rows: np.ndarray = field(init=False, repr=False, compare=False)
    _mu: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.model, Mechanism):
            raise ParameterError(f"model = {self.model!r}: expected a Mechanism")
        has_methods(self.trajectory, ("sample",), "trajectory", "a trajectory (sample(t))")
        object.__setattr__(self, "contacts", check_contacts(self.model, self.contacts))
        object.__setattr__(
            self, "internal_forces", check_internal_definition(self.model, self.internal_forces)
        )
        object.__setattr__(self, "margin", non_negative(self.margin, "friction margin", "N"))
        qpsolvers = _qpsolvers()
        if self.solver not in qpsolvers.available_solvers:
            raise MissingDependencyError(
                f"solver = {self.solver!r} is not installed for qpsolvers (available: "
                f"{', '.join(qpsolvers.available_solvers) or 'none'})"
            )
        object.__setattr__(self, "_force_rows", np.array([[s, s + 1] for s in grasp_offsets(self.model)]))
        object.__setattr__(self, "_mu", np.array([c.mu for c in self.contacts]))
        object.__setattr__(
            self,
            "_data",
            FastFunction(squeeze_data_function(self.model, self.internal_forces, self.contacts, self.margin)),
        )

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(t_d, t_d') at time t.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        internal : ndarray, shape (n_int,)
            t_d, N [N m].
        rate : ndarray, shape (n_int,)
            t_d', N/s [N m/s].
        """
        solution = self.solve(t)
        return solution.internal, solution.rate

    def data(self, t: float) -> dict:
        """The QP data at time t by name (see :func:`squeeze_data_function`).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        dict of str to ndarray
            P, q, G, h, A, b, a, N, normals (and their time derivatives), each reshaped to
            its matrix shape (N^2 and N units, see :func:`squeeze_data_function`).
        """
        size = self.model.object.pose_size
        jet = self.trajectory.sample(t).pose_jet(size).ravel()
        function = self._data.function
        return {
            name: np.reshape(value, function.size_out(i) if name in _MATRICES else -1, order="F")
            for i, (name, value) in enumerate(zip(function.name_out(), self._data(jet)))
        }

    def solve(self, t: float, *, cached: bool = True) -> SqueezeSolution:
        """The set-point at time t (s) with its feasibility and the contact forces it gives
        (a pure function of t: the last :data:`CACHE_SIZE` solutions are kept, so the
        pre-run check, the run and its report solve each sample once; ``cached=False``
        solves afresh).

        Parameters
        ----------
        t : float
            s.
        cached : bool
            Use (and fill) the cache of solutions.

        Returns
        -------
        SqueezeSolution

        Raises
        ------
        ParameterError
            The grasp moments cannot all be zero for this chain (the least-violation
            re-solve finds no solution).
        """
        key = float(t)
        if not cached:
            return self._solve(key)
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            hit = self._cache[key] = self._solve(key)
        return hit

    def _solve(self, t: float, *, differences: bool = True) -> SqueezeSolution:
        qpsolvers = _qpsolvers()
        data = self.data(t)
        problem = qpsolvers.Problem(data["P"], data["q"], data["G"], data["h"], data.get("A"), data.get("b"))
        start = time.perf_counter()
        solution = qpsolvers.solve_problem(problem, solver=self.solver)
        elapsed = time.perf_counter() - start
        violation, slack = np.zeros(len(self.contacts)), None
        feasible = bool(solution.found)
        if feasible:
            x = solution.x
            rate = kkt_rate(data, x, solution.z, solution.y if "A" in data else np.zeros(0))
        else:
            x, rate, slack = _least_violation(data, qpsolvers, self.solver)
            slack = slack.reshape(len(self.contacts), -1)
            violation = slack.max(axis=1)
        if rate is None:  # degenerate active set: forward difference
            rate = (
                np.zeros_like(x)
                if not differences
                else (self._solve(t + DIFFERENCE_STEP, differences=False).internal - x) / DIFFERENCE_STEP
            )
        forces = (data["a"] + data["N"] @ x)[self._force_rows]
        normals = data["normals"].T
        return SqueezeSolution(
            float(t),
            x,
            rate,
            feasible,
            violation,
            forces,
            normals,
            friction_margin(forces, normals, self._mu),
            elapsed,
            slack,
        )
