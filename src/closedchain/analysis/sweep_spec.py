"""Sweep files: the ``[sweep]`` table of distributions, and per-run sampling.

See :mod:`.sweep` for the file format and the sampling rule.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._checks import MAX_SAMPLES
from ..control.outputs import ExtendedSystem
from ..errors import ConfigError
from ..model.mechanism import RigidObject
from ._sweep_spec import _distribution
from .config import parse_scenario, read_toml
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


def _rigid(scenario: Scenario) -> bool:
    return isinstance(scenario.mechanism.object, RigidObject)


def parameter_columns(scenario: Scenario) -> tuple[str, ...]:
    """The sampled parameters of a row (the columns a [sweep] table can vary; the object's
    inertia for a rigid object only)."""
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
    """Columns of sweep.csv for ``scenario``, in order, with their meaning (SI units)."""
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

_PAIR_KEYS = ("initial_position", "force_setpoint")
_SCALAR_KEYS = ("object_mass", "control_period", "input_delay")
_NOISE_KEYS = ("angle_std", "rate_std")


# ----------------------------------------------------------------- specification
@dataclass(frozen=True)
class Distribution:
    """One sampled parameter: kind "constant" | "uniform" | "normal" | "choice".

    args: constant: (value,); uniform: (low, high); normal: (mean, std);
    choice: the tuple of values. Values are floats or (2,) tuples (``size`` 2).
    """

    kind: str
    args: tuple
    size: int = 1

    @functools.cached_property
    def _arrays(self) -> tuple[np.ndarray, ...]:
        """``args`` as float arrays, each broadcast to (size,) (made once: a sweep draws
        every run's values from them)."""
        return tuple(np.broadcast_to(np.asarray(a, float), (self.size,)).copy() for a in self.args)

    def sample(self, rng: np.random.Generator):
        """A float (size 1) or a (size,) array (the same draws, in the same order, as
        ``rng.uniform(low, high, size)``, ``rng.normal(mean, std, size)`` and
        ``rng.integers(len(args))`` give)."""
        arrays = self._arrays
        if self.kind in ("uniform", "normal") and self.size == 1:  # the scalar path: ~1 us
            low, high = float(arrays[0][0]), float(arrays[1][0])
            return float(rng.uniform(low, high) if self.kind == "uniform" else rng.normal(low, high))
        if self.kind == "constant":
            value = arrays[0]
        elif self.kind == "uniform":  # numpy's own: low + (high - low) * next_double
            value = arrays[0] + (arrays[1] - arrays[0]) * rng.random(self.size)
        elif self.kind == "normal":  # numpy's own: mean + std * standard normal
            value = arrays[0] + arrays[1] * rng.standard_normal(self.size)
        else:
            value = arrays[int(rng.integers(len(arrays)))]
        return float(value[0]) if self.size == 1 else value.copy()


@dataclass(frozen=True)
class SweepSpec:
    """The distributions of a sweep (see the module docstring)."""

    object_mass: Distribution
    initial_position: Distribution
    force_setpoint: Distribution
    control_period: Distribution
    angle_std: Distribution = Distribution("constant", (0.0,))
    rate_std: Distribution = Distribution("constant", (0.0,))
    input_delay: Distribution = Distribution("constant", (0.0,))
    object_inertia: Distribution | None = None  # a rigid object's (kg m^2); None: a point

    def periods(self) -> tuple[float, ...]:
        """Every control period the sweep can draw (for compiling ahead)."""
        d = self.control_period
        if d.kind in ("constant", "choice"):
            return tuple(float(v) for v in d.args)
        return ()

    def delays(self) -> tuple[float, ...]:
        """Every input delay (s) the sweep can draw (for compiling ahead)."""
        d = self.input_delay
        if d.kind in ("constant", "choice"):
            return tuple(float(v) for v in d.args)
        return ()


def parse_sweep(document: dict, *, source: str = "<config>") -> tuple[Scenario, SweepSpec]:
    """(scenario, sweep spec) of a parsed TOML document holding a ``[sweep]`` table."""
    document = dict(document)
    table = document.pop("sweep", None)
    scenario = parse_scenario(document, source=source)
    if table is None:
        raise ConfigError(f"{source}: [sweep] missing; a sweep file needs a [sweep] table")
    if scenario.sensor_noise is not None:
        raise ConfigError(
            f"{source}: [simulation] sensor_noise: a sweep draws its noise per "
            "run; expected it in the [sweep] table (sensor_noise = {angle_std, "
            "rate_std}) instead"
        )
    if scenario.friction is not None and scenario.friction.setpoint == "online":
        raise ConfigError(
            f"{source}: [friction] setpoint = 'online': the sweep draws a "
            "constant force set-point per run and its compiled fold has no "
            "per-sample QP; expected 'constant' (or run simulate)"
        )
    if scenario.actuator_failure is not None:
        raise ConfigError(
            f"{source}: [actuator_failure]: the sweep's summary rollout has "
            "no actuator failure (simulate_compiled runs a declared one); "
            "expected a file without it (run it with `closedchain simulate`)"
        )
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [sweep] must be a table, got {table!r}")
    known = _SCALAR_KEYS + ("object_inertia",) + _PAIR_KEYS + ("sensor_noise",)
    for key in table:
        if key not in known:
            raise ConfigError(f"{source}: [sweep] {key}: unknown key; expected one of {', '.join(known)}")
    if "object_inertia" in table and not _rigid(scenario):
        raise ConfigError(
            f"{source}: [sweep] object_inertia = {table['object_inertia']!r}: "
            "the object is a point mass (no inertia); expected a rigid object "
            '([object] kind = "rigid")'
        )
    defaults = {
        "object_mass": scenario.mechanism.object.mass,
        "control_period": scenario.control_period,
        "input_delay": scenario.input_delay,
        "initial_position": list(scenario.initial_position),
        "force_setpoint": list(scenario.force_setpoint),
    }
    dists = {}
    obj = scenario.mechanism.object
    if isinstance(obj, RigidObject):
        defaults["object_inertia"] = obj.inertia
    for key in _SCALAR_KEYS + _PAIR_KEYS + (("object_inertia",) if _rigid(scenario) else ()):
        try:
            size = {
                "initial_position": len(scenario.initial_position),
                "force_setpoint": len(scenario.force_setpoint),
            }.get(key, 1)
            dists[key] = _distribution(f"[sweep] {key}", key, table.get(key, defaults[key]), size)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    noise = table.get("sensor_noise", {})
    if not isinstance(noise, dict):
        raise ConfigError(
            f"{source}: [sweep] sensor_noise = {noise!r}: expected a table "
            "{angle_std = rad, rate_std = rad/s}"
        )
    for key in noise:
        if key not in _NOISE_KEYS:
            raise ConfigError(
                f"{source}: [sweep] sensor_noise.{key}: unknown key; expected angle_std or rate_std"
            )
    for key in _NOISE_KEYS:
        try:
            dists[key] = _distribution(f"[sweep] sensor_noise.{key}", key, noise.get(key, 0.0), 1)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    spec = SweepSpec(**dists)
    if scenario.method != "rk4":
        raise ConfigError(
            f"{source}: [simulation] integrator = {scenario.method!r}: the sweep "
            "runs the compiled loop, which needs 'rk4'"
        )
    if scenario.initial_torques != "equilibrium":
        raise ConfigError(
            f"{source}: [simulation] initial_torques = "
            f"{scenario.initial_torques!r}: the sweep supports 'equilibrium' only"
        )
    d = spec.control_period
    for period in d.args if d.kind in ("constant", "choice", "uniform") else ():
        if period > scenario.duration:
            raise ConfigError(
                f"{source}: [sweep] control_period = {period!r}: expected at most "
                f"the duration {scenario.duration:g} s"
            )
        samples = scenario.duration / period + 1
        if round(samples) > MAX_SAMPLES:  # a run's rows and noise are held in memory
            raise ConfigError(
                f"{source}: [sweep] control_period = {period!r}: {samples:.3g} "
                f"samples in the {scenario.duration:g} s run; expected at most "
                f"{MAX_SAMPLES:.0e}"
            )
    d = spec.input_delay
    for delay in d.args if d.kind in ("constant", "choice", "uniform") else ():
        if delay >= scenario.duration:
            raise ConfigError(
                f"{source}: [sweep] input_delay = {delay!r}: expected less than "
                f"the duration {scenario.duration:g} s (no command would reach "
                "the plant)"
            )
    return scenario, spec


def load_sweep(path) -> tuple[Scenario, SweepSpec]:
    """Read a sweep file; :class:`ConfigError` for a missing or malformed file."""
    return parse_sweep(read_toml(path, "sweep file"), source=str(path))


# ----------------------------------------------------------------- sampling
@dataclass(frozen=True)
class RunParameters:
    """The sampled values of one run (SI units) and its noise sequence (samples, 2 n_q):
    every joint angle (rad), then every joint rate (rad/s), as the controller measures them.
    object_inertia: kg m^2 (a rigid object's; None for a point mass)."""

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
    """Run ``index``'s parameters: from ``default_rng([seed, index])`` only."""
    rng = np.random.default_rng([int(seed), int(index)])
    mass = spec.object_mass.sample(rng)
    position = spec.initial_position.sample(rng)
    force = spec.force_setpoint.sample(rng)
    period = spec.control_period.sample(rng)
    angle_std, rate_std = spec.angle_std.sample(rng), spec.rate_std.sample(rng)
    samples = int(round(scenario.duration / period)) + 1
    joints = scenario.mechanism.joint_count
    noise = np.zeros((samples, 2 * joints))
    if angle_std > 0 or rate_std > 0:
        noise = rng.standard_normal((samples, 2 * joints)) * np.repeat([angle_std, rate_std], joints)
    delay = spec.input_delay.sample(rng)  # late: the earlier draws keep their stream
    inertia = None if spec.object_inertia is None else spec.object_inertia.sample(rng)  # last
    return RunParameters(
        int(index), mass, position, force, period, samples, angle_std, rate_std, noise, delay, inertia
    )
