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
_seen = threading.Event()  # a Ctrl-C came during the guarded command (not cleared)


def _handler(signum, frame):
    _pending.set()
    _seen.set()
    raise KeyboardInterrupt


def check() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C is pending (swallowed on its way).

    Raises
    ------
    KeyboardInterrupt
        A Ctrl-C is pending (until :func:`clear`).
    """
    if _pending.is_set():
        raise KeyboardInterrupt


def clear() -> None:
    """The command has handled the Ctrl-C."""
    _pending.clear()


@contextlib.contextmanager
def sigint_guard(*, ignore_after: bool = False):
    """Install the handler for the duration of a command, where SIGINT has Python's own
    handler (not where it is ignored, as for a background job, or in another thread).

    ``ignore_after`` (the command-line entry point, about to exit with 130): after a Ctrl-C
    the command has handled, SIGINT is ignored from the guard's end on, and CPython's
    "unhandled KeyboardInterrupt" mark is taken back (:func:`_forget_unhandled`).
    Measured: 3 of 15 interrupted pre-run checks exited with status -2, after the one-line
    message, because of that mark.

    Parameters
    ----------
    ignore_after : bool
        Ignore SIGINT after the guard once a Ctrl-C was handled.

    Yields
    ------
    None
        The guarded command runs in the ``with`` block.

    Raises
    ------
    KeyboardInterrupt
        At a Ctrl-C, as Python's own handler (and marked pending for :func:`check`).
    """
    clear()
    _seen.clear()
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    previous = signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        handled = ignore_after and _seen.is_set()
        signal.signal(signal.SIGINT, signal.SIG_IGN if handled else previous)
        if handled:
            _forget_unhandled()
        clear()


def _forget_unhandled() -> None:
    """Clear CPython's ``_Py_UnhandledKeyboardInterrupt``. The interpreter sets it whenever
    a KeyboardInterrupt leaves code that C evaluates with ``PyRun_*`` (CasADi's bindings
    do), even when Python code then catches it, and at exit it then kills itself with
    SIGINT (status -2) instead of returning the command's 130. No-op where the symbol is
    absent (another interpreter)."""
    try:
        import ctypes

        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ImportError, ValueError, AttributeError, OSError):
        pass
