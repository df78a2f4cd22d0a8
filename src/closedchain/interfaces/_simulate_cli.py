"""The planar ``closedchain simulate`` command (private: :mod:`.cli` is the API).

One scenario file run once on the chosen plant (a 3-D file goes to :mod:`.simulate3d`),
its folder written (``metrics.json``, the arrays, ``overview.png``, ``friction.png`` with
a ``[friction]`` table) and a one-line summary of its metrics printed. The exit statuses
are :mod:`.cli`'s. Imports nothing numerical at module level (``closedchain --help`` stays
fast): each layer is imported when the command runs.
"""

from __future__ import annotations

import sys

from ..errors import ClosedChainError, ConfigError, ParameterError
from . import interrupts
from ._parser import ENGINE_LINK_MASS
from .output import staged_output, write_run
from .progress import sample_bar as _sample_bar

__all__: list[str] = []


def _simulate(args) -> int:
    if args.link_mass is not None and args.plant == "reduced":
        raise ParameterError(
            f"--link-mass {args.link_mass:g}: applies to --plant mujoco or "
            "pinocchio (the mass they give links that are massless in the "
            "description); the reduced plant uses the description's masses"
        )
    link_mass = ENGINE_LINK_MASS if args.link_mass is None else args.link_mass
    if not (1e-6 <= link_mass <= 1e3):
        raise ParameterError(
            f"--link-mass {link_mass}: expected 1e-6 to 1e3 kg per link (the engines need a positive mass)"
        )
    from ..analysis.config import is_3d_document, parse_scenario, read_toml
    from .simulate3d import simulate_3d_command
    from ..analysis.path_checks import check_scenario, check_start_torques
    from ..analysis.scenario import run_scenario
    from .plots import run_overview

    document = read_toml(args.config)
    if is_3d_document(document):  # analysis.mechanism3d_file's rule
        return simulate_3d_command(args, document)
    scenario = parse_scenario(document, source=str(args.config))
    try:
        check_scenario(scenario)  # before anything starts: one line, no bar
        check_start_torques(scenario)
    except ClosedChainError as error:
        raise type(error)(f"{args.config}: {error}") from None
    if "sweep" in document:
        print(
            f"note: {args.config}: its [sweep] table is for `closedchain sweep`; simulate "
            "runs the scenario once with the values of the other tables",
            file=sys.stderr,
        )
    if args.plant != "reduced" and scenario.method != "rk4":
        raise ConfigError(
            f"{args.config}: [simulation] integrator = {scenario.method!r}: only "
            f"--plant reduced offers it; --plant {args.plant} integrates with its "
            "own RK4 (use integrator = 'rk4')"
        )
    with _sample_bar(scenario.name, args.quiet) as progress:
        try:
            run = run_scenario(scenario, plant=args.plant, link_mass=link_mass, progress=progress)
        except ClosedChainError as error:
            raise type(error)(f"{args.config}: {error}") from None
    if run.result.status == "interrupted":
        interrupts.clear()
    if run.result.status == "interrupted" and len(run.result.time) == 0:
        print(f"error: {run.result.message}: nothing written", file=sys.stderr)
        return 130
    from .friction_plots import friction_figure, friction_reports

    reports = friction_reports(run, plant=args.plant, link_mass=link_mass)  # None: no [friction]
    with staged_output(args.out, force=args.force) as folder:
        write_run(folder, run)
        run_overview(
            run,
            folder / "overview.png",
            args.config.name + (f" (--plant {args.plant})" if args.plant != "reduced" else ""),
        )
        if reports is not None and scenario.friction is not None:
            friction_figure(reports, scenario.friction, folder / "friction.png", args.config.name)
    if run.result.status == "interrupted":
        print(
            f"error: {run.result.message}: the samples before it written to {args.out} (status: interrupted)",
            file=sys.stderr,
        )
        return 130
    if not run.result.completed:
        print(
            f"error: {run.result.message} (results up to the failure written to {args.out})", file=sys.stderr
        )
        return 1
    if not run.result.success:
        print(f"error: {run.result.message} (results written to {args.out})", file=sys.stderr)
        return 3
    m = run.metrics
    print(f"wrote {args.out}: {_summary(m)}")
    return 0


def _quantity(value, unit: str) -> str:
    return "n/a (the run is shorter)" if value is None else f"{value:.3g} {unit}"


def _summary(metrics: dict) -> str:
    """The one-line summary of a run's metrics, numbers to 3 significant digits."""
    settle = metrics["settle_time_path_s"]
    settle = (
        "never settles on the path within the run"
        if settle is None
        else f"on the path (1 mm) from t = {settle:.3g} s"
    )
    lost = metrics.get("actuator_failure")
    lost = (
        ""
        if lost is None
        else (
            f"; joint {lost['joint']} lost at {lost['time_s']:g} s ({lost['mode']}): "
            + (
                f"kept {', '.join(lost['kept_internal']) or 'no internal coordinate'}, max tracking "
                f"error from {lost['time_s'] + lost['settle_s']:g} s "
                f"{_quantity(lost['after']['tracking_max_m'], 'm')}"
                if lost["switch"]
                else "no switch"
            )
        )
    )
    return (
        f"{settle}; max tracking error after 0.5 s "
        f"{_quantity(metrics['tracking_max_after_0.5s_m'], 'm')}, max internal-force error "
        f"after 0.1 s {_quantity(metrics['force_error_max_after_0.1s_N'], 'N')}{lost}"
    )
