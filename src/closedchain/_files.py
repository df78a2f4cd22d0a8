"""Cache files written whole or not at all (private: the model, reference-table and gain caches).

A cache file is read by later processes, perhaps while another writes it: each is written
to a scratch folder beside it and moved into place (``os.replace``, atomic on one file
system), so a reader sees the old file, the new one or none, never a part. A cache that
cannot be written (read-only, full disk) is not an error: the value is simply made again
next time.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["store_atomic"]


def store_atomic(path: Path, write: Callable[[Path], object]) -> bool:
    """Write ``path`` whole: ``write(scratch)`` writes a file of the same name in a scratch
    folder beside it, which is then moved onto ``path``; whether it was stored (False where
    the folder cannot be made or written: nothing is left behind then).

    Parameters
    ----------
    path : Path
        The file stored (its folder made).
    write : callable
        ``write(scratch_path)``, writing the whole file there.

    Returns
    -------
    bool
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as scratch:
            partial = Path(scratch) / path.name
            write(partial)
            os.replace(partial, path)  # concurrent writers agree
    except OSError:
        return False
    return True
