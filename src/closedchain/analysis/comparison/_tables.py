"""The comparison's results and the report's tables (private: :mod:`.study` is the API).

:class:`Comparison` holds every case's result and answers the report's questions (one
case's row, the stability criterion of :mod:`.study`'s docstring, the period x delay
stability map); the criterion's limits live here with it, and :mod:`.study` re-exports
them all. Units: kg, m, N, s.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import MissingRunError

if TYPE_CHECKING:
    from .study import CaseResult

__all__: list[str] = []

NOMINAL_MASS = 10.0  # kg: the paper's scenarios' nominal mass
TRACKING_LIMIT = 0.05  # m, after 0.5 s
FORCE_LIMIT = 1.0  # N, after 0.5 s


@dataclass(frozen=True)
class Comparison:
    """All case results, with the tables the report needs; ``extras``: the figures' own
    runs by name (:mod:`.extras`: the friction margins, the actuator loss), empty unless
    :func:`~.study.run_comparison` was asked for them.

    Attributes
    ----------
    results : list of CaseResult
        In the cases' order.
    extras : dict
        Name -> :class:`~.extras.FrictionRun` or :class:`~..scenario.ScenarioRun`
        (:data:`~.extras.EXTRA_RUNS`' names).
    """

    results: list[CaseResult]
    extras: dict = dataclasses.field(default_factory=dict)

    def find(
        self,
        controller: str,
        path: str,
        *,
        plant_mass=NOMINAL_MASS,
        control_period=1e-3,
        input_delay=0.0,
        plant="reduced",
    ) -> CaseResult:
        """The result of one case, by its controller, path and condition.

        Parameters
        ----------
        controller, path : str
            A key of :data:`~.study.CONTROLLERS` and of :func:`~.study.paths`.
        plant_mass : float
            kg.
        control_period, input_delay : float
            s (matched to rounding: :func:`math.isclose`).
        plant : str
            "reduced" or "mujoco".

        Returns
        -------
        CaseResult

        Raises
        ------
        MissingRunError
            No such case among the results (a KeyError too).
        """
        for r in self.results:
            c = r.case
            if (
                (c.controller, c.path, c.plant) == (controller, path, plant)
                and math.isclose(c.plant_mass, plant_mass)
                and math.isclose(c.control_period, control_period)
                and math.isclose(c.input_delay, input_delay)
            ):
                return r
        raise MissingRunError(
            f"no run of {controller!r} on the {path} at {plant_mass:g} kg, period "
            f"{1e3 * control_period:g} ms, delay {1e3 * input_delay:g} ms, {plant} plant among the "
            f"{len(self.results)} results"
        )

    def stable(self, result: CaseResult) -> bool:
        """The stability criterion of :mod:`.study`'s docstring.

        Parameters
        ----------
        result : CaseResult
            One of :attr:`results`.

        Returns
        -------
        bool
            Completed, tracking error after 0.5 s below :data:`TRACKING_LIMIT` and force
            error after 0.5 s below the same controller's nominal one + :data:`FORCE_LIMIT`.

        Raises
        ------
        MissingRunError
            The controller's nominal case on the path is not among the results.
        """
        try:
            nominal = self.find(result.case.controller, result.case.path).metrics
        except MissingRunError as missing:
            raise MissingRunError(
                f"{missing}: the nominal run the stability criterion compares with"
            ) from None
        m = result.metrics
        if m["status"] not in ("success", "out_of_tolerance") or m["tracking_max_after_0.5s_m"] is None:
            return False
        return bool(
            m["tracking_max_after_0.5s_m"] < TRACKING_LIMIT
            and m["force_error_max_after_0.5s_N"] < nominal["force_error_max_after_0.5s_N"] + FORCE_LIMIT
        )

    @property
    def controllers(self) -> list[str]:
        return list(dict.fromkeys(r.case.controller for r in self.results))

    def rows(self) -> list[dict]:
        """comparison.csv: one row per controller x path x condition.

        Returns
        -------
        list of dict
            Each case's metrics (SI units, the keys' suffixes) and ``stable``.

        Raises
        ------
        MissingRunError
            A case whose nominal run (:meth:`stable`) is not among the results.
        """
        return [{**r.metrics, "stable": self.stable(r)} for r in self.results]

    def _axes(self, controller: str) -> tuple[list[float], list[float]]:
        """The periods and delays (s, increasing) run on the circle at the nominal mass."""
        cases = [
            r.case
            for r in self.results
            if r.case.controller == controller
            and r.case.path == "circle"
            and r.case.plant_mass == NOMINAL_MASS
        ]
        return sorted({c.control_period for c in cases}), sorted({c.input_delay for c in cases})

    def stability(self, controller: str) -> tuple[list[float], list[float], np.ndarray]:
        """(periods, delays, stable[period, delay]) on the circle; nominal included.

        Parameters
        ----------
        controller : str

        Returns
        -------
        periods : list of float
            The control periods run on the circle at the nominal mass, increasing, s.
        delays : list of float
            The input delays, increasing, s.
        stable : ndarray, shape (n_periods, n_delays)
            bool, :meth:`stable` per cell (False where the cell was not run: :meth:`ran`).

        Raises
        ------
        MissingRunError
            Cells were run but the controller's nominal circle run (which the criterion
            compares with) was not.
        """
        periods, delays = self._axes(controller)
        grid = np.zeros((len(periods), len(delays)), bool)
        for i, p in enumerate(periods):
            for j, d in enumerate(delays):
                try:
                    result = self.find(controller, "circle", control_period=p, input_delay=d)
                except MissingRunError:  # a cell not run: ran() says so
                    continue
                grid[i, j] = self.stable(result)
        return periods, delays, grid

    def ran(self, controller: str) -> np.ndarray:
        """ran[period, delay] on :meth:`stability`'s grid: whether that cell was run (the
        remedies run only two lines of it; a cell not run is not "unstable").

        Parameters
        ----------
        controller : str

        Returns
        -------
        ndarray, shape (n_periods, n_delays)
            bool.
        """
        periods, delays = self._axes(controller)
        run = {
            (round(r.case.control_period, 9), round(r.case.input_delay, 9))
            for r in self.results
            if r.case.controller == controller
            and r.case.path == "circle"
            and r.case.plant_mass == NOMINAL_MASS
        }
        return np.array(
            [[(round(p, 9), round(d, 9)) in run for d in delays] for p in periods], dtype=bool
        ).reshape(len(periods), len(delays))

    def largest_stable(self, controller: str) -> tuple[float | None, float | None]:
        """(largest period stable with no delay, largest delay stable at 1 ms), s.

        Parameters
        ----------
        controller : str

        Returns
        -------
        period, delay : float or None
            s; None where no cell of that line is stable (both None where nothing ran on the
            circle).

        Raises
        ------
        MissingRunError
            The map has no zero-delay column or no 1 ms row (periods matched to rounding,
            :func:`math.isclose`; delays within 1e-12 s of zero); :meth:`stability`'s.
        """
        periods, delays, grid = self.stability(controller)
        if not periods:  # nothing run on the circle (a report's line of "-")
            return None, None
        zero = [j for j, d in enumerate(delays) if math.isclose(d, 0.0, abs_tol=1e-12)]  # << any delay run
        one_ms = [i for i, p in enumerate(periods) if math.isclose(p, 1e-3)]  # as find() matches
        missing = [
            line for line, found in (("no zero-delay column", zero), ("no 1 ms row", one_ms)) if not found
        ]
        if missing:
            raise MissingRunError(
                f"controller {controller!r}: its stability map on the circle has {' and '.join(missing)} "
                f"(periods {', '.join(f'{1e3 * p:g}' for p in periods)} ms; delays "
                f"{', '.join(f'{1e3 * d:g}' for d in delays)} ms)"
            )
        no_delay = [p for i, p in enumerate(periods) if grid[i, zero].any()]
        at_1ms = [d for j, d in enumerate(delays) if grid[one_ms, j].any()]
        return (max(no_delay) if no_delay else None, max(at_1ms) if at_1ms else None)
