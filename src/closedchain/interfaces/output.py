"""Writing result folders all-or-nothing.

Everything is written into a hidden staging folder beside the target and
moved into place only when complete, so a failure leaves no partial output.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from pathlib import Path

from ..analysis.scenario import ScenarioRun, scenario_json

__all__ = ["staged_output", "write_json", "write_run"]


@contextlib.contextmanager
def staged_output(target: Path):
    """Yield a staging folder; on success its entries replace those of ``target``."""
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(f"--out {target}: exists and is not a folder")
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}-", dir=target.parent))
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
