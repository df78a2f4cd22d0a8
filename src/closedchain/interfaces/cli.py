"""Command line: ``closedchain reproduce | simulate | validate | compare | animate | view |
sweep``.

Exit status: 0 success; 2 bad input (one line on stderr naming the value; no
output written); 1 a run that started but failed (its results are written,
with the failure in ``metrics.json``); 3 a run that completed but missed a tolerance
(``simulate``; see :mod:`closedchain.simulation.limits`; ``validate`` of 3-D files: a
check over its bound, :mod:`.validate3d`); 130 interrupted by Ctrl-C
(SIGINT: one line; what was finished is written, see each command). The studies
(``reproduce``, ``validate``) exit 1 only when one of their essential runs fails; their
other runs' failures are findings, reported as notes.

``--out`` is checked, probed and locked before any work (see :mod:`.output`); an
existing non-empty one is refused unless ``--force``, which replaces it whole.
"""

from __future__ import annotations

import contextlib
import csv
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import ClosedChainError, ConfigError, Interrupted, ParameterError, is_interrupt
from . import compare3d, interrupts
from .output import check_jobs, check_output, output_lock, staged_output, write_json, write_run
from .progress import run_bar as _run_bar
from ._parser import PLANTS, build_parser as _parser
from ._simulate_cli import _simulate
from .sweep_cli import run_sweep_command

__all__ = ["main"]


def _versions() -> dict[str, str]:
    from importlib import metadata

    names = ("closedchain", "numpy", "scipy", "casadi", "control")
    return {name: metadata.version(name) for name in names}


def _write_runs_and_figures(folder: Path, runs: dict, draw, study) -> list[tuple[str, str]]:
    """One folder per run, then ``draw(study, folder/figures)``; returns (path, caption) pairs
    relative to ``folder``, as the reports link them."""
    for name, run in runs.items():
        write_run(folder / name, run)
    figures_folder = folder / "figures"
    figures_folder.mkdir()
    return [(f"figures/{name}", caption) for name, caption in draw(study, figures_folder)]


def _interrupted(
    args, interrupt: Interrupted, write, what: str, note: str = "no report: it needs every run"
) -> int:
    """Ctrl-C during a batch: the finished runs written by ``write(folder)`` (when there
    are any), one line, exit status 130."""
    interrupts.clear()
    done = len(interrupt.finished)
    where = "nothing written"
    if done:
        with staged_output(args.out, force=args.force) as folder:
            write(folder)
        where = f"{what} written to {args.out} ({note})"
    print(f"error: interrupted (Ctrl-C): {done} of {interrupt.total} runs finished, {where}", file=sys.stderr)
    return 130


def _write_finished_runs(runs: dict):
    def write(folder):
        for name, run in runs.items():
            write_run(folder / name, run)

    return write


def _reproduce(args) -> int:
    from ..analysis.reproduction import claims_json, evaluate_claims, render_report, run_reproduction
    from .plots import paper_figures

    check_jobs(args)
    start = time.perf_counter()
    try:
        with _run_bar("reproduce", args.quiet) as progress:
            reproduction = run_reproduction(workers=args.jobs, progress=progress)
    except Interrupted as interrupt:
        return _interrupted(args, interrupt, _write_finished_runs(interrupt.finished), "their run folders")
    claims = evaluate_claims(reproduction)
    with staged_output(args.out, force=args.force) as folder:
        figures = _write_runs_and_figures(folder, reproduction.runs, paper_figures, reproduction)
        write_json(folder / "claims.json", claims_json(claims))
        _write_mass_csv(folder / "mass_study.csv", reproduction)
        report = render_report(
            reproduction, claims, figures=figures, elapsed_s=time.perf_counter() - start, versions=_versions()
        )
        (folder / "report.md").write_text(report, encoding="utf-8")
    print(
        f"wrote {args.out}/report.md ({len(reproduction.runs)} runs, "
        f"{sum(c.verdict == 'holds' for c in claims)}/{len(claims)} claims hold) in "
        f"{time.perf_counter() - start:.1f} s"
    )
    return _study_status(reproduction.runs, essential=("line", "circle"))


def _study_status(runs: dict, essential) -> int:
    """A study's exit status: 1 when one of its ``essential`` runs (the paper's paths, the
    agreement runs) failed; the other runs are findings (a 30 kg load that loses the
    circle), said on stderr as notes with their status."""
    status = 0
    for name, run in runs.items():
        if run.result.success:
            continue
        essential_run = name in essential and not run.result.completed
        status = 1 if essential_run else status
        print(
            f"{'error' if essential_run else 'note'}: run {name} {run.result.status.value}: "
            f"{run.result.message}",
            file=sys.stderr,
        )
    return status


def _write_mass_csv(path: Path, reproduction) -> None:
    _write_rows(path, reproduction.mass_rows("line") + reproduction.mass_rows("circle"))


def _write_rows(path: Path, rows: list[dict]) -> None:
    """A CSV of dict rows (lists joined by spaces); SI units as named in the keys."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: " ".join(map(str, v)) if isinstance(v, list) else v for k, v in row.items()})


def _validate(args) -> int:
    from ..analysis.config import is_3d_document, read_toml

    documents = [read_toml(path) for path in args.scenarios]
    if any(map(is_3d_document, documents)):  # 3-D files: interfaces.validate3d
        from .validate3d import validate_3d_command

        return validate_3d_command(args, documents)
    from ..analysis.validation import available_plants, render_validation, run_validation
    from .plots import validation_figures

    check_jobs(args)
    start = time.perf_counter()
    plants = available_plants()
    missing = [kind for kind in PLANTS if kind not in plants]
    for kind in missing:
        print(
            f"note: {kind} is not installed (pip install 'closedchain[{kind}]'); its runs are skipped",
            file=sys.stderr,
        )
    scenarios = None
    if args.scenarios:
        from ..analysis.config import load_scenario
        from ..analysis.path_checks import check_scenario

        scenarios = {}
        for path in args.scenarios:
            scenario = load_scenario(path)
            try:
                check_scenario(scenario)  # bad input before any run
            except ClosedChainError as error:
                raise type(error)(f"{path}: {error}") from None
            if scenario.name in scenarios:
                raise ParameterError(f"{path}: scenario name {scenario.name!r} given twice")
            scenarios[scenario.name] = scenario
    try:
        with _run_bar("validate", args.quiet) as progress:
            validation = run_validation(scenarios, plants=plants, workers=args.jobs, progress=progress)
    except Interrupted as interrupt:
        return _interrupted(args, interrupt, _write_finished_runs(interrupt.finished), "their run folders")
    with staged_output(args.out, force=args.force) as folder:
        figures = _write_runs_and_figures(folder, validation.runs, validation_figures, validation)
        _write_rows(folder / "agreement.csv", validation.agreement_rows())
        if validation.link_masses:
            _write_rows(folder / "link_mass.csv", validation.link_mass_rows())
        if validation.heavy_rows():
            _write_rows(folder / "heavy_links.csv", validation.heavy_rows())
        (folder / "validation.md").write_text(
            render_validation(
                validation, figures=figures, missing=missing, elapsed_s=time.perf_counter() - start
            ),
            encoding="utf-8",
        )
    print(
        f"wrote {args.out}/validation.md ({len(validation.runs)} runs on "
        f"{', '.join(validation.plants)}) in {time.perf_counter() - start:.1f} s"
    )
    agreement = [f"{name}_{plant}" for name in validation.names for plant in validation.plants]
    return _study_status(validation.runs, essential=agreement)


def _compare(args) -> int:
    if args.config is not None:  # a 3-D scenario file: .compare3d
        return compare3d.compare_3d_command(args)
    if args.plant is not None:
        raise ConfigError(
            f"--plant {args.plant} without a scenario file: expected a 3-D file "
            "(the planar comparison runs its own grid on the reduced plant)"
        )
    from ..analysis.comparison import (
        CaseResult,
        comparison_claims,
        plan_cases,
        render_comparison,
        run_comparison,
    )
    from ..analysis.reproduction import claims_json
    from .comparison_plots import comparison_figures

    check_jobs(args)
    start = time.perf_counter()
    grid: dict[str, Any] = (
        dict(masses=(1.0, 20.0), periods=(1e-3, 5e-3, 20e-3), delays=(0.0, 2e-3)) if args.quick else {}
    )
    try:
        with _run_bar("compare", args.quiet) as progress:
            comparison = run_comparison(
                cases=plan_cases(**grid), workers=args.jobs, progress=progress, extras=True
            )
    except Interrupted as interrupt:
        finished = interrupt.finished
        return _interrupted(
            args,
            interrupt,
            lambda folder: _write_rows(
                folder / "comparison.csv",
                [
                    {k: v for k, v in r.metrics.items() if k not in ("saturation", "message")}
                    for r in finished.values()
                    if isinstance(r, CaseResult)
                ],
            ),  # not the extras
            "their rows of comparison.csv",
        )
    claims = comparison_claims(comparison)
    with staged_output(args.out, force=args.force) as folder:
        figures = _write_runs_and_figures(folder, {}, comparison_figures, comparison)
        _write_rows(
            folder / "comparison.csv",
            [
                {k: v for k, v in row.items() if k not in ("saturation", "message")}
                for row in comparison.rows()
            ],
        )
        write_json(folder / "comparison_claims.json", claims_json(claims))
        (folder / "comparison.md").write_text(
            render_comparison(comparison, claims, figures=figures, elapsed_s=time.perf_counter() - start),
            encoding="utf-8",
        )
    print(
        f"wrote {args.out}/comparison.md ({len(comparison.results)} runs) in "
        f"{time.perf_counter() - start:.0f} s"
    )
    return 0


def _animate(args) -> int:
    from .animate import animate_run

    frames = animate_run(args.run_dir, args.out, fps=args.fps, speed=args.speed)
    print(f"wrote {args.out} ({frames} frames)")
    return 0


def _view(args) -> int:
    """Serve a 3-D run folder with :func:`~.viewer3d.view_3d` until Ctrl-C."""
    from ..analysis.run3d_files import load_run_3d
    from .animate import run_status
    from .viewer3d import view_3d

    if not 1 <= args.port <= 65535:
        raise ParameterError(f"--port {args.port}: expected 1 to 65535")
    mechanism, result = load_run_3d(args.run_dir)
    print(f"serving {args.run_dir} at http://{args.host}:{args.port} (Ctrl-C ends it)")
    view_3d(result, mechanism, port=args.port, host=args.host, status=run_status(args.run_dir))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``closedchain`` command; returns the exit status.

    Parameters
    ----------
    argv : list of str or None
        The arguments after the program's name; None: ``sys.argv[1:]``, the console
        script's (then SIGINT is ignored once a handled Ctrl-C ends the command:
        :func:`.interrupts.sigint_guard`).

    Returns
    -------
    int
        0 success, 1 a run that failed (or an essential run of a study), 2 bad input (one
        line on stderr, nothing written), 3 a tolerance missed, 130 Ctrl-C (see the
        module docstring).
    """
    args = _parser().parse_args(argv)
    handler = {
        "reproduce": _reproduce,
        "simulate": _simulate,
        "validate": _validate,
        "compare": _compare,
        "animate": _animate,
        "view": _view,
        "sweep": run_sweep_command,
    }[args.command]
    try:
        with interrupts.sigint_guard(ignore_after=argv is None), contextlib.ExitStack() as stack:
            if getattr(args, "out", None) is not None:  # before any work, not after it
                inputs = [
                    getattr(args, name)
                    for name in ("config", "run_dir")
                    if getattr(args, name, None) is not None
                ]
                args.out = check_output(
                    args.out, is_file=args.command == "animate", force=args.force, keep=inputs
                )
                stack.enter_context(output_lock(args.out))
            return handler(args)
    except ClosedChainError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Exception) as error:  # is_interrupt: which are Ctrl-C
        if not is_interrupt(error):
            raise
        print("error: interrupted (Ctrl-C); nothing written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
