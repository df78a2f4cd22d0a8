"""Progress bars on stderr (tqdm, imported when a bar is first needed)."""

from __future__ import annotations

import contextlib
import sys

from . import interrupts

__all__ = ["run_bar", "sample_bar"]


@contextlib.contextmanager
def _lazy_bar(description: str, quiet: bool, unit: str, **options):
    """A tqdm bar drawn at the first progress report, with that report's total: an error
    raised before the work starts stays one line, and the bar never shows a placeholder
    total (``0/1`` before ``0/39``). Yields ``bar_for(total)``, which makes or returns it."""
    bars: list = []

    def bar_for(total):
        if not bars:
            from tqdm import tqdm

            bars.append(
                tqdm(total=total, desc=description, unit=unit, disable=quiet, file=sys.stderr, **options)
            )
        return bars[0]

    try:
        yield bar_for
    finally:
        if bars:
            bars[0].close()


@contextlib.contextmanager
def run_bar(description: str, quiet: bool):
    """A ``progress(name, done, total)`` callback (runs of a study) that drives a bar.

    Parameters
    ----------
    description : str
        The bar's label.
    quiet : bool
        No bar (the callback still checks for a pending Ctrl-C).

    Yields
    ------
    callable
        ``progress(name, done, total)``: the run just finished, runs done, runs in all.

    Raises
    ------
    KeyboardInterrupt
        From the callback, where a Ctrl-C is pending (:func:`.interrupts.check`).
    """
    with _lazy_bar(description, quiet, "run") as bar_for:

        def progress(name, done, total):
            interrupts.check()
            bar = bar_for(total)
            bar.total = total
            bar.n = done
            bar.set_postfix_str(name)
            bar.refresh()

        yield progress


@contextlib.contextmanager
def sample_bar(description: str, quiet: bool):
    """A ``progress(done, total)`` callback whose bar counts control samples.

    Parameters
    ----------
    description : str
        The bar's label.
    quiet : bool
        No bar (the callback still checks for a pending Ctrl-C).

    Yields
    ------
    callable
        ``progress(done, total)``: samples done, samples in all.

    Raises
    ------
    KeyboardInterrupt
        From the callback, where a Ctrl-C is pending (:func:`.interrupts.check`).
    """
    with _lazy_bar(description, quiet, "sample", mininterval=0.2) as bar_for:

        def progress(done, total):
            interrupts.check()  # a Ctrl-C that CasADi swallowed
            bar = bar_for(total)
            bar.update(done - bar.n)

        yield progress
