"""``closedchain validate FILE3D.toml [...] --out DIR`` for 3-D scenario files
(:func:`closedchain.analysis.mechanism3d_file.is_3d_document` decides which are 3-D).

Every file is read and checked first (:mod:`closedchain.analysis.config3d`,
:mod:`closedchain.analysis.path_checks3d`): a bad one is one line, exit 2, nothing
written; planar and 3-D files are not mixed in one call. Then each scenario runs on the
reduced plant and every installed engine (:func:`~closedchain.analysis.validation.
study3d.run_validation_3d`; ``--jobs`` processes, default 1: in one process each
scenario's controller is built once for its three runs), and ``--out`` gets
``validation3d.md`` (the agreement table, :mod:`closedchain.analysis.validation.
report3d`), ``agreement3d.csv`` / ``agreement3d.json`` (one row per check: scenario,
compared, quantity (its name ends in its SI unit), unit, value, bound, bound_rule,
verdict), ``runs3d.csv`` (scenario, plant, status, samples, simulated_s, message) and a
run folder ``{scenario}_{plant}`` per run (as ``closedchain simulate`` writes it, without
``overview.png``). Exit status: 0 when every run succeeded and every check is within its
bound; 1 when a run did not complete; 3 when a check exceeds its bound (each said on
stderr); 130 for Ctrl-C (the finished run folders written).
"""

from __future__ import annotations

import csv
import sys
import time

from ..errors import ClosedChainError, ConfigError, Interrupted, ParameterError
from . import interrupts
from .output import check_jobs, staged_output, write_json
from .progress import run_bar

__all__ = ["validate_3d_command"]


def _scenarios(paths, documents) -> dict:
    """name -> Scenario3D of every file, each checked before any run (one line naming it)."""
    from ..analysis.config3d import parse_scenario_3d
    from ..analysis.mechanism3d_file import is_3d_document
    from ..analysis.path_checks3d import check_scenario_3d

    scenarios = {}
    for path, document in zip(paths, documents):
        if not is_3d_document(document):
            raise ConfigError(
                f"{path}: a planar scenario among 3-D ones: validate the planar "
                "and the 3-D files in separate calls"
            )
        scenario = parse_scenario_3d(document, source=str(path), folder=path.parent)
        try:
            check_scenario_3d(scenario)  # bad input before any run
        except ClosedChainError as error:
            raise type(error)(f"{path}: {error}") from None
        if scenario.name in scenarios:
            raise ParameterError(f"{path}: scenario name {scenario.name!r} given twice")
        scenarios[scenario.name] = scenario
    return scenarios


def _write_rows(path, rows: list[dict]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)


def _write_runs(folder, runs: dict) -> None:
    from .simulate3d import write_run_3d

    for name, run in runs.items():
        (folder / name).mkdir()
        write_run_3d(folder / name, run)


def validate_3d_command(args, documents: list[dict]) -> int:
    """Validate the 3-D scenario ``documents`` (read from ``args.scenarios``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (scenarios, out, force, quiet, jobs).
    documents : list of dict
        The parsed TOML files, in the order of ``args.scenarios``.

    Returns
    -------
    int
        The exit status: 0 every check within its bound, 1 a run failed, 3 a bound
        exceeded, 130 interrupted.
    """
    from ..analysis.validation.report3d import render_validation_3d
    from ..analysis.validation.study3d import ENGINES, available_plants_3d, run_validation_3d

    check_jobs(args)
    start = time.perf_counter()
    scenarios = _scenarios(args.scenarios, documents)
    plants = available_plants_3d()
    missing = [engine for engine in ENGINES if engine not in plants]
    for engine in missing:
        print(
            f"note: {engine} is not installed (pip install 'closedchain[{engine}]'); its runs are skipped",
            file=sys.stderr,
        )
    try:
        with run_bar("validate", args.quiet) as progress:
            validation = run_validation_3d(
                scenarios, plants=plants, workers=args.jobs or 1, progress=progress
            )
    except Interrupted as interrupt:
        interrupts.clear()
        done = len(interrupt.finished)
        if done:
            with staged_output(args.out, force=args.force) as folder:
                _write_runs(folder, interrupt.finished)
        print(
            f"error: interrupted (Ctrl-C): {done} of {interrupt.total} runs finished, "
            f"{'their run folders written to ' + str(args.out) if done else 'nothing written'}"
            " (no table: it needs every run)",
            file=sys.stderr,
        )
        return 130
    rows = validation.rows()
    with staged_output(args.out, force=args.force) as folder:
        _write_runs(folder, validation.runs)
        _write_rows(folder / "agreement3d.csv", rows)
        write_json(folder / "agreement3d.json", rows)
        _write_rows(folder / "runs3d.csv", validation.run_rows())
        (folder / "validation3d.md").write_text(
            render_validation_3d(validation, missing=missing, elapsed_s=time.perf_counter() - start),
            encoding="utf-8",
        )
    exceeded = [row for row in rows if row["verdict"] == "exceeds"]
    print(
        f"wrote {args.out}/validation3d.md ({len(validation.runs)} runs on "
        f"{', '.join(validation.plants)}; {len(rows) - len(exceeded)} of {len(rows)} checks "
        f"within their bounds or n/a) in {time.perf_counter() - start:.1f} s"
    )
    status = 0
    for row in validation.run_rows():
        if row["status"] not in ("success", "out_of_tolerance"):
            print(
                f"error: run {row['scenario']}_{row['plant']} {row['status']}: {row['message']}",
                file=sys.stderr,
            )
            status = 1
    for row in exceeded:
        print(
            f"error: {row['scenario']}: {row['compared']} {row['quantity']} = "
            f"{row['value']:.3g} exceeds its bound {row['bound']:.3g} ({row['bound_rule']})",
            file=sys.stderr,
        )
    return status or (3 if exceeded else 0)
