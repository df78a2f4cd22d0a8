"""Generate the site's data pages from real runs, before ``mkdocs build`` (``make docs``).

Everything shown as output on the site comes from here, none of it pasted by hand:

* ``docs/generated/``: the ``--help`` of every command and the output of real runs of
  the shipped scenarios through the command line (``closedchain simulate``, ``animate``,
  ``reproduce``, ``validate``, ``sweep``), included by the tutorials (snippets);
* ``docs/gallery/``: one page per shipped scenario (``src/closedchain/scenarios``): its
  file, the run's one-line summary, its metrics, ``overview.png`` and a frame of the GIF;
* ``docs/results/``: the reproduction's ``report.md`` (claims table, runs, figures) as
  written by ``closedchain reproduce``; the comparison rendered by ``render_comparison``
  from ``docs/data/comparison_results.json`` (a committed full ``compare``: minutes, too
  long for every build; ``docs/_gen/comparison_results.py`` re-runs it); the benchmarks
  from ``benchmarks/results.json`` (``make bench``), else the committed snapshot
  ``docs/data/benchmarks_results.json``.

All three folders are generated (git-ignored). Runs use the reduced plant except the
engine validations. Usage: ``PYTHONPATH=src .venv/bin/python docs/_gen/build.py``.
"""

from __future__ import annotations

import concurrent.futures
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from render import benchmarks_page, comparison_page, gallery_index, gallery_page, reproduction_page

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
GENERATED = DOCS / "generated"
SCENARIOS = ROOT / "src" / "closedchain" / "scenarios"
TUTORIALS = DOCS / "tutorials"
CLI = [sys.executable, "-m", "closedchain"]
#: The sweep shown on the site: enough runs for the figures, few enough for the build.
SWEEP_RUNS = 200


def run(args: list[str], output: Path | None = None, *, expect=(0,)) -> subprocess.CompletedProcess:
    """Run a command in the repository root; store ``$ command``, its output and its exit
    status in ``output`` (a snippet); fail the build on an unexpected status."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "COLUMNS": "88", "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    done = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    shown = " ".join(
        ["closedchain", *args[3:]]
        if args[:3] == CLI
        else ["python", *args[1:]]
        if args[0] == sys.executable
        else args
    )
    if done.returncode not in expect:
        raise SystemExit(
            f"docs build: `{shown}` exited {done.returncode}:\n{done.stdout[-3000:]}{done.stderr[-3000:]}"
        )
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        text = (done.stdout + done.stderr).rstrip()
        output.write_text(
            f"$ {shown}\n{text}\n" + (f"$ echo $?\n{done.returncode}\n" if done.returncode else ""),
            encoding="utf-8",
        )
    print(f"  {elapsed:6.1f} s  {shown}", flush=True)
    return done


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def help_texts(pool) -> list:
    commands = ["reproduce", "simulate", "validate", "compare", "sweep", "animate", "view"]
    jobs = [pool.submit(run, CLI + ["--help"], GENERATED / "cli" / "closedchain.txt")]
    return jobs + [
        pool.submit(run, CLI + [command, "--help"], GENERATED / "cli" / f"{command}.txt")
        for command in commands
    ]


def scenario_runs(pool) -> dict[str, Path]:
    """simulate + animate for every shipped scenario (the sweep's runs its own sweep)."""
    runs = GENERATED / "runs"
    jobs = {}
    for path in sorted(SCENARIOS.glob("*.toml")):
        name = path.stem
        out = runs / name
        if name.startswith("sweep"):
            jobs[name] = pool.submit(
                run,
                CLI
                + [
                    "sweep",
                    rel(path),
                    "--n",
                    str(SWEEP_RUNS),
                    "--scheduler",
                    "none",
                    "--out",
                    rel(out),
                    "--force",
                    "--quiet",
                ],
                GENERATED / "out" / f"sweep_{name}.txt",
            )
            continue

        def simulate_and_animate(path=path, out=out, name=name):
            # exit 3 (out of tolerance) is an outcome to show, not a build error
            run(
                CLI + ["simulate", rel(path), "--out", rel(out), "--force", "--quiet"],
                GENERATED / "out" / f"simulate_{name}.txt",
                expect=(0, 3),
            )
            run(
                CLI
                + [
                    "animate",
                    rel(out),
                    "--out",
                    rel(out / "run.gif"),
                    "--force",
                    "--fps",
                    "4",
                    "--speed",
                    "1",
                ],
                GENERATED / "out" / f"animate_{name}.txt",
            )

        jobs[name] = pool.submit(simulate_and_animate)
    for job in jobs.values():
        job.result()
    return {name: runs / name for name in jobs}


def tutorial_runs(pool) -> None:
    """The tutorials' own runs: validation on the engines, the bring-your-own mechanism."""
    out = GENERATED / "out"
    own = TUTORIALS / "two_arm_bar.toml"
    bad = GENERATED / "two_arm_bar_unreachable.toml"
    bad.parent.mkdir(parents=True, exist_ok=True)
    bad.write_text(
        own.read_text(encoding="utf-8").replace("start = [0.0, 0.55]", "start = [0.0, 1.55]"),
        encoding="utf-8",
    )
    validate = GENERATED / "validate_box_short.toml"
    validate.write_text(
        (SCENARIOS / "dual_arm_box.toml")
        .read_text(encoding="utf-8")
        .replace("duration = 2.5", "duration = 0.6"),
        encoding="utf-8",
    )
    shortened = []  # the 3-D validation: 0.3 s of each 3-D file
    for name in ("panda_box_lift_turn", "ur5_box_circle", "three_finger_ball"):
        text = (SCENARIOS / f"{name}.toml").read_text(encoding="utf-8")
        short, count = re.subn(r"(\[simulation\]\n(?:#.*\n)*duration = )[^\n]*", r"\g<1>0.3", text)
        if count != 1:
            raise SystemExit(f"docs build: no [simulation] duration in {name}.toml")
        shortened.append(GENERATED / f"{name}_short.toml")
        shortened[-1].write_text(short, encoding="utf-8")
    jobs = [
        pool.submit(
            run,
            CLI
            + [
                "validate",
                *map(rel, shortened),
                "--out",
                rel(GENERATED / "runs" / "validate3d"),
                "--force",
                "--quiet",
            ],
            out / "validate3d.txt",
        ),
        pool.submit(run, [sys.executable, rel(TUTORIALS / "check_two_arm_bar.py")], out / "own_check.txt"),
        pool.submit(
            run,
            CLI + ["simulate", rel(own), "--out", rel(GENERATED / "runs" / "own"), "--force", "--quiet"],
            out / "own_simulate.txt",
            expect=(0, 3),
        ),
        pool.submit(
            run,
            CLI + ["simulate", rel(bad), "--out", rel(GENERATED / "runs" / "bad"), "--force", "--quiet"],
            out / "own_bad.txt",
            expect=(2,),
        ),
        pool.submit(
            run,
            CLI
            + [
                "validate",
                rel(own),
                "--out",
                rel(GENERATED / "runs" / "own_validate"),
                "--force",
                "--quiet",
                "--jobs",
                "1",
            ],
            out / "own_validate.txt",
        ),
        pool.submit(
            run,
            CLI
            + [
                "validate",
                rel(validate),
                "--out",
                rel(GENERATED / "runs" / "validate"),
                "--force",
                "--quiet",
                "--jobs",
                "1",
            ],
            out / "validate.txt",
        ),
    ]
    for job in jobs:
        job.result()


def embed(report: Path, snippet: Path, pages: Path, prefix: str) -> None:
    """A command's markdown report as a snippet for a page in ``pages``: headings two levels
    down, each figure copied beside the page (``prefix_name``, git-ignored) and linked."""
    figures = []

    def image(match):
        source = report.parent / match.group(2)
        target = f"{prefix}_{Path(match.group(2)).name}"
        shutil.copyfile(source, pages / target)
        figures.append(target)
        return f"![{match.group(1)}]({target})"

    text = re.sub(r"!\[([^\]]*)\]\(([^)\s]+)\)", image, report.read_text(encoding="utf-8"))
    text = re.sub(r"^(#+) ", r"##\1 ", text, flags=re.M)
    snippet.write_text(text, encoding="utf-8")


def excerpts() -> None:
    """Pieces of the generated files that the tutorials quote."""
    runs, out = GENERATED / "runs", GENERATED / "out"
    circle = runs / "paper_circle"
    lines = (circle / "timeseries.csv").read_text(encoding="utf-8").splitlines()
    (out / "timeseries_head.txt").write_text(
        "$ head -3 timeseries.csv | cut -c1-200\n" + "\n".join(line[:200] for line in lines[:3]) + "\n",
        encoding="utf-8",
    )
    metrics = json.loads((circle / "metrics.json").read_text(encoding="utf-8"))
    shown = {k: v for k, v in metrics.items() if k not in ("scenario", "saturation")}
    (out / "metrics_circle.json").write_text(json.dumps(shown, indent=2) + "\n", encoding="utf-8")
    shutil.copyfile(runs / "own" / "overview.png", TUTORIALS / "two_arm_bar_overview.png")
    for name in ("validate", "own_validate"):
        embed(runs / name / "validation.md", out / f"{name}.md", TUTORIALS, name)
    embed(runs / "validate3d" / "validation3d.md", out / "validate3d.md", TUTORIALS, "validate3d")
    sweep = runs / "sweep_line"
    summary = json.loads((sweep / "summary.json").read_text(encoding="utf-8"))
    (out / "sweep_summary.json").write_text(
        json.dumps({k: summary[k] for k in list(summary)[:12]}, indent=2)[:4000] + "\n", encoding="utf-8"
    )


def main() -> int:
    start = time.perf_counter()
    for folder in (GENERATED, DOCS / "gallery", DOCS / "results"):
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
    print("docs build: runs (reduced plant; engines for the validations)", flush=True)
    workers = max(1, min(2, os.cpu_count() or 1))
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        for job in help_texts(pool):
            job.result()
        run(
            CLI + ["reproduce", "--out", rel(GENERATED / "reproduction"), "--force", "--quiet"],
            GENERATED / "out" / "reproduce.txt",
        )
        runs = scenario_runs(pool)
        tutorial_runs(pool)
    excerpts()
    for name, folder in runs.items():
        gallery_page(name, SCENARIOS / f"{name}.toml", folder, DOCS / "gallery")
    gallery_index(sorted(runs), SCENARIOS, DOCS / "gallery")
    reproduction_page(GENERATED / "reproduction", DOCS / "results")
    comparison_page(DOCS / "data" / "comparison_results.json", DOCS / "results")
    bench = ROOT / "benchmarks" / "results.json"
    benchmarks_page(bench if bench.exists() else DOCS / "data" / "benchmarks_results.json", DOCS / "results")
    elapsed = time.perf_counter() - start
    (GENERATED / "build_time.txt").write_text(f"{elapsed:.0f}\n", encoding="utf-8")
    print(f"docs build: generated pages in {elapsed:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
