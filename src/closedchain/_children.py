"""Forked helper processes that die with the process that forked them (private; shared by
the analysis layer's sweep workers and the interfaces' figure processes).

A worker forked from a command holds what the command holds (its output folder's lock,
its pipes). Killed alone (SIGTERM from ``timeout`` or a scheduler, SIGKILL from the OOM
killer), the command would leave its workers running for good, holding them. On Linux
``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill the child when its parent dies
(prctl(2)); the parent's pid, checked after the call, closes the race of a parent that
died before it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading

__all__ = ["die_with_parent", "hold_sigint", "ignore_sigint"]

#: prctl(2)'s option: the signal the child gets when its parent dies.
PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """In a child forked from process ``parent``: be killed (SIGKILL) when it dies; exit at
    once where it has died already. A no-op off Linux.

    Parameters
    ----------
    parent : int
        The forking process's id (``os.getpid()`` before the fork).
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the parent's own cleanup is all there is
        return
    if os.getppid() != parent:
        os._exit(1)


def ignore_sigint(parent: int | None = None) -> None:
    """A worker's start: ignore SIGINT (a terminal sends it to the whole process group;
    the parent stops its workers itself) and, given the ``parent``'s id, die with it.

    Parameters
    ----------
    parent : int or None
        See :func:`die_with_parent`; None: SIGINT only.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent is not None:
        die_with_parent(parent)


@contextlib.contextmanager
def hold_sigint():
    """SIGINT ignored in the ``with`` block: a Ctrl-C being handled (its workers stopped,
    its finished runs written) is not cut short by a second one. (Ignored, not blocked: a
    signal blocked in this thread is delivered to another, and Python runs its handler
    here all the same.) A no-op outside the main thread.

    Yields
    ------
    None
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
