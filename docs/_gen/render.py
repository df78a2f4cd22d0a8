"""The generated pages of the site (gallery, results, benchmarks), from real outputs.

Called by ``build.py``; every number comes from a file a command wrote or from the
library's own report functions.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: metrics.json keys shown on a gallery page: (key, label, scale, unit).
METRICS = [
    ("status", "status", None, ""),
    ("settle_time_position_s", "within 1 mm of the trajectory from", 1.0, "s"),
    ("settle_time_path_s", "within 1 mm of the path from", 1.0, "s"),
    ("tracking_max_after_0.5s_m", "max tracking error after 0.5 s", 1e3, "mm"),
    ("tracking_rms_after_0.5s_m", "RMS tracking error after 0.5 s", 1e3, "mm"),
    ("angle_error_max_after_0.5s_rad", "max angle error after 0.5 s", 1e3, "mrad"),
    ("force_error_max_after_0.1s_N", "max internal-force error after 0.1 s", 1.0, "N"),
    ("force_error_max_N", "max internal-force error", 1.0, "N"),
    ("max_condition_number", "max cond(Phi)", 1.0, ""),
    ("final_position_error_m", "final position error", 1e3, "mm"),
]


def _number(value, scale, unit) -> str:
    if value is None:
        return "never" if unit == "s" else "-"
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        return ", ".join(f"{v:.3g}" for v in value) + f" {unit}"
    return f"{value * scale:.4g} {unit}".strip()


def _description(scenario: Path) -> str:
    """The scenario file's leading comment, as a paragraph."""
    lines = []
    for line in scenario.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("# ").rstrip())
    return " ".join(lines)


def _frame(gif: Path, png: Path) -> None:
    """The GIF's middle frame as a PNG (Pillow, which matplotlib already needs)."""
    from PIL import Image

    with Image.open(gif) as image:
        image.seek(image.n_frames // 2)
        image.convert("RGB").save(png)


def _snippet(name: str) -> str:
    return f'```text\n--8<-- "generated/out/{name}"\n```'


def gallery_page(name: str, scenario: Path, run: Path, folder: Path) -> None:
    images = folder / name
    images.mkdir(parents=True, exist_ok=True)
    source = scenario.relative_to(ROOT)
    lines = [f"# {name}", "", _description(scenario), ""]
    if name.startswith("sweep"):
        for figure in ("sweep.png", "sensitivity.png"):
            shutil.copyfile(run / "figures" / figure, images / figure)
        lines += [
            f"A Monte Carlo study on the compiled loop ({source}); the docs build runs "
            "a small one in this process:",
            "",
            _snippet(f"sweep_{name}.txt"),
            "",
            f"![Distributions of the metrics]({name}/sweep.png)",
            "",
            f"![First-order sensitivities]({name}/sensitivity.png)",
            "",
            "See the [sweep tutorial](../tutorials/sweep.md) for the files it writes.",
            "",
        ]
    else:
        shutil.copyfile(run / "overview.png", images / "overview.png")
        _frame(run / "run.gif", images / "frame.png")
        metrics = json.loads((run / "metrics.json").read_text(encoding="utf-8"))
        lines += [
            "Run on the reduced plant by the docs build:",
            "",
            _snippet(f"simulate_{name}.txt"),
            "",
            "| metric | value |",
            "|---|---|",
        ]
        for key, label, scale, unit in METRICS:
            if key in metrics:
                lines.append(f"| {label} | {_number(metrics[key], scale, unit)} |")
        peak = metrics.get("peak_torque_Nm")
        if peak:
            lines.append(f"| peak torque per joint | {_number(peak, 1.0, 'N m')} |")
        degrees = metrics.get("relative_degrees")
        if degrees:
            shown = (
                ", ".join(f"{k} ({v})" for k, v in degrees.items())
                if isinstance(degrees, dict)
                else str(degrees)
            )
            lines.append(f"| outputs (relative degree) | {shown} |")
        lines += [
            "",
            f"![overview.png of the run]({name}/overview.png)",
            "",
            "*`overview.png`, as `closedchain simulate` writes it.*",
            "",
            f"![A frame of the animation]({name}/frame.png)",
            "",
            "*The middle frame of `closedchain animate` on the run:*",
            "",
            _snippet(f"animate_{name}.txt"),
            "",
        ]
    lines += [f'??? note "The scenario file: {source}"', "", "    ```toml"]
    lines += ["    " + line if line else "" for line in scenario.read_text(encoding="utf-8").splitlines()]
    lines += ["    ```", ""]
    (folder / f"{name}.md").write_text("\n".join(lines), encoding="utf-8")


def gallery_index(names: list[str], scenarios: Path, folder: Path) -> None:
    lines = [
        "# Gallery",
        "",
        "Every scenario shipped in `src/closedchain/scenarios/`, run by `make docs` "
        "(reduced plant) with the command line; the figures are the files the commands "
        "write.",
        "",
        "| scenario | what it is |",
        "|---|---|",
    ]
    for name in names:
        lines.append(f"| [{name}]({name}.md) | {_description(scenarios / f'{name}.toml')} |")
    (folder / "index.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def reproduction_page(report_dir: Path, folder: Path) -> None:
    """``report.md`` of ``closedchain reproduce``, with its figures beside it."""
    text = (report_dir / "report.md").read_text(encoding="utf-8")
    for item in report_dir.iterdir():
        if item.suffix == ".png":
            shutil.copyfile(item, folder / item.name)
        elif item.is_dir() and item.name == "figures":
            shutil.copytree(item, folder / "figures", dirs_exist_ok=True)
    note = (
        '!!! info "Generated"\n    This page is `report.md` as `closedchain reproduce` '
        "writes it (`closedchain.analysis.reproduction.render_report`), run by "
        "`make docs`.\n\n"
    )
    title, _, rest = text.partition("\n")
    (folder / "claims.md").write_text(f"{title}\n\n{note}{rest}", encoding="utf-8")


def comparison_page(results: Path, folder: Path) -> None:
    """comparison.md from the committed results of a full ``closedchain compare``."""
    from closedchain.analysis.comparison import (
        Case,
        CaseResult,
        Comparison,
        comparison_claims,
        render_comparison,
    )
    from closedchain.analysis.batch import run_many_calls
    from closedchain.analysis.comparison.extras import EXTRA_RUNS
    from closedchain.interfaces.comparison_plots import comparison_figures

    data = json.loads(results.read_text(encoding="utf-8"))
    extras = run_many_calls(EXTRA_RUNS, workers=max(1, min(2, os.cpu_count() or 1)))
    comparison = Comparison([CaseResult(Case(**r["case"]), r["metrics"]) for r in data["results"]], extras)
    claims = comparison_claims(comparison)
    drawn = folder / "comparison_figures"  # results/figures is the reproduction's
    drawn.mkdir(parents=True, exist_ok=True)
    figures = [
        (f"comparison_figures/{name}", caption) for name, caption in comparison_figures(comparison, drawn)
    ]
    text = render_comparison(comparison, claims, figures=figures, elapsed_s=data["elapsed_s"])
    machine = data["machine"]
    note = (
        '!!! info "From a committed run"\n'
        f"    A full `closedchain compare` takes minutes, too long for every docs build. "
        f"This page is rendered by `render_comparison` and `comparison_claims` (the "
        f"functions that write `comparison.md`) from `docs/data/comparison_results.json`: "
        f"the metrics of the full study ({len(data['results'])} runs), run on "
        f"{data['date']} at revision {data['revision']} ({machine['cpu_count']} cores, "
        f"load {machine['load_average'][0]:.1f}) by `docs/_gen/comparison_results.py`. "
        "Its figures are drawn by `comparison_figures` from those metrics (the stability "
        "map, mass robustness) and from the friction and actuator-loss runs, which the "
        "build makes (`closedchain.analysis.comparison.extras`); the errors over time per "
        "path need every run's time series and are left to `closedchain compare`.\n\n"
    )
    title, _, rest = text.partition("\n")
    (folder / "comparison.md").write_text(f"{title}\n\n{note}{rest}", encoding="utf-8")


def _seconds(value) -> str:
    if value is None:
        return "-"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us"), (1e-9, "ns")):
        if abs(value) >= scale:
            return f"{value / scale:.3g} {unit}"
    return f"{value:.3g} s"


def benchmarks_page(results: Path, folder: Path) -> None:
    data = json.loads(results.read_text(encoding="utf-8"))
    info = data["info"]
    compiler = info.get("compiler", {})
    source = results.relative_to(ROOT)
    lines = [
        "# Benchmarks",
        "",
        f"From `{source}`, written by `make bench` (`benchmarks/bench_compiled.py`; "
        "medians over repeats after a warm-up, wall and thread CPU time; see "
        "`benchmarks/README.md`). Absolute times depend on the machine and its load; "
        "compare ratios measured in one run.",
        "",
        "## The machine",
        "",
        "| | |",
        "|---|---|",
        f"| measured | {info.get('time', '?')} |",
        f"| CPU | {compiler.get('cpu', '?')}, {info.get('cores', '?')} cores |",
        f"| load average (1, 5, 15 min) before / after | "
        f"{', '.join(f'{v:.2f}' for v in info.get('load_average', []))} / "
        f"{', '.join(f'{v:.2f}' for v in info.get('load_average_after', []))} |",
        f"| platform | {info.get('platform', '?')} |",
        f"| Python, CasADi, numpy | {info.get('python', '?')}, {info.get('casadi', '?')}, "
        f"{info.get('numpy', '?')} |",
        f"| compiler | {compiler.get('version', '?')} `{' '.join(compiler.get('flags', []))}` |",
        "",
    ]
    blocks: dict[str, list[dict]] = {}
    for row in data.get("rows", []):
        blocks.setdefault(row["block"], []).append(row)
    for block, rows in blocks.items():
        lines += [
            f"## {block}",
            "",
            "| measurement | median (wall) | CPU | x faster |",
            "|---|---:|---:|---:|",
        ]
        for row in rows:
            faster = row.get("x_faster")
            lines.append(
                f"| {row['name'].replace('|', '/')} | {_seconds(row.get('median_s'))} | "
                f"{_seconds(row.get('cpu_s'))} | "
                f"{'-' if faster is None else f'{faster:.3g}'} |"
            )
        lines.append("")
    if data.get("targets"):
        lines += ["## Targets", "", "| target | wall | CPU | met |", "|---|---:|---:|---|"]
        lines += [
            f"| {t['target']} | {t['wall']} | {t['cpu']} | {'yes' if t['met'] else 'no'} |"
            for t in data["targets"]
        ]
        lines.append("")
    if data.get("build"):
        lines += ["## Building and compiling", "", "| mechanism | step | s |", "|---|---|---:|"]
        for mechanism, steps in data["build"].items():
            lines += [f"| {mechanism} | {k} | {v:.3g} |" for k, v in steps.items()]
        lines.append("")
    if data.get("cpu_ns_per_op"):
        lines += ["## This CPU's throughput (C micro-benchmark)", "", "| operation | ns |", "|---|---:|"]
        lines += [f"| {k} | {v:.3g} |" for k, v in data["cpu_ns_per_op"].items()]
        lines.append("")
    (folder / "benchmarks.md").write_text("\n".join(lines), encoding="utf-8")
