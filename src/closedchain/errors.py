"""Exceptions raised by closedchain.

Every error a user can cause by bad input derives from :class:`ClosedChainError`;
its message is one line that names the offending value and what was expected.
The command line turns these into exit status 2.
"""

from __future__ import annotations

__all__ = [
    "ClosedChainError",
    "ParameterError",
    "ShapeError",
    "UnreachableError",
    "SingularConfigurationError",
    "ConfigError",
    "UrdfError",
    "MissingDependencyError",
    "MissingRunError",
    "Interrupted",
    "WorkerError",
    "is_interrupt",
]


class ClosedChainError(Exception):
    """Base class of all errors caused by the user's input or by the task."""


class ParameterError(ClosedChainError, ValueError):
    """A parameter has a wrong value (non-positive length, NaN, bad sign, ...)."""


class ShapeError(ClosedChainError, ValueError):
    """An array argument has the wrong shape or contains non-finite entries."""


class UnreachableError(ClosedChainError, ValueError):
    """A Cartesian point lies outside an arm's reachable annulus."""


class SingularConfigurationError(ClosedChainError, RuntimeError):
    """The decoupling matrix (or an arm Jacobian) is singular or too ill-conditioned."""


class ConfigError(ClosedChainError, ValueError):
    """A scenario file has an unknown key, a wrong type or a bad value."""


class UrdfError(ClosedChainError, ValueError):
    """A URDF file, or the chain asked of it, is not what an arm needs (missing file or
    link, no serial chain, an unsupported joint type, a missing inertial, a bad lock)."""


class MissingDependencyError(ClosedChainError, ImportError):
    """An optional extra (MuJoCo, Pinocchio) is needed but not installed; says how to install it."""


class MissingRunError(ClosedChainError, KeyError):
    """A run that a table of results needs (a comparison's case) is not among them; the
    message names it. A KeyError too: code that skips a missing case keeps doing so."""

    def __str__(self) -> str:  # KeyError's would quote the message
        return str(self.args[0]) if self.args else ""


class WorkerError(ClosedChainError, RuntimeError):
    """A worker process of a batch died (killed: out of memory, a signal) or raised an
    error that could not be sent back as itself; the message says which and why."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) stopped a batch of runs; its workers are already stopped.

    A KeyboardInterrupt (code that does not know it still sees Ctrl-C), carrying what
    was finished before it: ``finished`` (runs by name, or rows) and ``total``, the
    number of runs planned.
    """

    def __init__(self, finished=None, total: int = 0):
        super().__init__(f"interrupted: {len(finished or ())} of {total} runs finished")
        self.finished = finished if finished is not None else {}
        self.total = total


def is_interrupt(error: BaseException | None) -> bool:
    """Whether an error is, or was caused by, the user's interrupt (SIGINT).

    True for a KeyboardInterrupt, or for the SystemError/RuntimeError a compiled call
    (CasADi, a generated extension) raises when SIGINT arrives inside it: the
    KeyboardInterrupt is then its cause or context. Also pydantic-core's SchemaError that
    names a KeyboardInterrupt: SIGINT while it builds a model's schema (the import of
    :mod:`closedchain.analysis.schema`) comes back as that error, with no cause.

    Parameters
    ----------
    error : BaseException or None
        Followed through its ``__cause__`` / ``__context__`` chain.

    Returns
    -------
    bool
    """
    while error is not None:
        if isinstance(error, KeyboardInterrupt) or (
            type(error).__name__ == "SchemaError" and "KeyboardInterrupt" in str(error)
        ):
            return True
        error = error.__cause__ or error.__context__
    return False
