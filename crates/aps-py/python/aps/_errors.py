"""The exception tree of APS: every error a Rust function raises is one of these.

``ApsError`` is the base; catch it to catch anything APS raises. The Rust message is kept
intact as the exception's text.
"""

from __future__ import annotations

__all__ = [
    "ApsError",
    "InvalidInputError",
    "ApsIOError",
    "InfeasibleError",
    "SolverError",
    "MissionError",
    "InternalError",
]


class ApsError(Exception):
    """Base of every APS error."""


class InvalidInputError(ApsError, ValueError):
    """Bad input: a value, an array's shape or dtype, a setting, a file's contents."""


class ApsIOError(ApsError, OSError):
    """A file could not be read or written."""


class InfeasibleError(ApsError):
    """A problem has no solution (a hop its bounds cannot fly in the time given)."""


class SolverError(ApsError):
    """A solver failed (not the same as a time limit, which is a status)."""


class MissionError(ApsError):
    """A mission failed in flight (a crash is an outcome in the summary, not this)."""


class InternalError(ApsError):
    """A bug in APS (a Rust panic): please report it with the message."""
