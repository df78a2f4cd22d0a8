"""Progress bars on stderr (tqdm, imported when a bar is first needed)."""

from __future__ import annotations

import contextlib
import sys

from . import interrupts

__all__ = ["run_bar", "sample_bar"]


def run_bar(description: str, quiet: bool):
    """A tqdm bar and a ``progress(name, done, total)`` callback that drives it."""
    from tqdm import tqdm
    bar = tqdm(total=1, desc=description, unit="run", disable=quiet, file=sys.stderr)

    def progress(name, done, total):
        interrupts.check()
        bar.total = total
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()
    return bar, progress


@contextlib.contextmanager
def sample_bar(description: str, quiet: bool):
    """A ``progress(done, total)`` callback whose tqdm bar (control samples) is drawn at
    the first sample, so that an error raised before the run starts stays one line."""
    bars = []

    def progress(done, total):
        interrupts.check()           # a Ctrl-C that CasADi swallowed
        if not bars:
            from tqdm import tqdm
            bars.append(tqdm(total=total, desc=description, unit="sample", disable=quiet,
                             file=sys.stderr, mininterval=0.2))
        bars[0].update(done - bars[0].n)
    try:
        yield progress
    finally:
        if bars:
            bars[0].close()
