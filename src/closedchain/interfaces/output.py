"""Writing results all-or-nothing, into an ``--out`` that is checked and locked first.

* :func:`check_output`, before any work: ``--out`` is not empty, not the current folder
  (or one holding it), not an existing non-empty folder or an existing file unless
  ``--force``, and a probe (a staging folder created and removed beside it, with a
  folder of the target's own name inside) shows it can be created there: a name too
  long, a read-only or virtual file system (/proc), a full disk are found then.
* :func:`output_lock`: an exclusive ``flock`` on ``.<name>.lock`` beside the target,
  held while the command runs, so a second run into the same ``--out`` is refused.
* :func:`staged_output`: everything is written into a hidden staging folder beside the
  target and moved into place only when complete; ``force`` replaces an existing
  target whole. A failure (a full disk while writing included) leaves nothing behind.

Every refusal is a one-line :class:`~closedchain.errors.ConfigError`.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigError

if TYPE_CHECKING:  # the analysis layer is imported where it is used: ``--help`` stays light
    from ..analysis.scenario import ScenarioRun

__all__ = [
    "check_jobs",
    "check_output",
    "output_lock",
    "scenario_json",
    "staged_output",
    "write_json",
    "write_run",
]


def _show(target: Path) -> str:
    text = str(target)
    return text if len(text) <= 100 else f"{text[:60]}...{text[-30:]} ({len(text)} characters)"


def _prefix(target: Path) -> str:
    """Hidden name prefix of the files beside ``target``, short enough for any file system."""
    name = target.name
    if len(os.fsencode(name)) > 100:
        name = f"{name[:40]}-{hashlib.sha1(os.fsencode(name)).hexdigest()[:12]}"
    return f".{name}"


def _existing_ancestor(target: Path) -> Path:
    parent = target.parent
    while not os.path.lexists(parent) and parent != parent.parent:
        parent = parent.parent
    return parent


def check_output(target, *, is_file: bool = False, force: bool = False, keep=()) -> Path:
    """Return ``--out target`` as a Path, or raise :class:`ConfigError` (one line) BEFORE any
    work when it cannot or must not be written (see the module docstring).

    Parameters
    ----------
    target : str or Path
        The ``--out`` value.
    is_file : bool
        The target is a file (animate's GIF), not a folder.
    force : bool
        An existing target may be replaced.
    keep : iterable of path
        Paths that must survive (the scenario file), so a target holding one is refused
        even with force.

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        An empty name, a folder where a file is expected (or the reverse), the current
        folder or one holding a kept path, an existing non-empty target without
        ``force``, or a parent that cannot be written (the probe's error).
    """
    if str(target) == "":
        raise ConfigError(f"--out '': expected {'a file' if is_file else 'a folder'} name")
    target = Path(target)
    kind = "a file path" if is_file else "a folder"
    exists, is_dir = os.path.lexists(target), os.path.isdir(target)  # no OSError: ENAMETOOLONG
    if exists and (is_dir if is_file else not is_dir):
        raise ConfigError(
            f"--out {_show(target)}: exists and is "
            f"{'a folder' if is_file else 'not a folder'}; expected {kind}"
        )
    here = target.resolve()
    for path in (Path.cwd(), *map(Path, keep)):
        path = path.resolve()
        if path == here or here in path.parents:
            what = "the current folder" if path == Path.cwd().resolve() else str(path)
            raise ConfigError(
                f"--out {_show(target)}: is or holds {what}; expected a folder of "
                "its own (it is replaced whole)"
            )
    if exists and not force and (is_file or any(target.iterdir())):
        raise ConfigError(
            f"--out {_show(target)}: exists{'' if is_file else ' and is not empty'}"
            "; use --force to replace it"
        )
    parent = _existing_ancestor(target)
    if not parent.is_dir():
        raise ConfigError(f"--out {_show(target)}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {_show(target)}: cannot write in {parent}")
    _probe(target, parent)
    return target


def _probe(target: Path, parent: Path) -> None:
    """Create and remove a staging folder in ``parent`` holding the target's path below it."""
    probe = None
    try:
        probe = Path(tempfile.mkdtemp(prefix=f"{_prefix(target)}-probe-", dir=parent))
        (probe / target.resolve().relative_to(parent.resolve())).mkdir(parents=True)
    except OSError as error:
        raise ConfigError(
            f"--out {_show(target)}: cannot create it in {parent}: {error.strerror or error}"
        ) from None
    finally:
        if probe is not None:
            shutil.rmtree(probe, ignore_errors=True)


@contextlib.contextmanager
def output_lock(target):
    """Hold an exclusive lock on ``.<name>.lock`` beside ``target`` (in its nearest existing
    folder); :class:`ConfigError` at once when another run holds it. Removed on exit.

    Parameters
    ----------
    target : str or Path
        The ``--out`` target.

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    ConfigError
        The lock file cannot be created, or another run holds it.
    """
    target = Path(target)
    parent = _existing_ancestor(target)
    relative = target.resolve().relative_to(parent.resolve())
    name = (
        _prefix(target)
        if len(relative.parts) == 1
        else f".{hashlib.sha1(os.fsencode(str(relative))).hexdigest()[:16]}"
    )
    path = parent / f"{name}.lock"
    for _ in range(10):  # another run may remove the file between our open and flock
        try:
            handle = open(path, "a+")
        except OSError as error:
            raise ConfigError(
                f"--out {_show(target)}: cannot create its lock file {path}: {error.strerror}"
            ) from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            raise ConfigError(
                f"--out {_show(target)}: another closedchain run is writing it (it holds {path})"
            ) from None
        try:
            same = os.stat(path).st_ino == os.fstat(handle.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        handle.close()
    else:
        raise ConfigError(f"--out {_show(target)}: cannot lock {path}")
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # while still holding it: a waiting run retries on a new file
        handle.close()


@contextlib.contextmanager
def staged_output(target, *, force: bool = False):
    """Yield a staging folder; on success it becomes ``target``. An existing ``target`` is
    replaced whole when ``force`` or when it is an empty folder, and refused otherwise.
    An OSError while writing (a full disk: ENOSPC) is a one-line :class:`ConfigError`.

    Parameters
    ----------
    target : str or Path
        The ``--out`` folder.
    force : bool
        Replace an existing non-empty target.

    Yields
    ------
    Path
        The staging folder to write into.

    Raises
    ------
    ConfigError
        :func:`check_output` refuses the target, it appeared non-empty while running, or
        writing failed (nothing is left behind).
    """
    target = Path(target)
    check_output(target, force=force)
    staging = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f"{_prefix(target)}-", dir=target.parent))
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)  # mkdtemp makes it 0700; the result is not secret
        yield staging
        if target.exists() or target.is_symlink():
            if not (force or (target.is_dir() and not any(target.iterdir()))):
                raise ConfigError(
                    f"--out {_show(target)}: appeared while running and is not "
                    "empty; use --force to replace it"
                )
            old = Path(tempfile.mkdtemp(prefix=f"{_prefix(target)}-old-", dir=target.parent))
            target.rename(old / "old")
            staging.rename(target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            staging.rename(target)
    except OSError as error:
        what = {errno.ENOSPC: "no space left on the device", errno.EDQUOT: "disk quota exceeded"}.get(
            error.errno or 0, error.strerror or str(error)
        )
        raise ConfigError(f"--out {_show(target)}: writing failed ({what}); nothing written") from None
    finally:
        if staging is not None and staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def write_json(path: Path, data) -> None:
    """JSON with NaN/inf refused (a results file never holds a silent NaN).

    Parameters
    ----------
    path : Path
        The file written (UTF-8, indented, a final newline).
    data : object
        JSON-ready data.

    Raises
    ------
    ValueError
        ``data`` holds a NaN or an infinity.
    """
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def write_run(folder: Path, run: "ScenarioRun") -> None:
    """``timeseries.csv`` and ``metrics.json`` (metrics + the scenario) of one run.

    Parameters
    ----------
    folder : Path
        Written into (made if missing).
    run : ScenarioRun
        The run.
    """
    folder.mkdir(parents=True, exist_ok=True)
    run.result.write_csv(folder / "timeseries.csv")
    write_json(folder / "metrics.json", {**run.metrics, "scenario": scenario_json(run.scenario)})


def scenario_json(scenario) -> dict:
    """The scenario as its file's document (it round-trips), or its name and why not where a
    part of it (a Python callable trajectory) has no file form.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    dict
        The scenario file's document, or ``{"name": ..., "note": why not}``.
    """
    from ..analysis.config import scenario_document

    try:
        return scenario_document(scenario)
    except ConfigError as error:
        return {"name": scenario.name, "note": str(error)}


def check_jobs(args, option: str = "--jobs", key: str = "jobs") -> None:
    """``args.<key>`` (a worker count or None): at least 1 (else :class:`ConfigError`);
    more than the CPU cores is capped at their number, with a note on stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (changed in place where capped).
    option : str
        The option's name in messages.
    key : str
        Its attribute in ``args``.

    Raises
    ------
    ConfigError
        A count that is not an integer >= 1.
    """
    jobs = getattr(args, key, None)
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"{option} {jobs!r}: expected at least 1")
    cores = os.cpu_count() or 1
    if jobs is not None and jobs > cores:
        print(f"note: {option} {jobs} is more than the {cores} CPU cores; using {cores}", file=sys.stderr)
        setattr(args, key, cores)
