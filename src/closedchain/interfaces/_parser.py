"""The ``closedchain`` command's argument parser (built without numerical imports, so
that ``--help`` is quick); :mod:`.cli` runs the commands it parses."""

from __future__ import annotations

import argparse
from pathlib import Path

from .sweep_cli import add_sweep_parser

#: The plants a run can use (closedchain.simulation.plants.PLANTS; written here so that
#: ``--help`` needs no numerical import). ENGINE_LINK_MASS: analysis.validation's default.
PLANTS = ("reduced", "mujoco", "pinocchio")
ENGINE_LINK_MASS = 1e-3

__all__ = ["ENGINE_LINK_MASS", "PLANTS", "build_parser"]


def _add_out(parser: argparse.ArgumentParser, what: str = "output folder") -> None:
    """--out (a str: an empty one is refused, not read as the current folder) and --force."""
    parser.add_argument("--out", required=True, help=what)
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out whole (default: refuse it unless empty)",
    )


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, read only when asked for
    (importlib.metadata is a tenth of a second of ``--help``)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        parser.exit(message=f"closedchain {metadata.version('closedchain')}\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (``closedchain --help``)."""
    parser = argparse.ArgumentParser(
        prog="closedchain",
        description="Trajectory and interaction-force control of closed kinematic chains (Yun & Kumar 1991).",
    )
    parser.add_argument("--version", action=_Version, help="show the version and exit")
    commands = parser.add_subparsers(dest="command", required=True)
    reproduce = commands.add_parser("reproduce", help="run the paper's Section IV and write a report")
    _add_out(reproduce)
    reproduce.add_argument("--quiet", action="store_true", help="no progress bar")
    reproduce.add_argument("--jobs", type=int, default=None, help="processes (default: one per CPU core)")
    simulate = commands.add_parser("simulate", help="run a scenario file (TOML)")
    simulate.add_argument("config", type=Path, help="scenario file (TOML)")
    _add_out(simulate)
    simulate.add_argument(
        "--plant",
        choices=PLANTS,
        default="reduced",
        help="the plant: the reduced model (default) or a physics engine",
    )
    simulate.add_argument(
        "--link-mass",
        type=float,
        default=None,
        help=f"mass of each link on the engines (mujoco, pinocchio), kg (default {ENGINE_LINK_MASS:g})",
    )
    simulate.add_argument("--quiet", action="store_true", help="no progress bar")
    validate = commands.add_parser(
        "validate",
        help="scenarios on every plant (default: the paper's paths, with the "
        "link-mass studies); agreement tables",
    )
    validate.add_argument(
        "scenarios",
        nargs="*",
        type=Path,
        help="scenario files (TOML; all planar or all 3-D); none: the paper's line and circle",
    )
    _add_out(validate)
    validate.add_argument(
        "--jobs", type=int, default=None, help="processes (default: one per CPU core; 3-D files: 1)"
    )
    validate.add_argument("--quiet", action="store_true", help="no progress bar")
    compare = commands.add_parser(
        "compare", help="the paper's controller against the baselines it argues against"
    )
    compare.add_argument(
        "config", nargs="?", type=Path, help="a 3-D scenario file (TOML; default: the paper's planar study)"
    )
    _add_out(compare)
    compare.add_argument(
        "--plant",
        choices=PLANTS,
        default=None,
        help="with a 3-D file: the plant every controller runs on (default reduced)",
    )
    compare.add_argument(
        "--quick",
        action="store_true",
        help="a smaller grid (masses 1, 20 kg; periods 1, 5, 20 ms; delays 0, 2 ms)",
    )
    compare.add_argument("--jobs", type=int, default=None, help="processes (default: one per CPU core)")
    compare.add_argument("--quiet", action="store_true", help="no progress bar")
    animate = commands.add_parser("animate", help="a GIF of a run folder")
    animate.add_argument("run_dir", type=Path, help="folder with timeseries.csv (and metrics.json)")
    _add_out(animate, "output file, .gif")
    animate.add_argument("--fps", type=int, default=20, help="frames per second (default 20)")
    animate.add_argument(
        "--speed", type=float, default=0.5, help="simulated seconds per second of GIF (default 0.5)"
    )
    view = commands.add_parser(
        "view", help="serve a 3-D run folder in the browser (viser: pip install 'closedchain[viewer]')"
    )
    view.add_argument(
        "run_dir", type=Path, help="a 3-D run folder (scenario.toml, timeseries.csv, metrics.json)"
    )
    view.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    view.add_argument("--host", default="127.0.0.1", help="address (default 127.0.0.1)")
    add_sweep_parser(commands)
    return parser
