"""Ctrl-C that a library cannot swallow.

CasADi consumes a KeyboardInterrupt raised while it builds a function graph (the
first control period of a run, the controller's construction): the run then goes
on as if nothing happened. :func:`sigint_guard` installs a SIGINT handler that
raises KeyboardInterrupt as Python's does and also marks the interrupt pending;
the commands' progress callbacks call :func:`check`, which raises it again at the
next sample or run until the command has seen it (:func:`clear`).
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["check", "clear", "sigint_guard"]

_pending = threading.Event()


def _handler(signum, frame):
    _pending.set()
    raise KeyboardInterrupt


def check() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C is pending (swallowed on its way)."""
    if _pending.is_set():
        raise KeyboardInterrupt


def clear() -> None:
    """The command has handled the Ctrl-C."""
    _pending.clear()


@contextlib.contextmanager
def sigint_guard():
    """Install the handler for the duration of a command, where SIGINT has Python's own
    handler (not where it is ignored, as for a background job, or in another thread)."""
    clear()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    previous = signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        clear()
