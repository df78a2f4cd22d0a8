"""``closedchain compare FILE3D.toml --out DIR``: the paper's 3-D controller and the 3-D
baselines on one scenario (:mod:`closedchain.analysis.comparison.study3d`).

Same contract as the other commands (:mod:`.cli`): the file, the options and the pre-run
checks (:mod:`closedchain.analysis.path_checks3d`) first, one line and exit 2 with nothing
written (a planar file, ``--quick`` or ``--jobs`` with a file). Then one run per
controller on ``--plant`` (default the reduced plant; mujoco, pinocchio: the engines'),
and ``--out`` gets ``comparison.md`` (the table), ``comparison.csv`` (one row per
controller), ``errors.csv`` (errors against time) and ``figures/errors.png``. Exit 0
when the paper's run completed (a baseline's failure is a finding, in the table), 1 when
it did not (the files are written), 130 for Ctrl-C
(nothing written). Imports nothing numerical until called (``--help`` stays fast).
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

from ..errors import ClosedChainError, ConfigError
from . import interrupts
from .output import staged_output
from .progress import sample_bar

__all__ = ["compare_3d_command"]


def _write_rows(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)


def _scenario(args):
    """The checked 3-D scenario of ``args.config``; one-line ConfigErrors otherwise."""
    from ..analysis.config import read_toml
    from ..analysis.config3d import parse_scenario_3d
    from ..analysis.mechanism3d_file import is_3d_document
    from ..analysis.path_checks3d import check_scenario_3d

    given = [flag for flag, used in (("--quick", args.quick), ("--jobs", args.jobs is not None)) if used]
    if given:
        raise ConfigError(
            f"{given[0]} with a scenario file: expected no {given[0]} (it sizes "
            "the planar study; a 3-D file runs its three controllers once)"
        )
    document = read_toml(args.config)
    if not is_3d_document(document):
        raise ConfigError(
            f"{args.config}: a planar scenario file; expected a 3-D one ([[arm]] "
            "with robot or urdf): the planar comparison takes no file"
        )
    scenario = parse_scenario_3d(document, source=str(args.config), folder=args.config.parent)
    try:
        check_scenario_3d(scenario)  # before anything starts: one line, no bar
    except ClosedChainError as error:
        raise type(error)(f"{args.config}: {error}") from None
    plant = args.plant or "reduced"
    if scenario.plant != plant:
        print(
            f"note: {args.config}: [simulation] plant = {scenario.plant!r}; the comparison "
            f"runs every controller on the {plant} plant (--plant)",
            file=sys.stderr,
        )
    from ..analysis.scenario3d import plant_class_3d

    plant_class_3d(plant)  # an engine not installed: one line, now
    return scenario


def compare_3d_command(args) -> int:
    """Run the comparison of ``args.config`` into ``args.out``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (config, out, plant, force, quiet).

    Returns
    -------
    int
        The exit status: 0 done, 1 the paper's controller did not complete, 130
        interrupted.

    Raises
    ------
    ClosedChainError
        A bad scenario, a missing engine or a run's start (one line naming the file and
        the controller; exit status 2).
    """
    from ..analysis.comparison.report3d import render_comparison_3d
    from ..analysis.comparison.study3d import CONTROLLERS_3D, Comparison3D, run_controller_3d
    from .comparison_plots3d import comparison_figures_3d

    start = time.perf_counter()
    scenario = _scenario(args)
    plant = args.plant or "reduced"
    runs = {}
    for name in CONTROLLERS_3D:
        with sample_bar(f"{scenario.name}: {name}", args.quiet) as progress:
            try:
                runs[name] = run_controller_3d(scenario, name, plant=plant, progress=progress)
            except ClosedChainError as error:
                raise type(error)(f"{args.config}: {name}: {error}") from None
        if runs[name].result.status == "interrupted":
            interrupts.clear()
            print(f"error: {runs[name].result.message} ({name}): nothing written", file=sys.stderr)
            return 130
    comparison = Comparison3D(scenario, runs, plant)
    with staged_output(args.out, force=args.force) as folder:
        figures_folder = folder / "figures"
        figures_folder.mkdir()
        figures = [
            (f"figures/{path}", caption)
            for path, caption in comparison_figures_3d(comparison, figures_folder)
        ]
        _write_rows(folder / "comparison.csv", comparison.rows())
        _write_rows(folder / "errors.csv", comparison.error_rows())
        (folder / "comparison.md").write_text(
            render_comparison_3d(
                comparison, source=args.config.name, figures=figures, elapsed_s=time.perf_counter() - start
            ),
            encoding="utf-8",
        )
    paper = runs["paper"].result
    if not paper.completed:
        print(
            f"error: the paper's controller: {paper.message} (the comparison is written to {args.out})",
            file=sys.stderr,
        )
        return 1
    print(
        f"wrote {args.out}/comparison.md ({len(runs)} controllers on {scenario.name}, "
        f"{plant} plant) in "
        f"{time.perf_counter() - start:.0f} s"
    )
    return 0
