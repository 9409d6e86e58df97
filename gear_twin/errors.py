"""Errors a user can act on.

Every error raised for bad input (a config key, a command-line value, a file) is a
:class:`GearTwinError` whose message is ONE line that names the offending key or value.
The command line prints it as ``gear-twin: error: <message>`` and exits with status 2;
nodes log it and refuse the parameter. Programming errors stay ordinary exceptions.
"""
from __future__ import annotations

import difflib


class GearTwinError(Exception):
    """A user-facing error with a one-line message naming the bad key or value."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class ConfigError(GearTwinError):
    """Invalid configuration file or value (names the dotted key and the value)."""


class DataError(GearTwinError):
    """Unreadable, corrupt or incomplete input data (bags, CSV logs)."""


def did_you_mean(word: object, options) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options`` to ``word``, or ``''``."""
    match = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def short_repr(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (for one-line messages)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."
