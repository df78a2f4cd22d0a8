"""One compared quantity of the 3-D validation (private: :mod:`.study3d` is the API and
re-exports :class:`Check` and :data:`UNITS`).

A :class:`Check` is a row of ``agreement3d.csv``: the scenario, what is compared, the
quantity (its name ends in its unit: m, rad, N, N m), the measured value, its bound and
how the bound is made, and the verdict ``within``, ``exceeds`` or ``n/a``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__: list[str] = []

UNITS = {"m": "m", "rad": "rad", "N": "N", "Nm": "N m"}


@dataclass(frozen=True)
class Check:
    """One compared quantity: scenario, compared ("mujoco vs reduced", "mujoco vs
    pinocchio", or a plant for its own closure), quantity (its name ends in its unit),
    value (None: not defined), bound (same unit), bound_text (how it is made).

    Attributes
    ----------
    scenario : str
        The scenario's name.
    compared : str
        ``"mujoco vs reduced"``, ``"mujoco vs pinocchio"``, or a plant for its own closure.
    quantity : str
        Its name ends in its unit (``_m``, ``_rad``, ``_N``, ``_Nm``).
    value : float, optional
        The largest difference over the common samples (None: not defined).
    bound : float
        Same unit.
    bound_text : str
        How the bound is made (:meth:`Bound.text`).
    """

    scenario: str
    compared: str
    quantity: str
    value: float | None
    bound: float
    bound_text: str

    @property
    def unit(self) -> str:
        return UNITS[self.quantity.rsplit("_", 1)[1]]

    @property
    def verdict(self) -> str:
        if self.value is None:
            return "n/a"
        return "within" if self.value <= self.bound else "exceeds"

    def row(self) -> dict:
        """The check as a CSV/JSON row (the columns of ``agreement3d.csv``).

        Returns
        -------
        dict
            scenario, compared, quantity, unit, value, bound, bound_rule, verdict.
        """
        return {
            "scenario": self.scenario,
            "compared": self.compared,
            "quantity": self.quantity,
            "unit": self.unit,
            "value": self.value,
            "bound": self.bound,
            "bound_rule": self.bound_text,
            "verdict": self.verdict,
        }
