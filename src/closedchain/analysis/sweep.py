"""Monte Carlo sweeps of a scenario: distributions in a ``[sweep]`` table, compiled rollouts.

A sweep file is a scenario file (see :mod:`.config`) with one more table::

    [sweep]
    object_mass = {uniform = [5.0, 15.0]}                  # kg, the PLANT's object mass
    initial_position = {normal = [[0.05, 0.05], 0.01]}     # m: mean (2,), std (scalar or (2,))
    force_setpoint = {uniform = [[0.5, 1.0], [1.5, 2.0]]}  # N: low (2,), high (2,)
    control_period = {choice = [0.001, 0.002]}             # s
    sensor_noise = {angle_std = 1e-4, rate_std = 1e-3}     # rad, rad/s on theta_L, theta_L_dot

Every key is optional (a missing one keeps the scenario's value). A value is a
constant (a number, or a pair for the two 2-vectors) or a one-key table:
``uniform = [low, high]``, ``normal = [mean, std]`` or ``choice = [v1, v2, ...]``
(for the pairs, low/high/mean/std may each be a number or a pair).
``sensor_noise`` is white Gaussian noise added to the measured left-arm angles
and rates the controller sees at each sample (the plant itself is noise-free).

Sampling: run ``i`` of seed ``s`` draws from ``numpy.random.default_rng([s, i])``
in a fixed order (mass, initial position, set-point, period, then the noise
sequence), so a run's parameters and metrics do not depend on how the runs are
split into chunks or on which worker runs them.

Engine: one CasADi rollout per control period and number of samples, compiled
with the plant's object mass and the sensor noise as RUNTIME inputs (so one
compilation per period serves every mass; cached in-process and on disk).
The controller keeps its nominal model (the scenario's ``nominal_mass``); the
force set-point enters through the per-sample force table. Failure detection
is that of :class:`~closedchain.simulation.CompiledClosedLoop`: samples the
cheap tests (non-finite, conditioning bounds, reach band) flag are re-checked
with the reference plant and controller. A start that cannot be held
(unreachable, torques over the limit) counts as a failed run at t = 0.

Per-run metrics (SI units; NaN in memory, an empty cell in sweep.csv, where a failed run has
no samples there):
see :data:`COLUMNS`.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Iterable, Sequence

import casadi as ca
import numpy as np

from ..control import ConstantForce, TrajectoryForceController
from ..control.compiled import (build_library, frobenius_condition, householder_solve,
                                law_expressions, simplify_trigonometry)
from ..errors import ClosedChainError, ConfigError, ParameterError
from ..model.arm import REACH_MARGIN
from ..simulation.compiled_loop import EQUILIBRIUM_COND_LIMIT, reference_table
from ..simulation.plant import ReducedPlant, ReducedPlantData, rk4_period
from ..simulation.simulate import starting_torques
from .config import parse_scenario
from .metrics import FORCE_AFTER, TRACKING_AFTER
from .scenario import Scenario

__all__ = ["COLUMNS", "Distribution", "SweepSpec", "chunks", "load_sweep", "parse_sweep",
           "run_chunk", "run_sweep", "sample_run", "summarize"]

#: Columns of sweep.csv, in order, with their meaning (SI units).
COLUMNS = {
    "run": "run index (0 .. n-1); with the seed it determines every sampled value",
    "status": "'success' or 'failed'",
    "object_mass_kg": "plant object mass (kg)",
    "initial_x_m": "initial object position x (m)",
    "initial_y_m": "initial object position y (m)",
    "force_setpoint_x_N": "interaction force set-point x (N)",
    "force_setpoint_y_N": "interaction force set-point y (N)",
    "control_period_s": "control period (s)",
    "angle_noise_std_rad": "std of the noise on the measured left-arm angles (rad)",
    "rate_noise_std_rad_s": "std of the noise on the measured left-arm rates (rad/s)",
    "samples": "control samples run before the end or the failure",
    "failure_time_s": "time of the failure (s); empty for a success",
    "tracking_rms_after_0.5s_m": "RMS of |p - p_d| over t >= 0.5 s (m)",
    "tracking_max_after_0.5s_m": "max of |p - p_d| over t >= 0.5 s (m)",
    "force_error_max_after_0.1s_N": "max of |F_I - F_I,d| over t >= 0.1 s (N)",
    "peak_torque_Nm": "max over joints and samples of |tau| (N m)",
    "message": "the failure message ('' for a success)",
}
METRICS = ("tracking_rms_after_0.5s_m", "tracking_max_after_0.5s_m",
           "force_error_max_after_0.1s_N", "peak_torque_Nm")
PERCENTILES = (5, 25, 50, 75, 95, 99)
DEFAULT_CHUNK = 250

_PAIR_KEYS = ("initial_position", "force_setpoint")
_SCALAR_KEYS = ("object_mass", "control_period")
_POSITIVE = {"object_mass": "kg", "control_period": "s"}
_KINDS = ("uniform", "normal", "choice")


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

    def sample(self, rng: np.random.Generator):
        """A float (size 1) or a (2,) array."""
        if self.kind == "constant":
            value = np.asarray(self.args[0], float)
        elif self.kind == "uniform":
            value = rng.uniform(np.asarray(self.args[0], float), np.asarray(self.args[1], float),
                                size=self.size)
        elif self.kind == "normal":
            value = rng.normal(np.asarray(self.args[0], float), np.asarray(self.args[1], float),
                               size=self.size)
        else:
            value = np.asarray(self.args[int(rng.integers(len(self.args)))], float)
        return float(np.reshape(value, -1)[0]) if self.size == 1 else np.reshape(value, 2).copy()


@dataclass(frozen=True)
class SweepSpec:
    """The distributions of a sweep (see the module docstring)."""

    object_mass: Distribution
    initial_position: Distribution
    force_setpoint: Distribution
    control_period: Distribution
    angle_std: float = 0.0
    rate_std: float = 0.0

    def periods(self) -> tuple[float, ...]:
        """Every control period the sweep can draw (for compiling ahead)."""
        d = self.control_period
        if d.kind in ("constant", "choice"):
            return tuple(float(v) for v in d.args)
        return ()


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _value(where: str, value, size: int):
    """A float (size 1) or a (2,) tuple; ``size`` 2 also accepts a number (both entries)."""
    if _number(value):
        return float(value) if size == 1 else (float(value), float(value))
    if size == 2 and isinstance(value, list) and len(value) == 2 and all(map(_number, value)):
        return tuple(float(v) for v in value)
    raise ConfigError(f"{where} = {value!r}: expected "
                      f"{'a finite number' if size == 1 else 'a number or a pair of numbers'}")


def _distribution(where: str, key: str, value, size: int) -> Distribution:
    if not isinstance(value, dict):
        if size == 2 and not (isinstance(value, list) and len(value) == 2):
            raise ConfigError(f"{where} = {value!r}: expected a pair [x, y] or a table such as "
                              "{uniform = [low, high]}")
        dist = Distribution("constant", (_value(where, value, size),), size)
    else:
        if len(value) != 1 or next(iter(value)) not in _KINDS:
            raise ConfigError(f"{where} = {value!r}: expected one key of "
                              f"{', '.join(_KINDS)} (e.g. {{uniform = [low, high]}})")
        kind, args = next(iter(value.items()))
        if not isinstance(args, list) or (kind != "choice" and len(args) != 2) or not args:
            raise ConfigError(f"{where}.{kind} = {args!r}: expected "
                              f"{'a non-empty list of values' if kind == 'choice' else '[a, b]'}")
        parsed = tuple(_value(f"{where}.{kind}", a, size) for a in args)
        if kind == "uniform" and not np.all(np.asarray(parsed[0]) <= np.asarray(parsed[1])):
            raise ConfigError(f"{where}.uniform = {args!r}: expected low <= high")
        if kind == "normal" and not np.all(np.asarray(parsed[1]) >= 0):
            raise ConfigError(f"{where}.normal = {args!r}: expected a non-negative std")
        dist = Distribution(kind, parsed, size)
    if key in _POSITIVE:
        support = dist.args if dist.kind in ("constant", "choice", "uniform") else None
        if support is None:
            raise ConfigError(f"{where} = {value!r}: a normal distribution can draw a non-positive "
                              f"value; use uniform or choice ({_POSITIVE[key]})")
        if not all(np.all(np.asarray(v) > 0) for v in support):
            raise ConfigError(f"{where} = {value!r}: expected positive values ({_POSITIVE[key]})")
    return dist


def parse_sweep(document: dict, *, source: str = "<config>") -> tuple[Scenario, SweepSpec]:
    """(scenario, sweep spec) of a parsed TOML document holding a ``[sweep]`` table."""
    document = dict(document)
    table = document.pop("sweep", None)
    scenario = parse_scenario(document, source=source)
    if table is None:
        raise ConfigError(f"{source}: [sweep] missing; a sweep file needs a [sweep] table")
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [sweep] must be a table, got {table!r}")
    known = _SCALAR_KEYS + _PAIR_KEYS + ("sensor_noise",)
    for key in table:
        if key not in known:
            raise ConfigError(f"{source}: [sweep] {key}: unknown key; expected one of "
                              f"{', '.join(known)}")
    defaults = {"object_mass": scenario.mechanism.object_mass,
                "control_period": scenario.control_period,
                "initial_position": list(scenario.initial_position),
                "force_setpoint": list(scenario.force_setpoint)}
    dists = {}
    for key in _SCALAR_KEYS + _PAIR_KEYS:
        try:
            dists[key] = _distribution(f"[sweep] {key}", key, table.get(key, defaults[key]),
                                       2 if key in _PAIR_KEYS else 1)
        except ConfigError as error:
            raise ConfigError(f"{source}: {error}") from None
    noise = table.get("sensor_noise", {})
    if not isinstance(noise, dict):
        raise ConfigError(f"{source}: [sweep] sensor_noise = {noise!r}: expected a table "
                          "{angle_std = rad, rate_std = rad/s}")
    for key, value in noise.items():
        if key not in ("angle_std", "rate_std"):
            raise ConfigError(f"{source}: [sweep] sensor_noise.{key}: unknown key; expected "
                              "angle_std or rate_std")
        if not (_number(value) and value >= 0):
            raise ConfigError(f"{source}: [sweep] sensor_noise.{key} = {value!r}: expected a "
                              "non-negative number")
    spec = SweepSpec(angle_std=float(noise.get("angle_std", 0.0)),
                     rate_std=float(noise.get("rate_std", 0.0)), **dists)
    if scenario.method != "rk4":
        raise ConfigError(f"{source}: [simulation] integrator = {scenario.method!r}: the sweep "
                          "runs the compiled loop, which needs 'rk4'")
    if scenario.initial_torques != "equilibrium":
        raise ConfigError(f"{source}: [simulation] initial_torques = "
                          f"{scenario.initial_torques!r}: the sweep supports 'equilibrium' only")
    for period in spec.periods():
        if period > scenario.duration:
            raise ConfigError(f"{source}: [sweep] control_period = {period!r}: expected at most "
                              f"the duration {scenario.duration:g} s")
    return scenario, spec


def load_sweep(path) -> tuple[Scenario, SweepSpec]:
    """Read a sweep file; :class:`ConfigError` for a missing or malformed file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such sweep file")
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    return parse_sweep(document, source=str(path))


# ----------------------------------------------------------------- sampling
@dataclass(frozen=True)
class RunParameters:
    """The sampled values of one run (SI units) and its noise sequence (samples, 4)."""

    index: int
    object_mass: float
    initial_position: np.ndarray
    force_setpoint: np.ndarray
    control_period: float
    samples: int
    noise: np.ndarray


def sample_run(spec: SweepSpec, scenario: Scenario, seed: int, index: int) -> RunParameters:
    """Run ``index``'s parameters: from ``default_rng([seed, index])`` only."""
    rng = np.random.default_rng([int(seed), int(index)])
    mass = spec.object_mass.sample(rng)
    position = spec.initial_position.sample(rng)
    force = spec.force_setpoint.sample(rng)
    period = spec.control_period.sample(rng)
    samples = int(round(scenario.duration / period)) + 1
    noise = np.zeros((samples, 4))
    if spec.angle_std > 0 or spec.rate_std > 0:
        noise = rng.standard_normal((samples, 4)) * np.array(
            [spec.angle_std, spec.angle_std, spec.rate_std, spec.rate_std])
    return RunParameters(int(index), mass, position, force, period, samples, noise)


# ----------------------------------------------------------------- compiled engine
def _symbolic_plant(plant: ReducedPlant, mass) -> ReducedPlant:
    """``plant`` with its model's object mass replaced by the SX symbol ``mass`` (graph use only)."""
    model = dataclasses.replace(plant.model)
    object.__setattr__(model, "object_mass", mass)
    symbolic = object.__new__(ReducedPlant)
    for name in ("torque_limit", "substeps", "method", "backend"):
        object.__setattr__(symbolic, name, getattr(plant, name))
    object.__setattr__(symbolic, "model", model)
    object.__setattr__(symbolic, "_compiled", {})
    return symbolic


def sweep_step_function(plant: ReducedPlant, controller: TrajectoryForceController,
                        period: float) -> ca.Function:
    """``step(x (8), reference (8), force (4), p (5)) -> (x_next, u, cond, observed)``.

    As :func:`closedchain.simulation.compiled_loop.step_function`, with
    ``p = [plant object mass (kg), noise on theta_L (2) rad, on theta_L_dot (2) rad/s]``:
    the law sees ``x + [noise, 0]``, the plant integrates with that mass.
    """
    mass = ca.SX.sym("mass")
    splant = _symbolic_plant(plant, mass)
    measured = ca.SX.sym("measured", 8)
    x, reference = ca.SX.sym("x", 8), ca.SX.sym("reference", 8)
    force, noise = ca.SX.sym("force", 4), ca.SX.sym("noise", 4)
    law = law_expressions(controller.model, controller.outer_loop, measured, reference, force)
    law_function = ca.Function("law", [measured, reference, force],
                               [law["u"], ca.vertcat(law["cond_phi"], law["cond_gamma"])])
    u, cond = law_function(ca.vertcat(x[0:4] + noise, x[4:8]), reference, force)
    tau = x[4:8]
    final = rk4_period(splant.derivative, x[0:4], lambda s: splant.torque_at(tau, u, s),
                       period, splant.substeps)
    x_next = ca.vertcat(final, splant.torque_at(tau, u, period))
    model = splant.model
    theta_L, theta_L_dot = x[0:2], x[2:4]
    force_left, force_right = model.arm_forces(theta_L, tau)
    observed = ca.vertcat(model.right_angles(theta_L), model.right_rates(theta_L, theta_L_dot),
                          model.object_position(theta_L),
                          model.object_velocity(theta_L, theta_L_dot), force_left, force_right)
    function = ca.Function("step", [x, reference, force, ca.vertcat(mass, noise)],
                           [x_next, u, cond, observed], ["x", "reference", "force", "p"],
                           ["x_next", "u", "cond", "observed"], {"cse": True})
    return simplify_trigonometry(function)


def sweep_start_function(plant: ReducedPlant) -> ca.Function:
    """``start(p (2), F_d (2), mass) -> (x0 (8), cond)``: as compiled_loop.start_function, mass
    a runtime input (the equilibrium torques depend on the plant's object mass)."""
    mass = ca.SX.sym("mass")
    model = _symbolic_plant(plant, mass).model
    p, force = ca.SX.sym("p", 2), ca.SX.sym("force", 2)
    q = model.left_arm.inverse_kinematics(p)
    theta_L = ca.vertcat(ca.atan2(ca.sin(q[0]), ca.cos(q[0])), q[1])
    zero = ca.SX.zeros(2)
    phi = ca.vertcat(model.A(theta_L), model.D(theta_L))
    tau, r = householder_solve(phi, ca.vertcat(-model.B(theta_L, zero), force))
    function = ca.Function("start", [p, force, mass], [ca.vertcat(theta_L, zero, tau),
                                                       frobenius_condition(r)],
                           ["p", "force", "mass"], ["x0", "cond"], {"cse": True})
    return simplify_trigonometry(function)


@dataclass
class _Engine:
    """Compiled rollouts and reference tables of one scenario (per process)."""

    scenario: Scenario
    plant: ReducedPlant = field(init=False)
    controller: TrajectoryForceController = field(init=False)
    _rollouts: dict = field(default_factory=dict)
    _tables: dict = field(default_factory=dict)
    _models: dict = field(default_factory=dict)

    def __post_init__(self):
        self.plant, self.controller = self.scenario.build()

    def start(self):
        if None not in self._rollouts:
            self._rollouts[None] = build_library(
                [sweep_start_function(self.plant)]).fast["start"]
        return self._rollouts[None]

    def initial_state(self, mass: float, position, force) -> np.ndarray:
        """x0 (8,): at rest at ``position`` held with F_I = ``force`` by the plant of ``mass``;
        raises as simulate() does."""
        plant = self.plant                  # reach and torque limit do not depend on the mass
        plant.model.right_arm.check_reachable(position, what="object position")
        plant.model.left_arm.check_reachable(position)
        x0, cond = self.start()(position, force, mass)
        if not cond < EQUILIBRIUM_COND_LIMIT:          # the reference decides (and raises)
            plant = self.reference_plant(mass)
            theta = plant.model.inverse_kinematics(position)
            x0[4:8] = starting_torques(plant, SimpleNamespace(
                force_setpoint=ConstantForce(tuple(map(float, force)))), theta[0:2])
        worst = int(np.argmax(np.abs(x0[4:8])))
        if not abs(x0[4 + worst]) <= plant.torque_limit:
            raise ParameterError(
                f"initial torque tau{worst + 1} = {x0[4 + worst]:.6g} N m exceeds torque_limit "
                f"{plant.torque_limit:.6g} N m: the actuators cannot hold the object at the start")
        return x0

    def rollout(self, period: float, samples: int):
        key = (period, samples)
        if key not in self._rollouts:
            step = sweep_step_function(self.plant, self.controller, period)
            library = build_library([step.mapaccum("rollout", samples)])
            self._rollouts[key] = library.fast["rollout"]
        return self._rollouts[key]

    def table(self, period: float, samples: int):
        key = (period, samples)
        if key not in self._tables:
            references, forces = reference_table(self.controller, np.arange(samples) * period)
            self._tables[key] = references
        return self._tables[key]

    def reference_plant(self, mass: float) -> ReducedPlant:
        """The numeric plant with object mass ``mass`` (for the start and the checks)."""
        plant = self._models.get(mass)
        if plant is None:
            if len(self._models) > 64:
                self._models.clear()
            model = dataclasses.replace(self.plant.model, object_mass=mass)
            plant = self._models[mass] = dataclasses.replace(self.plant, model=model)
        return plant

    def reference_controller(self, force) -> TrajectoryForceController:
        """The controller with set-point ``force`` (built only when a sample needs checking)."""
        return dataclasses.replace(self.controller,
                                   force_setpoint=ConstantForce(tuple(map(float, force))))


_ENGINES: dict = {}


def _engine(scenario: Scenario) -> _Engine:
    key = repr(scenario)
    if key not in _ENGINES:
        if len(_ENGINES) >= 8:
            _ENGINES.clear()
        _ENGINES[key] = _Engine(scenario)
    return _ENGINES[key]


def _near_reach(arm, points: np.ndarray) -> np.ndarray:
    inner, outer = arm.reach
    distance = np.hypot(points[:, 0] - arm.base[0], points[:, 1] - arm.base[1])
    band = max(1e-9 * outer, 10 * REACH_MARGIN * outer)
    with np.errstate(invalid="ignore"):
        return ~((distance > inner + band) & (distance < outer - band))


def _row(params: RunParameters, spec: SweepSpec) -> dict:
    return {"run": params.index, "status": "success", "object_mass_kg": params.object_mass,
            "initial_x_m": float(params.initial_position[0]),
            "initial_y_m": float(params.initial_position[1]),
            "force_setpoint_x_N": float(params.force_setpoint[0]),
            "force_setpoint_y_N": float(params.force_setpoint[1]),
            "control_period_s": params.control_period, "angle_noise_std_rad": spec.angle_std,
            "rate_noise_std_rad_s": spec.rate_std, "samples": 0, "failure_time_s": math.nan,
            **{name: math.nan for name in METRICS}, "message": ""}


def run_one(scenario: Scenario, spec: SweepSpec, seed: int, index: int, *,
            engine: "_Engine | None" = None) -> dict:
    """One rollout's row of :data:`COLUMNS`."""
    engine = engine or _engine(scenario)
    params = sample_run(spec, scenario, seed, index)
    row = _row(params, spec)
    period, samples = params.control_period, params.samples
    references = engine.table(period, samples)
    try:                                            # the start: as simulate() checks it
        x0 = engine.initial_state(params.object_mass, params.initial_position, params.force_setpoint)
    except (ClosedChainError, FloatingPointError) as error:
        row.update(status="failed", failure_time_s=0.0, message=f"start: {error}")
        return row
    forces = np.zeros((samples, 4))
    forces[:, 0:2] = params.force_setpoint
    p = np.empty((samples, 5))
    p[:, 0] = params.object_mass
    p[:, 1:5] = params.noise
    after, u, cond, observed = engine.rollout(period, samples)(x0, references, forces, p)
    states = np.empty_like(after)
    states[0], states[1:] = x0, after[:-1]
    end, message = _first_failure(engine, params, states, u, cond, observed, references)
    row["samples"] = int(end)
    if message:
        row.update(status="failed", failure_time_s=end * period, message=message)
    time = np.arange(end) * period
    position_error = np.linalg.norm(observed[:end, 4:6] - references[:end, 0:2], axis=1)
    force_error = np.linalg.norm(observed[:end, 8:10] - observed[:end, 10:12]
                                 - forces[:end, 0:2], axis=1)
    after_tracking = time >= TRACKING_AFTER - 1e-12
    after_force = time >= FORCE_AFTER[0] - 1e-12
    if after_tracking.any():
        row["tracking_rms_after_0.5s_m"] = float(np.sqrt(np.mean(position_error[after_tracking]**2)))
        row["tracking_max_after_0.5s_m"] = float(np.max(position_error[after_tracking]))
    if after_force.any():
        row["force_error_max_after_0.1s_N"] = float(np.max(force_error[after_force]))
    if end:
        row["peak_torque_Nm"] = float(np.max(np.abs(states[:end, 4:8])))
    return row


def _first_failure(engine, params, states, u, cond, observed, references):
    """(good samples, message), as CompiledClosedLoop: cheap flags, then the reference checks."""
    nominal = engine.controller
    limit = nominal.cond_limit
    finite = (np.isfinite(states).all(axis=1) & np.isfinite(observed).all(axis=1)
              & np.isfinite(u).all(axis=1) & np.isfinite(cond).all(axis=1))
    flagged = ~finite | ~(cond[:, 0] < limit) | ~(cond[:, 1] < (1.0 - 1e-6) * limit)
    flagged |= _near_reach(engine.plant.model.right_arm, observed[:, 4:6])
    flagged |= _near_reach(nominal.model.left_arm, references[:, 0:2])
    controller = None
    suspects = np.flatnonzero(flagged)
    plant = engine.reference_plant(params.object_mass) if len(suspects) else None
    for k in suspects:
        t = k * params.control_period
        data = ReducedPlantData(states[k, 0:4].copy(), states[k, 4:8].copy())
        try:
            seen = plant.observe(data)
        except (ClosedChainError, FloatingPointError) as error:
            return int(k), f"t = {t:.6g} s: {error}"
        measured = np.array(seen.controller_state, float)
        measured[0:4] += params.noise[k]
        if controller is None:
            controller = engine.reference_controller(params.force_setpoint)
        try:
            controller.evaluate(t, measured)
        except ClosedChainError as error:
            return int(k), str(error)
        except FloatingPointError as error:
            return int(k), f"t = {t:.6g} s: {error}"
    return len(states), ""


def run_chunk(scenario: Scenario, spec: SweepSpec, seed: int, indices: Sequence[int]) -> list[dict]:
    """Rows of the runs ``indices`` (the unit of work sent to a worker)."""
    engine = _engine(scenario)
    return [run_one(scenario, spec, seed, int(i), engine=engine) for i in indices]


def chunks(n: int, size: int = DEFAULT_CHUNK) -> list[range]:
    """0 .. n-1 in consecutive ranges of at most ``size``."""
    return [range(start, min(start + size, n)) for start in range(0, n, size)]


def _warm(scenario: Scenario, spec: SweepSpec) -> int:
    """Compile (or load) the rollouts of the known periods in this process; returns their count."""
    engine = _engine(scenario)
    engine.start()
    for period in spec.periods():
        samples = int(round(scenario.duration / period)) + 1
        engine.rollout(period, samples)
        engine.table(period, samples)
    return len(spec.periods())


def run_sweep(scenario: Scenario, spec: SweepSpec, n: int, *, seed: int = 0,
              scheduler: str | None = "local", workers: int | None = None,
              chunk_size: int = DEFAULT_CHUNK,
              progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """Rows of runs 0 .. n-1 (sorted by run index).

    scheduler: "none" (in this process), "local" (a new Dask LocalCluster of
    ``workers`` single-threaded processes, default one per core) or the address
    of an existing Dask scheduler ("tcp://host:8786"). progress(done, total) in runs.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--n {n!r}: expected a positive integer")
    parts = chunks(n, chunk_size)
    rows: list[dict] = []
    if scheduler in (None, "none"):
        _warm(scenario, spec)
        for part in parts:
            rows.extend(run_chunk(scenario, spec, seed, part))
            if progress is not None:
                progress(len(rows), n)
    else:
        rows = _run_dask(scenario, spec, seed, parts, n, scheduler, workers, progress)
    rows.sort(key=lambda row: row["run"])
    return rows


def _run_dask(scenario, spec, seed, parts, n, scheduler, workers, progress) -> list[dict]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--scheduler: Dask is not installed (pip install 'dask[distributed]'); "
                          "use --scheduler none") from None
    import os

    import dask
    cluster = None
    if scheduler == "local":
        count = workers or os.cpu_count() or 1
        # Dask's statistical profiler samples the worker threads every 10 ms; on these
        # short Python-heavy tasks it costs ~40 % of the throughput, so it is off here.
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as error:
            raise ConfigError(f"--scheduler {scheduler!r}: cannot connect ({error})") from None
    rows: list[dict] = []
    try:
        client.run(_warm, scenario, spec)          # every worker compiles/loads once, up front
        scattered = client.scatter([scenario, spec], broadcast=True)
        futures = [client.submit(run_chunk, scattered[0], scattered[1], seed, list(part),
                                 pure=False) for part in parts]
        for future in as_completed(futures):
            rows.extend(future.result())
            if progress is not None:
                progress(len(rows), n)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


# ----------------------------------------------------------------- summary
def summarize(rows: Iterable[dict]) -> dict:
    """Percentiles of each metric over the successful runs, failure rate, failing runs."""
    rows = list(rows)
    failed = [row for row in rows if row["status"] != "success"]
    good = [row for row in rows if row["status"] == "success"]
    percentiles = {}
    for name in METRICS:
        values = np.array([row[name] for row in good], float)
        values = values[np.isfinite(values)]
        percentiles[name] = ({f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}
                             | {"min": float(values.min()), "max": float(values.max()),
                                "mean": float(values.mean())}) if len(values) else None
    return {
        "runs": len(rows),
        "failures": len(failed),
        "failure_rate": len(failed) / len(rows) if rows else 0.0,
        "failing_runs": [row["run"] for row in failed],
        "failing_messages": {str(row["run"]): row["message"] for row in failed},
        "percentiles_over_successful_runs": percentiles,
    }
