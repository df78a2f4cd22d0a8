"""Command line: ``closedchain reproduce`` and ``closedchain simulate``.

Exit status: 0 success; 2 bad input (one line on stderr naming the value; no
output written); 1 a run that started but failed (its results are written,
with the failure in ``metrics.json``).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from importlib import metadata
from pathlib import Path

from tqdm import tqdm

from ..analysis.claims import evaluate_claims
from ..analysis.config import load_scenario
from ..analysis.report import claims_json, render_report
from ..analysis.reproduction import run_reproduction
from ..analysis.scenario import run_scenario
from ..errors import ClosedChainError, ParameterError
from .output import staged_output, write_json, write_run
from .plots import paper_figures, run_overview

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="closedchain",
        description="Trajectory and interaction-force control of closed kinematic chains "
                    "(Yun & Kumar 1991).")
    parser.add_argument("--version", action="version",
                        version=f"closedchain {metadata.version('closedchain')}")
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser("reproduce", help="run the paper's Section IV and write a report")
    reproduce.add_argument("--out", required=True, type=Path, help="output folder")
    reproduce.add_argument("--quiet", action="store_true", help="no progress bar")
    reproduce.add_argument("--jobs", type=int, default=None,
                           help="processes (default: one per CPU core)")
    simulate = commands.add_parser("simulate", help="run a scenario file (TOML)")
    simulate.add_argument("config", type=Path, help="scenario file (TOML)")
    simulate.add_argument("--out", required=True, type=Path, help="output folder")
    simulate.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _versions() -> dict[str, str]:
    names = ("closedchain", "numpy", "scipy", "casadi", "control")
    return {name: metadata.version(name) for name in names}


def _reproduce(args) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise ParameterError(f"--jobs {args.jobs}: expected at least 1")
    start = time.perf_counter()
    with tqdm(total=1, desc="reproduce", unit="run", disable=args.quiet, file=sys.stderr) as bar:
        def progress(name, done, total):
            bar.total = total
            bar.n = done
            bar.set_postfix_str(name)
            bar.refresh()
        reproduction = run_reproduction(workers=args.jobs, progress=progress)
    claims = evaluate_claims(reproduction)
    with staged_output(args.out) as folder:
        for name, run in reproduction.runs.items():
            write_run(folder / name, run)
        figures_folder = folder / "figures"
        figures_folder.mkdir()
        figures = [(f"figures/{name}", caption)
                   for name, caption in paper_figures(reproduction, figures_folder)]
        write_json(folder / "claims.json", claims_json(claims))
        _write_mass_csv(folder / "mass_study.csv", reproduction)
        report = render_report(reproduction, claims, figures=figures,
                               elapsed_s=time.perf_counter() - start, versions=_versions())
        (folder / "report.md").write_text(report, encoding="utf-8")
    failed = [name for name, run in reproduction.runs.items() if not run.result.success]
    print(f"wrote {args.out}/report.md ({len(reproduction.runs)} runs, "
          f"{sum(c.verdict == 'holds' for c in claims)}/{len(claims)} claims hold) in "
          f"{time.perf_counter() - start:.1f} s")
    for name in failed:
        print(f"error: run {name} failed: {reproduction.runs[name].result.message}", file=sys.stderr)
    return 1 if failed else 0


def _write_mass_csv(path: Path, reproduction) -> None:
    rows = reproduction.mass_rows("line") + reproduction.mass_rows("circle")
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: " ".join(map(str, v)) if isinstance(v, list) else v
                             for k, v in row.items()})


def _simulate(args) -> int:
    scenario = load_scenario(args.config)
    with tqdm(total=1, desc=scenario.name, unit="sample", disable=args.quiet,
              file=sys.stderr, mininterval=0.2) as bar:
        def progress(done, total):
            bar.total = total
            bar.update(done - bar.n)
        try:
            run = run_scenario(scenario, progress=progress)
        except ClosedChainError as error:
            raise type(error)(f"{args.config}: {error}") from None
    with staged_output(args.out) as folder:
        write_run(folder, run)
        run_overview(run, folder / "overview.png", f"{scenario.name}")
    if not run.result.success:
        print(f"error: {run.result.message} (results up to the failure written to {args.out})",
              file=sys.stderr)
        return 1
    m = run.metrics
    print(f"wrote {args.out}: on path from t = {m['settle_time_path_s']} s, max tracking error "
          f"after 0.5 s {m['tracking_max_after_0.5s_m']} m, max force error after 0.1 s "
          f"{m['force_error_max_after_0.1s_N']} N")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``closedchain`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    handler = {"reproduce": _reproduce, "simulate": _simulate}[args.command]
    try:
        return handler(args)
    except ClosedChainError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except NotADirectoryError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
