"""Writing result folders all-or-nothing.

Everything is written into a hidden staging folder beside the target and
moved into place only when complete, so a failure leaves no partial output.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from ..analysis.config import scenario_document
from ..analysis.scenario import ScenarioRun
from ..errors import ConfigError

__all__ = ["check_output", "scenario_json", "staged_output", "write_json", "write_run"]


def check_output(target: Path, *, is_file: bool = False) -> None:
    """Raise :class:`ConfigError` (one line) BEFORE any work if ``--out target`` cannot be
    written: an existing file where a folder goes (or the reverse), or no writable
    folder to create it in (a parent that is a file, a read-only place)."""
    target = Path(target)
    if target.exists() and (target.is_dir() if is_file else not target.is_dir()):
        raise ConfigError(f"--out {target}: exists and is {'a folder' if is_file else 'not a folder'}"
                          f"; expected {'a file path' if is_file else 'a folder'}")
    parent = target.parent.resolve()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"--out {target}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {target}: cannot write in {parent}")


@contextlib.contextmanager
def staged_output(target: Path):
    """Yield a staging folder; on success its entries replace those of ``target``."""
    target = Path(target)
    check_output(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}-", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    staging.chmod(0o777 & ~umask)           # mkdtemp makes it 0700; the result is not secret
    try:
        yield staging
        if not target.exists():
            staging.rename(target)
            return
        for entry in staging.iterdir():
            destination = target / entry.name
            if destination.is_dir():
                shutil.rmtree(destination)
            elif destination.exists():
                destination.unlink()
            entry.rename(destination)
    finally:
        if staging.exists():
            shutil.rmtree(staging)


def write_json(path: Path, data) -> None:
    """JSON with NaN/inf refused (a results file never holds a silent NaN)."""
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_run(folder: Path, run: ScenarioRun) -> None:
    """``timeseries.csv`` and ``metrics.json`` (metrics + the scenario) of one run."""
    folder.mkdir(parents=True, exist_ok=True)
    run.result.write_csv(folder / "timeseries.csv")
    write_json(folder / "metrics.json", {**run.metrics, "scenario": scenario_json(run.scenario)})


def scenario_json(scenario) -> dict:
    """The scenario as its file's document (it round-trips), or its name and why not where a
    part of it (a Python callable trajectory) has no file form."""
    try:
        return scenario_document(scenario)
    except ConfigError as error:
        return {"name": scenario.name, "note": str(error)}
