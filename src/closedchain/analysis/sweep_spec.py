"""Sweep files: the ``[sweep]`` table of distributions, and per-run sampling.

See :mod:`.sweep` for the file format and the sampling rule.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..control.outputs import ExtendedSystem
from ._sweep_spec import _parse_sweep, _rigid
from .config import read_toml
from .scenario import Scenario

__all__ = [
    "DEFAULT_CHUNK",
    "Distribution",
    "METRICS",
    "PERCENTILES",
    "RunParameters",
    "SweepSpec",
    "columns",
    "load_sweep",
    "parameter_columns",
    "parse_sweep",
    "sample_run",
]

#: The per-run metrics of sweep.csv, with their meaning (SI units).
_METRIC_COLUMNS = {
    "tracking_rms_after_0.5s_m": "RMS of |p - p_d| over t >= 0.5 s (m)",
    "tracking_max_after_0.5s_m": "max of |p - p_d| over t >= 0.5 s (m)",
    "force_error_max_after_0.1s_N": "max of |t - t_d| (internal coordinates) over t >= 0.1 s (N)",
    "peak_torque_Nm": "max over joints and samples of |tau| (N m)",
}


def _pose_names(scenario: Scenario) -> list[tuple[str, str]]:
    return [("x", "m"), ("y", "m"), ("angle", "rad")][: scenario.mechanism.object.pose_size]


@functools.lru_cache(maxsize=16)
def _internal_columns(scenario: Scenario) -> list[tuple[str, str]]:
    system = ExtendedSystem(
        scenario.controller_model(),
        scenario.motion,  # type: ignore[arg-type]
        scenario.internal_forces,
    )  # its channels: no linearization
    return [
        (f"force_setpoint_{c.name}_{c.unit.replace(' ', '')}", c.unit)
        for c in system.channels
        if c.kind.value == "internal"
    ]


def parameter_columns(scenario: Scenario) -> tuple[str, ...]:
    """The sampled parameters of a row (the columns a ``[sweep]`` table can vary; the
    object's inertia for a rigid object only).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    tuple of str
        Column names, each ending in its SI unit.
    """
    pose = [f"initial_{name}_{unit}" for name, unit in _pose_names(scenario)]
    inertia = ("object_inertia_kg_m2",) if _rigid(scenario) else ()
    return (
        "object_mass_kg",
        *inertia,
        *pose,
        *(name for name, _ in _internal_columns(scenario)),
        "control_period_s",
        "input_delay_s",
        "angle_noise_std_rad",
        "rate_noise_std_rad_s",
    )


def columns(scenario: Scenario) -> dict[str, str]:
    """Columns of sweep.csv for ``scenario``, in order, with their meaning (SI units).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict
        ``{column: meaning}``; the sampled ones are :func:`parameter_columns`.
    """
    pose = {
        f"initial_{name}_{unit}": f"initial object pose {name} ({unit})"
        for name, unit in _pose_names(scenario)
    }
    internal = {
        name: f"internal-force set-point {name.split('_')[2]} ({unit})"
        for name, unit in _internal_columns(scenario)
    }
    return {
        "run": "run index (0 .. n-1); with the seed it determines every sampled value",
        "status": "'success', 'out_of_tolerance' (ran to the end, a tolerance missed) or "
        "'failed' (could not continue)",
        "object_mass_kg": "plant object mass (kg)",
        **(
            {"object_inertia_kg_m2": "plant object inertia about its centre of mass (kg m^2)"}
            if _rigid(scenario)
            else {}
        ),
        **pose,
        **internal,
        "control_period_s": "control period (s)",
        "input_delay_s": "input delay: s from a sample to its command reaching the plant",
        "angle_noise_std_rad": "std of the noise on every measured joint angle (rad)",
        "rate_noise_std_rad_s": "std of the noise on every measured joint rate (rad/s)",
        "samples": "control samples run before the end or the failure",
        "failure_time_s": "time of the failure (s); empty for a success",
        "criterion": "why: the failure criterion (status 'failed') or the tolerance missed "
        "('out_of_tolerance'), as metrics.json's failure.criterion "
        "(closedchain.simulation.Criterion); '' for a success",
        **_METRIC_COLUMNS,
        "message": "the failure message ('' for a success)",
    }


METRICS = (
    "tracking_rms_after_0.5s_m",
    "tracking_max_after_0.5s_m",
    "force_error_max_after_0.1s_N",
    "peak_torque_Nm",
)
PERCENTILES = (5, 25, 50, 75, 95, 99)
DEFAULT_CHUNK = 250


# ----------------------------------------------------------------- specification
@dataclass(frozen=True)
class Distribution:
    """One sampled parameter: kind "constant" | "uniform" | "normal" | "choice".

    Attributes
    ----------
    kind : str
    args : tuple
        constant: (value,); uniform: (low, high); normal: (mean, std); choice: the tuple of
        values. Values are floats, or (size,) tuples (a number is every entry), in the
        parameter's SI unit.
    size : int
        1 (a scalar) or the vector's length.
    """

    kind: str
    args: tuple
    size: int = 1

    @functools.cached_property
    def _arrays(self) -> tuple[np.ndarray, ...]:
        """``args`` as float arrays, each broadcast to (size,) (made once: a sweep draws
        every run's values from them)."""
        return tuple(np.broadcast_to(np.asarray(a, float), (self.size,)).copy() for a in self.args)

    @functools.cached_property
    def _scalars(self) -> tuple[float, ...]:
        """The first entry of each of ``args``' arrays, as floats (the scalar path's)."""
        return tuple(float(a[0]) for a in self._arrays)

    def sample(self, rng: np.random.Generator):
        """A float (size 1) or a (size,) array (the same draws, in the same order, as
        ``rng.uniform(low, high, size)``, ``rng.normal(mean, std, size)`` and
        ``rng.integers(len(args))`` give).

        Parameters
        ----------
        rng : numpy.random.Generator

        Returns
        -------
        float or ndarray, shape (size,)
            A float where ``size`` is 1; the parameter's SI unit.
        """
        arrays = self._arrays
        if self.kind in ("uniform", "normal") and self.size == 1:  # the scalar path: ~1 us
            low, high = self._scalars
            return float(rng.uniform(low, high) if self.kind == "uniform" else rng.normal(low, high))
        if self.kind == "uniform":  # numpy's own: low + (high - low) * next_double (a new array)
            value = arrays[0] + (arrays[1] - arrays[0]) * rng.random(self.size)
            return float(value[0]) if self.size == 1 else value
        if self.kind == "normal":  # numpy's own: mean + std * standard normal (a new array)
            value = arrays[0] + arrays[1] * rng.standard_normal(self.size)
            return float(value[0]) if self.size == 1 else value
        value = arrays[0] if self.kind == "constant" else arrays[int(rng.integers(len(arrays)))]
        return float(value[0]) if self.size == 1 else value.copy()  # not the kept array


@dataclass(frozen=True)
class SweepSpec:
    """The distributions of a sweep (see :mod:`.sweep` for the file format).

    Attributes
    ----------
    object_mass : Distribution
        The plant's object mass, kg.
    initial_position : Distribution
        Size pose_size: m (and rad).
    force_setpoint : Distribution
        Size n_int: the internal-force set-point, N (N m for a moment).
    control_period : Distribution
        s.
    angle_std, rate_std : Distribution
        The measurement noise's standard deviations, rad and rad/s.
    input_delay : Distribution
        s.
    object_inertia : Distribution or None
        A rigid object's, kg m^2; None for a point mass.
    """

    object_mass: Distribution
    initial_position: Distribution
    force_setpoint: Distribution
    control_period: Distribution
    angle_std: Distribution = Distribution("constant", (0.0,))
    rate_std: Distribution = Distribution("constant", (0.0,))
    input_delay: Distribution = Distribution("constant", (0.0,))
    object_inertia: Distribution | None = None  # a rigid object's (kg m^2); None: a point

    def periods(self) -> tuple[float, ...]:
        """Every control period the sweep can draw (for compiling ahead).

        Returns
        -------
        tuple of float
            s; empty for a distribution over an interval.
        """
        d = self.control_period
        if d.kind in ("constant", "choice"):
            return tuple(float(v) for v in d.args)
        return ()

    def delays(self) -> tuple[float, ...]:
        """Every input delay (s) the sweep can draw (for compiling ahead).

        Returns
        -------
        tuple of float
            s; empty for a distribution over an interval.
        """
        d = self.input_delay
        if d.kind in ("constant", "choice"):
            return tuple(float(v) for v in d.args)
        return ()


def parse_sweep(document: dict, *, source: str = "<config>") -> tuple[Scenario, SweepSpec]:
    """(scenario, sweep spec) of a parsed TOML document holding a ``[sweep]`` table.

    Parameters
    ----------
    document : dict
        The sweep file's tables.
    source : str
        The file's name, in the messages.

    Returns
    -------
    scenario : Scenario
    spec : SweepSpec

    Raises
    ------
    ConfigError
        No ``[sweep]`` table, an unknown key or a bad value in it, or what the sweep
        cannot run: sensor noise in ``[simulation]``, an online friction set-point, an
        actuator failure, an integrator other than rk4, initial torques other than
        "equilibrium", a period over the duration (or of too many samples), a delay not
        below the duration; and the scenario's own errors.
    """
    return _parse_sweep(document, source)


def load_sweep(path) -> tuple[Scenario, SweepSpec]:
    """Read a sweep file; :class:`ConfigError` for a missing or malformed file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    scenario : Scenario
    spec : SweepSpec
    """
    return parse_sweep(read_toml(path, "sweep file"), source=str(path))


# ----------------------------------------------------------------- sampling
@dataclass(frozen=True)
class RunParameters:
    """The sampled values of one run (SI units) and its noise sequence.

    Attributes
    ----------
    index : int
    object_mass : float
        kg.
    initial_position : ndarray, shape (pose_size,)
        m (and rad).
    force_setpoint : ndarray, shape (n_int,)
        N (N m for a moment), also where n_int is 1.
    control_period : float
        s.
    samples : int
        Control samples of the run, round(duration / period) + 1.
    angle_std, rate_std : float
        rad, rad/s.
    noise : ndarray, shape (samples, 2 n_q)
        Per sample: every joint angle's (rad), then every joint rate's (rad/s), as the
        controller measures them.
    input_delay : float
        s.
    object_inertia : float or None
        kg m^2 (a rigid object's; None for a point mass).
    """

    index: int
    object_mass: float
    initial_position: np.ndarray
    force_setpoint: np.ndarray
    control_period: float
    samples: int
    angle_std: float
    rate_std: float
    noise: np.ndarray
    input_delay: float = 0.0
    object_inertia: float | None = None


def sample_run(spec: SweepSpec, scenario: Scenario, seed: int, index: int) -> RunParameters:
    """Run ``index``'s parameters: from ``default_rng([seed, index])`` only.

    Parameters
    ----------
    spec : SweepSpec
    scenario : Scenario
    seed, index : int

    Returns
    -------
    RunParameters
    """
    rng = np.random.default_rng([int(seed), int(index)])
    mass = spec.object_mass.sample(rng)
    # (pose_size,) and (n_int,) arrays, also where a size is 1 (sample() gives a float)
    position = np.atleast_1d(np.asarray(spec.initial_position.sample(rng), float))
    force = np.atleast_1d(np.asarray(spec.force_setpoint.sample(rng), float))
    period = spec.control_period.sample(rng)
    angle_std, rate_std = spec.angle_std.sample(rng), spec.rate_std.sample(rng)
    samples = int(round(scenario.duration / period)) + 1
    joints = scenario.mechanism.joint_count
    if angle_std > 0 or rate_std > 0:
        noise = rng.standard_normal((samples, 2 * joints))
        noise *= np.array([angle_std] * joints + [rate_std] * joints)  # in place: the same products
    else:
        noise = np.zeros((samples, 2 * joints))
    delay = spec.input_delay.sample(rng)  # late: the earlier draws keep their stream
    inertia = None if spec.object_inertia is None else spec.object_inertia.sample(rng)  # last
    return RunParameters(
        int(index), mass, position, force, period, samples, angle_std, rate_std, noise, delay, inertia
    )
