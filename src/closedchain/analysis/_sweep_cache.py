"""The sweep engine's disk cache (private: used by :mod:`._sweep_engine`).

A sweep's compiled summary library is cached by its C source (:func:`~closedchain.control.
compiled.build_library`), so finding it took deriving the graphs first: ~0.27 s of the
command's single-core start for ``sweep_line.toml``, every time. Its reference tables
(the controller's reference generator, one sample at a time: ~0.16 s for the file's two
periods) were made again too. Both are now found by a description of what they are made
from, :func:`~closedchain.control.compiled.model_key`: the scenario (``repr``: every
number that enters), the step's layout (or the period and run length), closedchain's
version and a digest of its source. A changed scenario value or source line changes the
key; the first process derives and stores, later ones load. A scenario with a part that
has no value ``repr`` (a callable trajectory: only its address prints) is never cached
(:func:`~closedchain.control.compiled.model_key` is None). A damaged table file (a killed
writer, a bad disk block) is made again and replaced.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .._files import store_atomic
from ..control.compiled import Library, Scan, cache_dir, model_key, model_library

__all__ = ["cached_reference_table", "cached_summary_library"]

#: The summary library's scan (a fold that keeps only its final accumulator).
SUMMARY_SCAN = Scan("summary", "summary_step", keep=False)


def cached_summary_library(scenario, layout, build: Callable[[], list]) -> Library:
    """The summary library of ``scenario`` under ``layout``: ``build()`` (its functions)
    runs only where no process of this installation compiled it before.

    Parameters
    ----------
    scenario : Scenario
    layout : StepLayout
    build : callable
        ``build() -> [summary_step, start]`` (CasADi functions).

    Returns
    -------
    Library
    """
    return model_library(model_key("sweep summary", scenario, layout), build, scans=[SUMMARY_SCAN])


def cached_reference_table(
    scenario, period: float, samples: int, make: Callable[[], tuple]
) -> tuple[np.ndarray, np.ndarray, object]:
    """(references (k, reference size), desired poses (k, pose size), refused) of
    ``scenario`` at ``period`` (s) for ``samples`` samples: ``make()`` (the same triple)
    runs only where no process of this installation stored it before; a table whose
    generator refused a sample (``refused`` not None) is not stored.

    Parameters
    ----------
    scenario : Scenario
    period : float
        s.
    samples : int
    make : callable
        ``make() -> (references, poses, refused)``.

    Returns
    -------
    tuple
        ``(references, poses, refused)``.
    """
    key = model_key("sweep reference table", scenario, float(period), int(samples))
    if key is None:
        return make()
    path = cache_dir() / "models" / f"{key}.npz"
    try:
        with np.load(path) as stored:
            return stored["references"], stored["poses"], None
    except Exception:  # noqa: BLE001 - missing or damaged (BadZipFile, EOFError, ...): made again
        pass
    references, poses, refused = make()
    if refused is None:  # where the cache cannot be written: made again next time
        store_atomic(path, lambda scratch: np.savez(scratch, references=references, poses=poses))
    return references, poses, refused
