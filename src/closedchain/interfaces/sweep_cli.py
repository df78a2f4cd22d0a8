"""``closedchain sweep CONFIG.toml --n N --out DIR``: a Monte Carlo sweep of a scenario.

Writes, all-or-nothing (see :func:`.output.staged_output`):

* ``DIR/sweep.csv``: one row per run, the columns of
  :func:`closedchain.analysis.sweep.columns` (SI units; an empty cell where a failed run
  has no samples); with ``--table parquet``, ``DIR/sweep.parquet`` instead (typed
  columns, null for an empty cell, each column's meaning and unit in its field
  metadata; needs pyarrow: ``pip install 'closedchain[parquet]'``);
* ``DIR/summary.json``: percentiles of each metric over the completed runs (within their
  tolerances or not), their
  first-order sensitivities to the sampled parameters, failure rate, failing run
  indices and messages, seed, scheduler, wall time;
* ``DIR/figures/sweep.png``: histograms with percentiles, failure rate;
  ``DIR/figures/sensitivity.png``: first-order sensitivities of the metrics to the
  sampled parameters and the strongest dependences (see :mod:`.sweep_plots`);
* ``DIR/sweep.md``: a short report.

``--scheduler``: "processes" (default: one per core, forked once the rollouts are built;
threads where fork is unsafe), "threads" (one per core), "local" (a Dask LocalCluster),
"none" (this thread) or a Dask scheduler's address (beyond one machine): see
:func:`~closedchain.analysis.sweep.run_sweep`. The same ``--seed`` gives the same rows on
any of them; summary.json and the report name the one that ran.
``--force`` replaces an existing ``--out`` whole; ``--workers`` beyond the CPU cores is
capped, with a note. Exit status: 0 no run failed (runs out of tolerance are counted in the
report: a sweep studies them), 1 some runs failed (listed), 2 bad
input (:class:`~closedchain.errors.ConfigError`, raised to the caller), 130 Ctrl-C (the
workers stopped at once; the finished runs' rows and summary.json, with ``interrupted``
and ``runs_planned``, written; one line).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

from .._children import hold_sigint
from ..errors import ConfigError, Interrupted
from . import interrupts
from ._sweep_tables import TABLE_FORMATS, _json_ready, _pyarrow, write_csv, write_parquet
from .output import check_jobs, check_output, scenario_json, staged_output, write_json

__all__ = ["TABLE_FORMATS", "add_sweep_parser", "run_sweep_command", "write_csv", "write_parquet"]


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an ``add_subparsers()`` object; returns its parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        What ``ArgumentParser.add_subparsers()`` returned.

    Returns
    -------
    argparse.ArgumentParser
        The ``sweep`` parser (its ``--scheduler`` defaults to "processes").
    """
    sweep = subparsers.add_parser("sweep", help="Monte Carlo sweep of a scenario file with a [sweep] table")
    sweep.add_argument("config", type=Path, help="scenario file (TOML) with a [sweep] table")
    sweep.add_argument("--n", type=int, required=True, help="number of rollouts")
    sweep.add_argument("--out", required=True, type=Path, help="output folder")
    sweep.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out whole (default: refuse it unless empty)",
    )
    sweep.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sweep.add_argument(
        "--scheduler",
        default="processes",
        help="'processes' (default: processes forked from this one, one per core; threads "
        "where fork is unsafe), 'threads' (threads of this process, one per core), 'local' "
        "(a local Dask cluster, one worker process per core), 'none' (in this process, one "
        "thread) or a Dask scheduler address",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        default=None,
        help="threads or local-cluster workers (default: one per CPU core)",
    )
    sweep.add_argument(
        "--table",
        choices=TABLE_FORMATS,
        default="csv",
        help="per-run table: sweep.csv (default) or sweep.parquet (needs pyarrow)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    return sweep


def _by(counts: dict) -> str:
    """': 3 divergence_force, 1 singular' (empty for no runs)."""
    return (
        ": " + ", ".join(f"{n} {criterion or 'unknown'}" for criterion, n in counts.items()) if counts else ""
    )


def _report(name: str, summary: dict, args, elapsed: float, names: dict) -> str:
    from ..analysis.sweep import METRICS, PERCENTILES

    lines = [
        f"# Monte Carlo sweep: {name}",
        "",
        f"{summary['runs']} rollouts, seed {args.seed}, scheduler `{summary['scheduler']}`, "
        f"{elapsed:.1f} s wall time.",
        "",
        f"Failure rate: {100 * summary['failure_rate']:.2f} % ({summary['failures']} runs"
        f"{_by(summary['failures_by_criterion'])}).",
        "",
        f"Out of tolerance (completed, a tolerance missed): "
        f"{100 * summary['out_of_tolerance_rate']:.2f} % ({summary['out_of_tolerance']} "
        f"runs{_by(summary['out_of_tolerance_by_criterion'])}).",
        "",
        "![histograms](figures/sweep.png)",
        "",
        "Percentiles over the completed runs (SI units):",
        "",
        "| metric | " + " | ".join(f"p{q}" for q in PERCENTILES) + " | max |",
        "|---|" + "---|" * (len(PERCENTILES) + 1),
    ]
    for metric in METRICS:
        values = summary["percentiles_over_completed_runs"][metric]
        cells = (
            [f"{values[f'p{q}']:.4g}" for q in PERCENTILES] + [f"{values['max']:.4g}"]
            if values
            else ["-"] * (len(PERCENTILES) + 1)
        )
        lines.append(f"| {metric} | " + " | ".join(cells) + " |")
    correlation = summary["sensitivity_over_completed_runs"]
    if correlation:
        floor = max(values.get("floor", 0.0) for values in correlation.values())
        lines += [
            "",
            "First-order sensitivity S1 of each metric to each sampled parameter: the "
            "share of the metric's variance explained by that parameter alone (binned "
            f"estimate over the completed runs; a parameter it does not depend on "
            f"gives about {floor:.3f}):",
            "",
            "![sensitivity](figures/sensitivity.png)",
            "",
            "| parameter | " + " | ".join(METRICS) + " |",
            "|---|" + "---|" * len(METRICS),
        ]
        for parameter, values in correlation.items():
            lines.append(
                f"| {parameter} | "
                + " | ".join("-" if values[m] is None else f"{values[m]:.3f}" for m in METRICS)
                + " |"
            )
    if summary["failures"]:
        lines += ["", "Failing runs (index: message; all in summary.json):", ""]
        for run, message in list(summary["failing_messages"].items())[:50]:
            lines.append(f"- {run}: {message}")
    lines += ["", f"Columns of sweep.{getattr(args, 'table', 'csv')} (SI units):", ""]
    lines += [f"- `{column}`: {meaning}" for column, meaning in names.items()]
    return "\n".join(lines) + "\n"


def _write_table(folder: Path, table: str, rows: list[dict], names: dict) -> None:
    if table == "parquet":
        write_parquet(folder / "sweep.parquet", rows, names)
    else:
        write_csv(folder / "sweep.csv", rows, names)


def _interrupted(args, interrupt: Interrupted, scenario, table: str, force: bool, elapsed: float) -> int:
    """Ctrl-C: the finished runs' rows and their summary (``interrupted``, ``runs_planned``)
    written (no figures or report: they describe every run), one line, exit status 130."""
    from ..analysis.sweep import columns, scheduler_used, summarize

    interrupts.clear()
    rows, total = interrupt.finished, interrupt.total
    where = "nothing written"
    if rows:
        names = columns(scenario)
        with staged_output(args.out, force=force) as folder:
            _write_table(folder, table, rows, names)  # type: ignore[arg-type]  # a list of rows
            write_json(
                folder / "summary.json",
                _json_ready(
                    {
                        **summarize(rows),
                        "interrupted": True,
                        "runs_planned": total,
                        "seed": args.seed,
                        "scheduler": scheduler_used(args.scheduler),
                        "wall_time_s": elapsed,
                        "columns": names,
                        "scenario": scenario_json(scenario),
                    }
                ),
            )
        where = (
            f"their rows written to {args.out} (sweep.{table} and summary.json; no "
            "figures or report: they need every run)"
        )
    print(f"error: interrupted (Ctrl-C): {len(rows)} of {total} runs finished, {where}", file=sys.stderr)
    return 130


def _write_outputs(args, scenario, rows: list[dict], summary: dict, elapsed: float, figures) -> None:
    """The table, summary.json, the report and the figures, all or nothing; the figures
    drawn by ``figures`` (a :class:`._figure_process.FigureProcess`) while the rest is
    written, or here where there is none or it failed."""
    from ..analysis.sweep import columns
    from .sweep_plots import sweep_figures

    names = columns(scenario)
    with staged_output(args.out, force=getattr(args, "force", False)) as folder:
        try:
            handed = figures is not None and figures.draw(rows, summary, folder / "figures", scenario.name)
            with (
                contextlib.nullcontext()
                if handed
                else sweep_figures(rows, summary, folder / "figures", scenario.name)
            ):
                _write_table(folder, getattr(args, "table", "csv"), rows, names)  # while figures are drawn
                write_json(
                    folder / "summary.json",
                    _json_ready(
                        {
                            **summary,
                            "seed": args.seed,
                            "wall_time_s": elapsed,
                            "columns": names,
                            "scenario": scenario_json(scenario),
                        }
                    ),
                )
                (folder / "sweep.md").write_text(
                    _report(scenario.name, summary, args, elapsed, names), encoding="utf-8"
                )
            if handed and not figures.finish():  # drawn here again, raising what they raise
                with sweep_figures(rows, summary, folder / "figures", scenario.name):
                    pass
        except BaseException:
            if figures is not None:  # before the staging folder goes: nothing drawn into it
                figures.stop()
            raise


def run_sweep_command(args) -> int:
    """Run the ``sweep`` subcommand; returns the exit status (ConfigError on bad input).

    The analysis layer and the figures are imported here, not at module level, so that
    ``closedchain --help`` and the other commands' parsing stay light.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``sweep`` command line (:func:`add_sweep_parser`).

    Returns
    -------
    int
        0 no run failed, 1 some runs failed, 130 Ctrl-C (the finished runs written).

    Raises
    ------
    ConfigError
        A bad ``--n``, ``--workers``, ``--scheduler``, ``--table``, ``--out`` or sweep file.
    MissingDependencyError
        ``--table parquet`` without pyarrow, before the sweep.
    ClosedChainError
        :func:`~closedchain.analysis.sweep.run_sweep`'s (a path the chain cannot follow).
    """
    from ..analysis.sweep import load_sweep, run_sweep, scheduler_used, summarize
    from tqdm import tqdm

    from ._figure_process import MOST_RUNS, FigureProcess

    if isinstance(args.n, bool) or not isinstance(args.n, int) or args.n < 1:
        raise ConfigError(f"--n {args.n!r}: expected a positive integer")
    check_jobs(args, "--workers", "workers")
    workers = getattr(args, "workers", None)
    if not isinstance(args.scheduler, str) or not args.scheduler:
        raise ConfigError(
            f"--scheduler {args.scheduler!r}: expected 'processes', 'threads', 'local', 'none' or an address"
        )
    force = getattr(args, "force", False)
    check_output(args.out, force=force)
    table = getattr(args, "table", "csv")
    if table not in TABLE_FORMATS:
        raise ConfigError(f"--table {table!r}: expected one of {', '.join(TABLE_FORMATS)}")
    if table == "parquet":
        _pyarrow()  # before the sweep, not after it
    # forked before anything else runs: it imports matplotlib on the other core, then draws
    figures = FigureProcess.start() if args.n <= MOST_RUNS else None
    try:
        scenario, spec = load_sweep(args.config)
        used = scheduler_used(args.scheduler)  # "threads" for "processes" where fork is unsafe
        start = time.perf_counter()

        class Bar(tqdm):
            # no monitor thread (tqdm's default starts one, alive ~10 s after the bar): the
            # processes are forked only from a single-threaded process (sweep_plots._fork)
            monitor_interval = 0

        try:
            with Bar(
                total=args.n,
                desc=f"sweep {scenario.name}",
                unit="run",
                disable=args.quiet,
                file=sys.stderr,
                mininterval=0.2,
            ) as bar:

                def progress(done, total):
                    interrupts.check()  # a Ctrl-C CasADi swallowed, again
                    bar.update(done - bar.n)

                rows = run_sweep(
                    scenario,
                    spec,
                    args.n,
                    seed=args.seed,
                    scheduler=args.scheduler,
                    workers=workers,
                    progress=progress,
                )
        except Interrupted as interrupt:
            with hold_sigint():  # a second Ctrl-C does not cut the finished rows' writing short
                return _interrupted(args, interrupt, scenario, table, force, time.perf_counter() - start)
        elapsed = time.perf_counter() - start
        summary = {**summarize(rows), "scheduler": used}
        _write_outputs(args, scenario, rows, summary, elapsed, figures)
    finally:
        if figures is not None:
            figures.stop()  # no orphan: an error, a Ctrl-C (a no-op once it has finished)
    print(
        f"wrote {args.out}/sweep.md ({summary['runs']} runs, {summary['failures']} failed, "
        f"{summary['out_of_tolerance']} out of tolerance) in {elapsed:.1f} s"
    )
    if summary["failures"]:
        shown = ", ".join(map(str, summary["failing_runs"][:20]))
        print(
            f"error: {summary['failures']} runs failed: {shown}{' ...' if summary['failures'] > 20 else ''}",
            file=sys.stderr,
        )
        return 1
    return 0
