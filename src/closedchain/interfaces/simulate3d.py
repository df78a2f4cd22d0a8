"""``closedchain simulate`` for a 3-D scenario file (:mod:`closedchain.analysis.config3d`;
:func:`closedchain.analysis.mechanism3d_file.is_3d_document` decides which files are 3-D).

Same contract as the planar command (:mod:`.cli`): the file and the pre-run checks
(:mod:`closedchain.analysis.path_checks3d`) first, one line and exit 2 with nothing
written; then the run, and ``--out`` gets ``timeseries.csv``, ``metrics.json``,
``overview.png`` and ``scenario.toml`` (:mod:`closedchain.analysis.run3d_files`); exit 1
for a failed run, 3 for one out of tolerance, 130 for Ctrl-C. The plant is the file's
``[simulation] plant`` unless ``--plant`` names an engine.
"""

from __future__ import annotations

import sys

from ..errors import ClosedChainError, ConfigError
from . import interrupts
from .output import staged_output, write_json
from .progress import sample_bar

__all__ = ["simulate_3d_command", "summary_3d", "write_run_3d"]


def simulate_3d_command(args, document: dict) -> int:
    """Run the 3-D scenario ``document`` (read from ``args.config``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (config, plant, out, force, quiet, link_mass).
    document : dict
        The parsed TOML file.

    Returns
    -------
    int
        The exit status: 0 success, 1 failed, 3 out of tolerance, 130 interrupted.

    Raises
    ------
    ConfigError
        ``--link-mass`` given, or a bad scenario (one line naming the file; exit status 2).
    ClosedChainError
        The path checks, a missing engine or the run's start reject it (one line naming
        the file).
    """
    from ..analysis.config3d import parse_scenario_3d
    from ..analysis.path_checks3d import check_scenario_3d
    from ..analysis.scenario3d import plant_class_3d, run_scenario_3d
    from .run_plots3d import run_overview_3d

    if args.link_mass is not None:
        raise ConfigError(
            f"--link-mass {args.link_mass:g}: a 3-D scenario takes its link masses from the URDF"
        )
    scenario = parse_scenario_3d(document, source=str(args.config), folder=args.config.parent)
    plant = args.plant if args.plant != "reduced" else scenario.plant
    try:
        plant_class_3d(plant)  # an engine missing from this build: one line
        check_scenario_3d(scenario)  # before anything starts: one line, no bar
    except ClosedChainError as error:
        raise type(error)(f"{args.config}: {error}") from None
    with sample_bar(scenario.name, args.quiet) as progress:
        try:
            run = run_scenario_3d(scenario, plant=plant, progress=progress)
        except ClosedChainError as error:
            raise type(error)(f"{args.config}: {error}") from None
    result = run.result
    if result.status == "interrupted":
        interrupts.clear()
        if len(result.time) == 0:
            print(f"error: {result.message}: nothing written", file=sys.stderr)
            return 130
    with staged_output(args.out, force=args.force) as folder:
        write_run_3d(folder, run)
        run_overview_3d(
            run,
            folder / "overview.png",
            args.config.name + (f" (--plant {plant})" if plant != "reduced" else ""),
        )
    if result.status == "interrupted":
        print(
            f"error: {result.message}: the samples before it written to {args.out} (status: interrupted)",
            file=sys.stderr,
        )
        return 130
    if not result.completed:
        print(f"error: {result.message} (results up to the failure written to {args.out})", file=sys.stderr)
        return 1
    if not result.success:
        print(f"error: {result.message} (results written to {args.out})", file=sys.stderr)
        return 3
    print(f"wrote {args.out}: {summary_3d(run.metrics)}")
    return 0


def write_run_3d(folder, run) -> None:
    """A 3-D run folder (an existing ``folder``): ``timeseries.csv``, ``metrics.json``
    (with the scenario's document) and ``scenario.toml``, which
    :func:`~closedchain.analysis.run3d_files.load_run_3d` reads back.

    Parameters
    ----------
    folder : Path
        An existing folder.
    run : ScenarioRun3D
    """
    import tomli_w

    from ..analysis.config3d import scenario_document_3d
    from ..analysis.run3d_files import write_timeseries_3d

    scenario = run.scenario
    document = scenario_document_3d(scenario)
    write_timeseries_3d(folder / "timeseries.csv", run.result, scenario.mechanism, scenario.self_motion)
    write_json(folder / "metrics.json", {**run.metrics, "scenario": document})
    (folder / "scenario.toml").write_text(tomli_w.dumps(document), encoding="utf-8")


def _quantity(value, scale: float, unit: str) -> str:
    return "n/a (the run is shorter)" if value is None else f"{value * scale:.3g} {unit}"


def summary_3d(metrics: dict) -> str:
    """The one-line summary of a 3-D run's metrics, numbers to 3 significant digits.

    Parameters
    ----------
    metrics : dict
        :func:`~closedchain.analysis.scenario3d.run_metrics_3d`'s keys.

    Returns
    -------
    str
        One line (s, mm, mrad, N).
    """
    settle = metrics["settle_time_position_s"]
    settle = (
        "never within 1 mm of the desired centre of mass"
        if settle is None
        else f"centre of mass within 1 mm from t = {settle:.3g} s"
    )
    return (
        f"{settle}; after 0.5 s max tracking error "
        f"{_quantity(metrics['tracking_max_after_0.5s_m'], 1e3, 'mm')}, max angle error "
        f"{_quantity(metrics['angle_error_max_after_0.5s_rad'], 1e3, 'mrad')}; max "
        f"internal-wrench error after 0.1 s "
        f"{_quantity(metrics['force_error_max_after_0.1s_N'], 1.0, 'N')}"
    )
