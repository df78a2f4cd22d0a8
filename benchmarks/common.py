"""Shared utilities of the benchmark scripts: timing, medians, machine information, tables.

Every timing is a median over repeats after one warm-up call, of wall time and of the
calling thread's CPU time (``time.thread_time``): on a shared, loaded machine the CPU
time is the steadier of the two (it does not count the time the thread waits for a
core), so the tables give both, and ratios are taken between rows of the same run.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["Timing", "format_time", "machine_info", "print_table", "summarize", "time_call", "write_json"]


def summarize(times: Sequence[float]) -> dict:
    """Summary statistics of a list of times (s): n, mean, median, p10, p90, min, max, std."""
    s = sorted(times)
    n = len(s)

    def pct(p: float) -> float:
        return s[min(int(p * n), n - 1)]

    return {
        "n": n,
        "mean": statistics.mean(s),
        "median": statistics.median(s),
        "p10": pct(0.10),
        "p90": pct(0.90),
        "min": s[0],
        "max": s[-1],
        "std": statistics.stdev(s) if n > 1 else 0.0,
    }


class Timing(dict):
    """{"wall": summarize(...), "cpu": summarize(...)} of one measurement (s per call)."""

    @property
    def median(self) -> float:
        """Median wall time per call (s)."""
        return self["wall"]["median"]

    @property
    def cpu(self) -> float:
        """Median thread CPU time per call (s)."""
        return self["cpu"]["median"]


def time_call(function: Callable[[], object], repeats: int, number: int = 1) -> Timing:
    """Time ``number`` calls of ``function`` ``repeats`` times (after one warm-up call):
    the per-call wall and thread-CPU times' statistics (s)."""
    function()
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.thread_time()
        for _ in range(number):
            function()
        cpu.append((time.thread_time() - start_cpu) / number)
        wall.append((time.perf_counter() - start) / number)
    return Timing(wall=summarize(wall), cpu=summarize(cpu))


def machine_info() -> dict:
    """Where the numbers come from: CPU, cores, load average, Python, library versions and
    the compiler of the generated code (:func:`closedchain.control.compiled.compiler_info`)."""
    import casadi
    import numpy

    from closedchain.control.compiled import compiler_info

    return {
        "compiler": compiler_info(),
        "cores": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "python": sys.version.split()[0],
        "casadi": casadi.__version__,
        "numpy": numpy.__version__,
        "platform": platform.platform(),
        "time": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def format_time(seconds: float | None) -> str:
    """A time with its unit (s, ms, us, ns), three significant digits; '-' for None."""
    if seconds is None:
        return "-"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds / 1e-9:.3g} ns"


def print_table(
    title: str, header: Sequence[str], rows: Sequence[Sequence[str]], widths: Sequence[int] | None = None
) -> None:
    """A plain-text table: the first column left-aligned, the others right-aligned."""
    widths = list(widths or [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))])
    print(f"\n{title}\n" + "-" * (sum(widths) + 2 * len(widths)))
    for row in [header, *rows]:
        cells = [f"{str(row[0])[: widths[0]]:<{widths[0]}}"]
        cells += [f"{str(c):>{w}}" for c, w in zip(row[1:], widths[1:])]
        print("  ".join(cells))


def write_json(path: str | os.PathLike, data: dict) -> None:
    Path(path).write_text(json.dumps(data, indent=2, default=float) + "\n", encoding="utf-8")


def finish(info: dict, results, out: str | os.PathLike | None) -> None:
    """End of a benchmark: the load average after the run beside the one before (in
    ``info``, from :func:`machine_info`), then ``{"info", "results"}`` written to ``out``."""
    info["load_average_after"] = list(os.getloadavg())
    print(f"\nload average {info['load_average'][0]:.1f} -> {info['load_average_after'][0]:.1f}")
    if out is not None:
        write_json(out, {"info": info, "results": results})
        print(f"wrote {out}")
