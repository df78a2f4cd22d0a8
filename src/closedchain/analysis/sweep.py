"""Monte Carlo sweeps of a scenario: distributions in a ``[sweep]`` table, compiled rollouts.

A sweep file is a scenario file (see :mod:`.config`) with one more table::

    [sweep]
    object_mass = {uniform = [5.0, 15.0]}                  # kg, the PLANT's object mass
    object_inertia = {uniform = [0.014, 0.042]}            # kg m^2, the PLANT's (rigid only)
    initial_position = {normal = [[0.05, 0.05], 0.01]}     # m: mean (2,), std (scalar or (2,))
    force_setpoint = {uniform = [[0.5, 1.0], [1.5, 2.0]]}  # N: low (2,), high (2,)
    control_period = {choice = [0.001, 0.002]}             # s
    input_delay = {uniform = [0.0, 0.002]}                 # s, >= 0
    sensor_noise = {angle_std = 1e-4, rate_std = {uniform = [0.0, 2e-3]}}  # rad, rad/s

Every key is optional (a missing one keeps the scenario's value). A value is a constant (a
number, or a list for the two vectors: pose_size initial coordinates, n_int set-points; a
pair on the paper's five-bar) or a one-key table: ``uniform = [low, high]``,
``normal = [mean, std]`` or ``choice = [v1, v2, ...]`` (for the vectors, low/high/mean/std
may each be a number or a list). ``sensor_noise`` is white Gaussian noise added to every
measured joint angle (std ``angle_std``) and rate (std ``rate_std``) the controller sees at
each sample; the plant itself is noise-free. Each std is drawn once per run (a constant or a
uniform/choice distribution, >= 0).

Sampling: run ``i`` of seed ``s`` draws from ``numpy.random.default_rng([s, i])`` in a
fixed order (mass, initial position, set-point, period, angle std, rate std, the noise
sequence, the input delay, then the inertia; a constant draws nothing), so a run's
parameters and metrics do not depend on how the runs are split into chunks or on which
worker (or thread) runs them.

Engine: :mod:`.sweep_engine` (the compiled rollouts, and how a failed run is detected).
Per-run metrics (SI units; NaN in memory, an empty cell in sweep.csv, where a failed run
has no samples there): see :func:`columns`.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np

from ..errors import ConfigError, ParameterError
from ._sweep_dask import LOCAL_CLUSTER_CONFIG, run_dask
from ._sweep_processes import run_processes, scheduler_used
from ._sweep_threads import run_serial, run_threads
from .path_checks import check_path, check_start
from .scenario import Scenario
from .sweep_engine import run_chunk, run_one, warm
from .sweep_spec import (
    DEFAULT_CHUNK,
    METRICS,
    PERCENTILES,
    Distribution,
    RunParameters,
    SweepSpec,
    columns,
    load_sweep,
    parameter_columns,
    parse_sweep,
    sample_run,
)

__all__ = [
    "COMPLETED",
    "LOCAL_CLUSTER_CONFIG",
    "METRICS",
    "NOT_PARAMETERS",
    "PERCENTILES",
    "columns",
    "parameter_columns",
    "SENSITIVITY_BINS",
    "THRESHOLD_SIGMAS",
    "Distribution",
    "RunParameters",
    "SweepSpec",
    "chunks",
    "explained_variance",
    "noise_threshold",
    "load_sweep",
    "parse_sweep",
    "run_chunk",
    "run_one",
    "run_sweep",
    "sample_run",
    "scheduler_used",
    "sensitivity",
    "summarize",
    "warm_sweep",
]


#: Most runs of one sweep (the rows are held in memory: ~1 kB each).
MAX_RUNS = 10**8


def chunks(n: int, size: int = DEFAULT_CHUNK) -> list[range]:
    """0 .. n-1 in consecutive ranges of at most ``size``.

    Parameters
    ----------
    n, size : int

    Returns
    -------
    list of range
    """
    return [range(start, min(start + size, n)) for start in range(0, n, size)]


def warm_sweep(scenario: Scenario, spec: SweepSpec) -> dict:
    """:func:`.sweep_engine.warm` for the periods the spec can draw: compiles (or loads
    from the disk cache) what the sweep's runs call, and returns the state a worker
    installs (``sweep_engine.install(scenario, state)``); public for the benchmarks.

    Parameters
    ----------
    scenario : Scenario
    spec : SweepSpec

    Returns
    -------
    dict
    """
    return warm(scenario, spec.periods(), spec.delays())


def run_sweep(
    scenario: Scenario,
    spec: SweepSpec,
    n: int,
    *,
    seed: int = 0,
    scheduler: str | None = "processes",
    workers: int | None = None,
    chunk_size: int = DEFAULT_CHUNK,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Rows of runs 0 .. n-1 (sorted by run index; the same for every scheduler).

    Parameters
    ----------
    scenario : Scenario
        Its desired path (and a constant initial position) is checked before any run.
    spec : SweepSpec
    n, seed : int
        Runs, 1 to ``MAX_RUNS`` (1e8); the seed, >= 0.
    scheduler : str or None
        "processes" (the default: ``workers`` processes forked from this one after the
        warm-up, :mod:`._sweep_processes`; "threads" where forking is not safe, see
        :func:`scheduler_used`), "threads" (``workers`` threads of this process, which
        run the compiled rollouts in parallel, as the rollout releases the GIL:
        :mod:`._sweep_threads`), "none" or None (in this process, one thread),
        "local" (a new Dask LocalCluster of ``workers`` single-threaded processes) or
        the address of an existing Dask scheduler ("tcp://host:8786").
    workers : int or None
        Threads or local-cluster workers; None: one per CPU core.
    chunk_size : int
        Most runs of a unit of work (:func:`chunks`).
    progress : callable or None
        ``progress(done, total)``, in runs, from this thread.

    Returns
    -------
    list of dict
        One row per run (:func:`columns`), sorted by ``"run"``.

    Raises
    ------
    ConfigError
        ``n`` or ``seed`` not an integer in range; Dask not installed, or its scheduler
        not reachable (``scheduler`` "local" or an address).
    UnreachableError, SingularConfigurationError, ParameterError
        The desired path or a constant start fails :mod:`.path_checks`.
    Interrupted
        Ctrl-C (``finished``: the rows done before it, sorted; ``total``: n), once the
        threads have finished their rows or a local cluster's workers are stopped.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_RUNS:
        raise ConfigError(f"--n {n!r}: expected a positive integer, at most {MAX_RUNS:.0e}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed {seed!r}: expected a non-negative integer")
    check_path(scenario)  # the fixed desired path: bad input, not n failed runs
    if spec.initial_position.kind == "constant":
        check_start(scenario, spec.initial_position.args[0])
    parts = chunks(n, chunk_size)
    job = (scenario, spec, seed, parts, n)
    if scheduler in (None, "none"):
        rows = run_serial(*job, progress, lambda: warm_sweep(scenario, spec))
    elif scheduler in ("processes", "threads"):
        run = run_processes if scheduler == "processes" else run_threads
        rows = run(*job, workers, progress, lambda: warm_sweep(scenario, spec))
    else:
        rows = run_dask(*job, scheduler, workers, progress, lambda: warm_sweep(scenario, spec))
    rows.sort(key=lambda row: row["run"])
    return rows


#: The statuses of a run that ran to its end (within its tolerances or not): its metrics
#: describe the whole run.
COMPLETED = ("success", "out_of_tolerance")

#: Columns of a row that are not sampled parameters.
NOT_PARAMETERS = ("run", "status", "samples", "failure_time_s", "criterion", "message", *METRICS)


#: Most bins of :func:`sensitivity`'s estimate (fewer for few runs: >= 10 runs per bin).
SENSITIVITY_BINS = 20


def _bins(x: np.ndarray) -> np.ndarray:
    """Bin label of each x: one bin per value for a parameter with few distinct values,
    else equal-count (quantile) bins: at most SENSITIVITY_BINS, at least 3 (so a V-shaped
    dependence shows), and ~10 runs or more each where there are 30 runs or more."""
    count = int(min(SENSITIVITY_BINS, max(3, len(x) // 10)))
    unique = np.unique(x)
    if len(unique) <= count:
        return np.searchsorted(unique, x)
    edges = np.quantile(x, np.linspace(0.0, 1.0, count + 1)[1:-1])
    return np.searchsorted(edges, x, side="right")


def explained_variance(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(S1, floor): the fraction of Var(y) explained by x alone, Var(E[y | x]) / Var(y),
    in [0, 1], estimated by binning x (:func:`_bins`); and its value expected for a y
    that does not depend on x at all, (bins - 1) / (n - 1). Unlike a (rank) correlation
    it sees dependences that are not monotonic (the tracking offset grows with
    |m - m_nominal|).

    Parameters
    ----------
    x : array_like, shape (n,)
        A parameter's values (any unit), finite; n >= 2.
    y : array_like, shape (n,)
        A metric's values (any unit), finite, not constant.

    Returns
    -------
    s1, floor : float
        Dimensionless, S1 in [0, 1].

    Raises
    ------
    ParameterError
        x and y not of one shape (n,) with n >= 2, not finite, or y constant.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.ndim != 1 or x.shape != y.shape or len(x) < 2:
        raise ParameterError(
            f"explained_variance: expected x and y of one shape (n,), n >= 2; got {x.shape} and {y.shape}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))) or np.ptp(y) == 0.0:
        raise ParameterError("explained_variance: expected finite x and y and a y that varies")
    labels = _bins(x)
    counts = np.bincount(labels)
    used = counts > 0
    means = np.bincount(labels, weights=y)[used] / counts[used]
    between = float(np.sum(counts[used] * (means - y.mean()) ** 2)) / len(y)
    return min(1.0, between / float(np.var(y))), (used.sum() - 1) / (len(y) - 1)


#: Standard deviations above the floor at which an S1 counts as an effect (see
#: :func:`noise_threshold`).
THRESHOLD_SIGMAS = 3.0


def noise_threshold(floor: float, runs: int, *, sigmas: float = THRESHOLD_SIGMAS) -> float:
    """The S1 above which a dependence is evidence of an effect: the floor plus ``sigmas``
    standard deviations of S1 for a metric unrelated to the parameter.

    For y independent of x (and normal), the binned estimate Var(E[y|x]) / Var(y) over
    b bins and n runs is the between-groups share of a one-way analysis of variance:
    Beta((b - 1)/2, (n - b)/2), mean (b - 1)/(n - 1) (the floor) and variance
    a c / ((a + c)^2 (a + c + 1)) with a = (b - 1)/2, c = (n - b)/2.

    Parameters
    ----------
    floor : float
        From :func:`explained_variance` (dimensionless).
    runs : int
        n, >= 3.
    sigmas : float

    Returns
    -------
    float
        The threshold S1 (dimensionless).
    """
    a = floor * (runs - 1) / 2.0
    c = (runs - 1) / 2.0 - a
    return floor + sigmas * math.sqrt(a * c / ((a + c) ** 2 * (a + c + 1.0)))


def sensitivity(rows: Iterable[dict]) -> dict:
    """First-order sensitivity of each metric to each sampled parameter over the
    completed runs (:data:`COMPLETED`): ``{parameter: {metric: S1}}``, S1 in [0, 1] from
    :func:`explained_variance`; ``"floor"`` per parameter is the S1 expected of a metric
    that does not depend on it, and ``"threshold"`` (:func:`noise_threshold`) the S1 above
    which a dependence is an effect rather than that noise. Parameters constant over the
    runs are left out; S1 is None where fewer than 3 runs have the metric, or the metric
    or the parameter is constant over the runs that have it.

    Parameters
    ----------
    rows : iterable of dict
        :func:`run_sweep`'s rows.

    Returns
    -------
    dict
        ``{parameter: {metric: S1 or None, "floor": float, "threshold": float}}``, all
        dimensionless ("floor" and "threshold" where a metric has an S1).
    """
    rows = list(rows)
    good = [row for row in rows if row["status"] in COMPLETED]
    table: dict = {}
    parameters = [key for key in (rows[0] if rows else {}) if key not in NOT_PARAMETERS]
    for parameter in parameters:
        x = np.array([row[parameter] for row in good], float)
        if len(x) < 3 or np.ptp(x) == 0.0:
            continue
        table[parameter] = {}
        for metric in METRICS:
            y = np.array([row[metric] for row in good], float)
            keep = np.isfinite(y)
            if keep.sum() < 3 or np.ptp(x[keep]) == 0.0 or np.ptp(y[keep]) == 0.0:
                table[parameter][metric] = None
                continue
            table[parameter][metric], floor = explained_variance(x[keep], y[keep])
            table[parameter]["floor"] = max(floor, table[parameter].get("floor", 0.0))
            table[parameter]["threshold"] = max(
                noise_threshold(floor, int(keep.sum())), table[parameter].get("threshold", 0.0)
            )
    return table


def _counts(rows: list[dict]) -> dict[str, int]:
    """Runs per criterion (the rows' ``criterion``), most frequent first."""
    counts: dict[str, int] = {}
    for row in rows:
        counts[row.get("criterion", "")] = counts.get(row.get("criterion", ""), 0) + 1
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def summarize(rows: Iterable[dict]) -> dict:
    """Percentiles of each metric over the completed runs (:data:`COMPLETED`), the failure
    rate and failing runs (status "failed"), the runs out of tolerance.

    Parameters
    ----------
    rows : iterable of dict
        :func:`run_sweep`'s rows.

    Returns
    -------
    dict
        summary.json's entries: ``runs``, ``failures``, ``failure_rate``, ``failing_runs``,
        ``failing_messages``, ``failures_by_criterion``, ``out_of_tolerance`` (and its
        ``_rate``, ``_runs``, ``_by_criterion``), ``percentiles_over_completed_runs``
        (``{metric: {"p5" .. "p99", "min", "max", "mean"} or None}``, in the metric's SI
        unit) and ``sensitivity_over_completed_runs`` (:func:`sensitivity`).
    """
    rows = list(rows)
    failed = [row for row in rows if row["status"] not in COMPLETED]
    good = [row for row in rows if row["status"] in COMPLETED]
    missed = [row for row in rows if row["status"] == "out_of_tolerance"]
    percentiles = {}
    for name in METRICS:
        values = np.array([row[name] for row in good], float)
        values = values[np.isfinite(values)]
        percentiles[name] = (
            (
                {f"p{q}": float(np.percentile(values, q)) for q in PERCENTILES}
                | {"min": float(values.min()), "max": float(values.max()), "mean": float(values.mean())}
            )
            if len(values)
            else None
        )
    return {
        "runs": len(rows),
        "failures": len(failed),
        "failure_rate": len(failed) / len(rows) if rows else 0.0,
        "failing_runs": [row["run"] for row in failed],
        "failing_messages": {str(row["run"]): row["message"] for row in failed},
        "failures_by_criterion": _counts(failed),
        "out_of_tolerance": len(missed),
        "out_of_tolerance_rate": len(missed) / len(rows) if rows else 0.0,
        "out_of_tolerance_runs": [row["run"] for row in missed],
        "out_of_tolerance_by_criterion": _counts(missed),
        "percentiles_over_completed_runs": percentiles,
        "sensitivity_over_completed_runs": sensitivity(rows),
    }
