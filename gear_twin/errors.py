"""Errors a user can act on.

Every error raised for bad input (a config key, a command-line value, a file) is a
:class:`GearTwinError` whose message is ONE line that names the offending key or value.
The command line prints it as ``gear-twin: error: <message>`` and exits with status 2;
nodes log it and refuse the parameter. Programming errors stay ordinary exceptions.

An error about one quantity carries it as fields — ``key`` (the core's name: a config
key, a function argument), ``value``, ``unit``, ``reason`` — and its message is made
from them (``<key> = <value>: <reason>``). A front end names its own option or parameter
with :meth:`GearTwinError.renamed`, looking the key up in its table; it never parses the
message text.

>>> e = GearTwinError("must be >= 2", key="population", value=1)
>>> str(e), e.key, e.value, e.reason
('population = 1: must be >= 2', 'population', 1, 'must be >= 2')
>>> str(e.renamed("--pop", sep=" "))
'--pop 1: must be >= 2'
>>> str(GearTwinError("needs at least one value", key="speeds_rpm"))
'speeds_rpm: needs at least one value'
>>> str(GearTwinError("standard output is closed"))
'standard output is closed'
"""
from __future__ import annotations

import difflib
import reprlib
from typing import Any

#: ``value`` of an error that names no value (``speeds_rpm: needs at least one value``)
_NO_VALUE: Any = type("NoValue", (), {"__repr__": lambda self: "<no value>"})()


class GearTwinError(Exception):
    """A user-facing error with a one-line message naming the bad key or value.

    ``GearTwinError(reason)`` is a plain one-line message. With ``key`` it is about one
    quantity: the message is ``<kind> <key><sep><shown>: <reason>`` — ``shown`` the text of
    ``value`` in the message (default: its bounded repr, :func:`short_repr`), ``sep``
    ``" = "`` (``" "``, ``" contains "`` … where the message says so), ``kind`` an
    optional word before the key (``parameter``); without a value ``<key>: <reason>``.
    ``unit`` is the unit of ``value`` (SI unless it says otherwise), for the front ends.
    """

    def __init__(self, reason: object, *, key: str | None = None, value: Any = _NO_VALUE,
                 unit: str | None = None, shown: str | None = None, sep: str = " = ",
                 kind: str = "") -> None:
        self.reason = " ".join(str(reason).split())
        self.key = key
        self.has_value = value is not _NO_VALUE or shown is not None
        self.value = None if value is _NO_VALUE else value
        self.unit = unit
        self.shown = shown if shown is not None or not self.has_value else short_repr(value)
        self.sep = sep
        self.kind = kind
        super().__init__(self._line())

    def _line(self) -> str:
        if self.key is None:
            return self.reason
        head = f"{self.kind} {self.key}" if self.kind else str(self.key)
        if self.has_value:
            head += f"{self.sep}{self.shown}"
        return " ".join(f"{head}: {self.reason}".split())

    def _fields(self) -> dict[str, Any]:
        fields = dict(key=self.key, unit=self.unit, sep=self.sep, kind=self.kind)
        if self.has_value:
            fields.update(value=self.value, shown=self.shown)
        return fields

    def renamed(self, key: str, cls: type | None = None, **changes: Any) -> GearTwinError:
        """The same error (same value, reason; same class unless ``cls``) naming ``key``
        instead — a front end's option or parameter; ``changes`` replace other fields
        (``sep``, ``kind``, ``value`` with ``shown``, ``reason``)."""
        fields = {**self._fields(), "key": key, **changes}
        if "value" in changes and "shown" not in changes:
            fields["shown"] = None
        reason = fields.pop("reason", self.reason)
        new = _rebuild(cls or type(self), reason, fields)
        new.__dict__.update({k: v for k, v in self.__dict__.items()
                             if k not in new.__dict__})   # a subclass's own attributes
        new.__cause__ = self.__cause__
        return new

    def __reduce__(self):   # the fields survive pickling (process pools, Dask workers)
        return (_rebuild, (type(self), self.reason, self._fields()), dict(self.__dict__))


def _rebuild(cls: type[GearTwinError], reason: str, fields: dict) -> GearTwinError:
    """An error of ``cls`` from its fields (also for a subclass with its own __init__)."""
    new = cls.__new__(cls)
    GearTwinError.__init__(new, reason, **fields)
    return new


class ConfigError(GearTwinError):
    """Invalid configuration file or value (names the dotted key and the value)."""


class DataError(GearTwinError):
    """Unreadable, corrupt or incomplete input data (bags, CSV logs)."""


def did_you_mean(word: object, options) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options`` to ``word``, or ``''``."""
    match = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


#: the bounded repr of error messages: at most 3 levels deep and 8 items per container,
#: so that the cost of a message does not depend on the size of the value (a config alias
#: bomb expands to 10^9 values; ``repr`` of it would take minutes and gigabytes)
_REPR = reprlib.Repr()
_REPR.maxlevel = 3
for _name in ("maxtuple", "maxlist", "maxdict", "maxset", "maxfrozenset", "maxdeque",
              "maxarray"):
    setattr(_REPR, _name, 8)
_REPR.maxstring = _REPR.maxlong = _REPR.maxother = 80


def short_repr(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (for one-line messages); its cost is
    bounded whatever the size of ``value`` (:mod:`reprlib`: 3 levels, 8 items each).

    >>> short_repr([[1, 2]] * 10**6)
    '[[1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], ...'
    >>> short_repr("x" * 10**7)[:12]
    "'xxxxxxxxxxx"
    """
    try:
        if isinstance(value, (str, bytes)):   # linear anyway: cut it, keep every character
            text = repr(value[:limit + 1])
        else:
            text = _REPR.repr(value)
    except ValueError:   # an int beyond Python's str() digit limit
        text = f"<{type(value).__name__} too large to print>"
    return text if len(text) <= limit else text[:limit - 3] + "..."
