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
    "MissingDependencyError",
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


class MissingDependencyError(ClosedChainError, ImportError):
    """An optional extra (MuJoCo, Pinocchio) is needed but not installed; says how to install it."""
