"""The sweep's figures drawn by a process forked at the command's start (private: used by
:mod:`.sweep_cli`).

``import matplotlib.figure`` costs ~0.4 s, and the command's start (the scenario's parsing,
the path check, the rollouts' compilation or loading) runs on one core. So the command
forks this process first: it imports matplotlib on the other core and waits. Once the
runs are done, it is sent the rows (a pickle through a pipe: ~30 ms for 10 000 rows) and
draws both figures (:func:`.sweep_plots.sweep_figures`: the second in a child of its own)
while the command writes the table, summary.json and the report. The command never
imports matplotlib then.

It is forked only where :func:`.sweep_plots._fork` may fork (Linux, no other Python
thread), for at most :data:`MOST_RUNS` runs (beyond, its copy of the rows would cost more
memory than the import costs time). It ignores Ctrl-C and dies with the command; it leads a
process group of its own, which the command kills whole on an error (the child drawing
the second figure with it). The job is written with the same deadline as the wait: a
stalled figure process never stalls the command. It reports "drawn" through a second
pipe, not its exit status: a library of the command may reap every child (Dask's local
cluster does), so the status may be gone. Where it does not report (it failed, died or
took over :data:`~.sweep_plots.CHILD_DEADLINE` s), the command draws the figures itself,
raising what they raise.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import time
from pathlib import Path

from . import sweep_plots

__all__ = ["FigureProcess"]

#: Most runs whose figures the figure process draws (~0.84 MB of pickled rows per 1000).
MOST_RUNS = 200_000

#: The byte the figure process writes once both figures are drawn.
DRAWN = b"1"


def _serve(job_in: int, job_out: int, status_in: int, status_out: int) -> None:
    """The forked process: import matplotlib, read one job, draw it, report it drawn."""
    os.close(job_out)  # the command's ends alone: their close is this process's EOF
    os.close(status_in)
    import matplotlib.figure  # noqa: F401  (the import this process exists to do early)

    with os.fdopen(job_in, "rb") as pipe:
        rows, summary, folder, title = pickle.load(pipe)  # EOF: the command drew nothing
    with sweep_plots.sweep_figures(rows, summary, Path(folder), title):
        pass
    os.write(status_out, DRAWN)


def _reap(pid: int) -> None:
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:  # reaped already (a library's child watcher)
        pass


def _close(descriptor: int | None) -> None:
    if descriptor is not None:
        os.close(descriptor)


class FigureProcess:
    """The forked figure process of one sweep command (:meth:`start`, then :meth:`draw`
    once, then :meth:`finish`; :meth:`stop` on any error, a no-op after :meth:`finish`)."""

    def __init__(self, pid: int, job: int, status: int):
        self.pid: int | None = pid
        self._job: int | None = job  # write end: the job's pickle
        self._status: int | None = status  # read end: DRAWN, or EOF where it failed

    @classmethod
    def start(cls) -> "FigureProcess | None":
        """Fork it (None where this process may not fork: see the module docstring).

        Returns
        -------
        FigureProcess or None
        """
        job_in, job_out = os.pipe()
        status_in, status_out = os.pipe()
        pid = sweep_plots._fork(_serve, job_in, job_out, status_in, status_out, group=True)
        os.close(job_in)
        os.close(status_out)
        if pid is None:
            os.close(job_out)
            os.close(status_in)
            return None
        return cls(pid, job_out, status_in)

    def draw(self, rows: list[dict], summary: dict, folder: Path, title: str) -> bool:
        """Send it the figures' job (``folder/sweep.png`` and ``folder/sensitivity.png`` of
        :func:`.sweep_plots.sweep_figures`); False where it is gone (then draw them here).

        Parameters
        ----------
        rows : list of dict
        summary : dict
        folder : Path
        title : str

        Returns
        -------
        bool
            Whether the job was handed over.
        """
        handed = self._send(rows, summary, folder, title)
        if not handed:
            self.stop()  # gone, or too slow to read: it draws nothing then
        return handed

    def _send(self, rows: list[dict], summary: dict, folder: Path, title: str) -> bool:
        """Write the job to the pipe, within the deadline."""
        if self._job is None:
            return False
        try:
            data = memoryview(pickle.dumps((rows, summary, str(folder), title), pickle.HIGHEST_PROTOCOL))
        except pickle.PicklingError:
            return False
        job, self._job = self._job, None
        os.set_blocking(job, False)  # a stalled reader must not stall the command
        deadline = time.monotonic() + sweep_plots.CHILD_DEADLINE
        try:
            while data:
                _, ready, _ = select.select([], [job], [], max(0.0, deadline - time.monotonic()))
                if not ready:
                    return False  # then stop() ends it
                try:
                    data = data[os.write(job, data[: 1 << 16]) :]
                except BlockingIOError:
                    continue
        except OSError:  # BrokenPipeError: it is gone
            return False
        finally:
            os.close(job)
        return True

    def finish(self) -> bool:
        """Wait for its report (at most :data:`~.sweep_plots.CHILD_DEADLINE` s), then end it;
        whether both figures were drawn.

        Returns
        -------
        bool
        """
        drawn = False
        if self._status is not None:
            ready, _, _ = select.select([self._status], [], [], sweep_plots.CHILD_DEADLINE)
            drawn = bool(ready) and os.read(self._status, 1) == DRAWN
        if drawn:  # it only has its exit left: reaped, not killed
            _close(self._status)
            self._status = None
            pid, self.pid = self.pid, None
            if pid is not None:
                _reap(pid)
        self.stop()
        return drawn

    def stop(self) -> None:
        """End it if it still runs and reap it where no one else did (no orphan, no zombie:
        an error, a Ctrl-C); close the pipes."""
        _close(self._job)
        _close(self._status)
        self._job = self._status = None
        if self.pid is not None:
            pid, self.pid = self.pid, None
            for kill in (os.killpg, os.kill):  # its group (the child drawing the second figure)
                try:
                    kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            _reap(pid)
