"""``--out`` and the scenario path: refused with one line and exit 2 before any work,
replaced whole with --force, locked against a second run, and nothing left behind
(issue 13, "Output folders")."""

from __future__ import annotations

import errno
import json
import os
from importlib import resources
from pathlib import Path

import pytest

import closedchain.interfaces.cli as cli
import closedchain.interfaces.output as output
from closedchain.interfaces.cli import main
from closedchain.interfaces.output import output_lock

PAPER_LINE = (resources.files("closedchain") / "scenarios" / "paper_line.toml").read_text()
COMMANDS = ("reproduce", "simulate", "validate", "compare", "sweep", "animate")


@pytest.fixture
def short(tmp_path) -> Path:
    """The paper's line shortened to 0.02 s (a run takes well under a second)."""
    path = tmp_path / "short.toml"
    path.write_text(PAPER_LINE.replace("duration = 1.0\ncontrol", "duration = 0.02\ncontrol"))
    return path


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work fails the test if it starts (the checks come first)."""

    def work(*args, **kwargs):
        raise AssertionError("the command started its work before checking --out")

    import closedchain.analysis.comparison as comparison
    import closedchain.analysis.config as config
    import closedchain.analysis.reproduction as reproduction
    import closedchain.analysis.scenario as scenario
    import closedchain.analysis.validation as validation
    import closedchain.interfaces.animate as animate

    # the CLI imports its work functions when a command runs: patch them where they live
    for module, name in (
        (reproduction, "run_reproduction"),
        (validation, "run_validation"),
        (comparison, "run_comparison"),
        (scenario, "run_scenario"),
        (animate, "animate_run"),
        (config, "load_scenario"),
        (config, "read_toml"),
    ):
        monkeypatch.setattr(module, name, work)


def _refused(argv, capsys, *words) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    return err


def _only(folder: Path, *names: str) -> None:
    assert sorted(p.name for p in folder.iterdir()) == sorted(names), "something left behind"


def test_an_empty_out_is_refused(tmp_path, short, capsys, monkeypatch, no_work):
    """Today --out "" wrote into the current folder."""
    monkeypatch.chdir(tmp_path)
    _refused(["simulate", str(short), "--out", ""], capsys, "--out '': expected a folder name")
    _refused(["animate", str(tmp_path), "--out", ""], capsys, "expected a file name")
    _only(tmp_path, "short.toml")


@pytest.mark.parametrize(
    "out, words",
    [
        ("/proc/closedchain-x", ["--out /proc/closedchain-x: cannot create it in /proc"]),
        ("TOO_LONG", ["characters): cannot create it in", "File name too long"]),
        ("TOO_LONG/sub", ["cannot create it in", "File name too long"]),
    ],
    ids=["/proc", "name too long", "parent name too long"],
)
def test_an_out_the_file_system_refuses_is_found_before_the_run(tmp_path, short, capsys, no_work, out, words):
    """Today these were tracebacks (exit 1), /proc/x only after the whole run."""
    out = out.replace("TOO_LONG", str(tmp_path / ("a" * 300)))
    _refused(["simulate", str(short), "--out", out], capsys, *words)
    _only(tmp_path, "short.toml")


def test_a_full_disk_at_the_probe_is_found_before_the_run(tmp_path, short, capsys, no_work, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(output.tempfile, "mkdtemp", full)
    _refused(["simulate", str(short), "--out", str(tmp_path / "out")], capsys, "No space left on device")
    _only(tmp_path, "short.toml")


def test_a_full_disk_while_writing_is_one_line_and_leaves_nothing(tmp_path, short, capsys, monkeypatch):
    """ENOSPC in the middle of the writing (the CSV written, then the JSON fails)."""
    real = output.write_json

    def full(path, data):
        real(path, data)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(output, "write_json", full)
    _refused(
        ["simulate", str(short), "--out", str(tmp_path / "out"), "--quiet"],
        capsys,
        "--out",
        "writing failed (no space left on the device); nothing written",
    )
    _only(tmp_path, "short.toml")


def test_a_non_empty_out_needs_force_which_replaces_it_whole(tmp_path, short, capsys):
    """Today an existing folder was merged silently (old files stayed beside the new)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("an earlier result")
    _refused(
        ["simulate", str(short), "--out", str(out), "--quiet"],
        capsys,
        f"--out {out}: exists and is not empty; use --force to replace it",
    )
    assert [p.name for p in out.iterdir()] == ["old.txt"]
    assert main(["simulate", str(short), "--out", str(out), "--quiet", "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "overview.png", "timeseries.csv"]
    _only(tmp_path, "short.toml", "out")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["simulate", str(short), "--out", str(empty), "--quiet"]) == 0  # no --force
    assert json.loads((empty / "metrics.json").read_text())["status"] == "success"


def test_force_never_replaces_the_current_folder_or_the_scenario(
    tmp_path, short, capsys, monkeypatch, no_work
):
    monkeypatch.chdir(tmp_path)
    _refused(["simulate", str(short), "--out", ".", "--force"], capsys, "is or holds the current folder")
    _refused(
        ["simulate", str(short), "--out", str(tmp_path.parent), "--force"],
        capsys,
        "is or holds the current folder",
    )
    monkeypatch.chdir(tmp_path.parent)
    _refused(
        ["simulate", str(short), "--out", str(tmp_path), "--force"], capsys, f"is or holds {short.resolve()}"
    )
    assert short.exists()


def test_an_existing_gif_needs_force(tmp_path, capsys, monkeypatch):
    drawn = []
    import closedchain.interfaces.animate as animate

    monkeypatch.setattr(animate, "animate_run", lambda run, out, **kw: drawn.append(out) or 3)
    gif = tmp_path / "run.gif"
    gif.write_bytes(b"GIF89a")
    _refused(
        ["animate", str(tmp_path), "--out", str(gif)],
        capsys,
        f"--out {gif}: exists; use --force to replace it",
    )
    assert main(["animate", str(tmp_path), "--out", str(gif), "--force"]) == 0 and drawn


def test_every_command_with_out_has_force():
    for command in COMMANDS:
        help_text = cli._parser()._subparsers._group_actions[0].choices[command].format_help()
        assert "--force" in help_text, command


def test_a_second_run_into_a_locked_out_is_refused(tmp_path, short, capsys):
    """Today two concurrent runs into one --out both exited 0. The lock is an flock on
    .out.lock beside it; flock conflicts between two open files even in one process, as
    between two processes."""
    out = tmp_path / "out"
    with output_lock(out) as lock:
        assert lock == tmp_path / ".out.lock"
        _refused(
            ["simulate", str(short), "--out", str(out), "--quiet"],
            capsys,
            f"--out {out}: another closedchain run is writing it",
        )
        _only(tmp_path, "short.toml", ".out.lock")
    _only(tmp_path, "short.toml")  # released and removed
    assert main(["simulate", str(short), "--out", str(out), "--quiet"]) == 0
    _only(tmp_path, "short.toml", "out")


@pytest.mark.parametrize(
    "kind, words",
    [
        ("folder", "is a folder, not a scenario file"),
        ("fifo", "is a FIFO (named pipe), not a scenario file"),
        ("-", "-: reading the scenario file from standard input is not supported"),
        ("missing", "no such scenario file"),
    ],
)
def test_the_scenario_path_says_what_it_is(tmp_path, capsys, kind, words):
    """Today a folder, a FIFO and - were all "no such scenario file" (a FIFO is not opened:
    reading it would block)."""
    path = {
        "folder": tmp_path / "a_folder",
        "fifo": tmp_path / "a_fifo",
        "-": "-",
        "missing": tmp_path / "nope.toml",
    }[kind]
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    for command in (["simulate", str(path)], ["sweep", str(path), "--n", "2"]):
        _refused(
            [*command, "--out", str(tmp_path / "out")],
            capsys,
            words.replace("scenario file", "scenario file" if command[0] == "simulate" else "sweep file"),
        )
    assert not (tmp_path / "out").exists()
