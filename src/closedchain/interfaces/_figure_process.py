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
thread). It ignores Ctrl-C (the command kills it), and a failure of its figures (an
exit status other than 0) has the command draw them itself, raising what they raise.
"""

from __future__ import annotations

import os
import pickle
import signal
from pathlib import Path

from . import sweep_plots

__all__ = ["FigureProcess"]


def _serve(read_end: int, write_end: int) -> None:
    """The forked process: import matplotlib, read one job from the pipe, draw it."""
    os.close(write_end)  # the command's alone: its close is this end's EOF
    import matplotlib.figure  # noqa: F401  (the import this process exists to do early)

    with os.fdopen(read_end, "rb") as pipe:
        rows, summary, folder, title = pickle.load(pipe)  # EOF: the command drew nothing
    with sweep_plots.sweep_figures(rows, summary, Path(folder), title):
        pass


class FigureProcess:
    """The forked figure process of one sweep command (:meth:`start`, then :meth:`draw`
    once, then :meth:`finish`; :meth:`stop` on any error)."""

    def __init__(self, pid: int, write_end: int):
        self.pid: int | None = pid
        self._write_end: int | None = write_end

    @classmethod
    def start(cls) -> "FigureProcess | None":
        """Fork it (None where this process may not fork: see the module docstring).

        Returns
        -------
        FigureProcess or None
        """
        read_end, write_end = os.pipe()
        pid = sweep_plots._fork(_serve, read_end, write_end)
        os.close(read_end)
        if pid is None:
            os.close(write_end)
            return None
        return cls(pid, write_end)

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
        if self._write_end is None:
            return False
        try:
            with os.fdopen(self._write_end, "wb") as pipe:
                pickle.dump((rows, summary, str(folder), title), pipe, protocol=pickle.HIGHEST_PROTOCOL)
        except (BrokenPipeError, pickle.PicklingError):
            return False
        finally:
            self._write_end = None
        return True

    def finish(self) -> bool:
        """Wait for it (at most :data:`~.sweep_plots.CHILD_DEADLINE` s); whether both figures
        were drawn (exit status 0).

        Returns
        -------
        bool
        """
        if self.pid is None:
            return False
        status, self.pid = sweep_plots._wait(self.pid, sweep_plots.CHILD_DEADLINE), None
        return status == 0

    def stop(self) -> None:
        """Kill it if it still runs and reap it (no orphan left: an error, a Ctrl-C)."""
        if self._write_end is not None:
            os.close(self._write_end)
            self._write_end = None
        if self.pid is not None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(self.pid, 0)
            self.pid = None
