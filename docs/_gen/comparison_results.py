"""Run the full comparison study once and store its metrics for the docs build.

``closedchain compare`` takes minutes, too long for every ``make docs``; this script runs
the same study (``run_comparison`` over ``plan_cases()``, the full grid) and writes each
case's metrics to ``docs/data/comparison_results.json``, which is committed. The docs
build (``docs/_gen/build.py``) rebuilds the ``Comparison`` from it and renders the page
with the functions that write ``comparison.md`` (``comparison_claims``,
``render_comparison``). Re-run it after a change to the controllers:

    PYTHONPATH=src .venv/bin/python docs/_gen/comparison_results.py
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from closedchain.analysis.comparison import plan_cases, run_comparison

OUT = Path(__file__).resolve().parents[1] / "data" / "comparison_results.json"


def _revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=OUT.parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> int:
    start = time.perf_counter()
    comparison = run_comparison(cases=plan_cases(), workers=None)
    elapsed = time.perf_counter() - start
    data = {
        "elapsed_s": elapsed,
        "revision": _revision(),
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "python": sys.version.split()[0],
            "load_average": list(os.getloadavg()),
        },
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "results": [{"case": dataclasses.asdict(r.case), "metrics": r.metrics} for r in comparison.results],
    }
    OUT.write_text(json.dumps(data, indent=1, default=float) + "\n", encoding="utf-8")
    print(f"wrote {OUT} ({len(comparison.results)} cases) in {elapsed:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
