"""Typed, range-checked access to one mapping of the raw (YAML) config.

A :class:`Checker` wraps the mapping of one config section and reads its values as numbers,
integers, choices, strings and lists, each checked (type, finiteness, range, unknown keys).
A bad value raises :class:`~gear_twin.errors.ConfigError` with one line naming the dotted
key, the value and the rule, e.g. ``gear_pair.helix_angle_deg = 95.0: must be in [0, 45]
deg``; unit factors (``scale``) are applied after the check, so the message shows the
value as written in the file. The loader (:mod:`gear_twin.config.loader`) builds the
typed :class:`~gear_twin.config.schema.Config` with it.
"""
from __future__ import annotations

import math
import re
from typing import Any, Literal, NoReturn, overload
from collections.abc import Mapping

from gear_twin.errors import ConfigError, did_you_mean, short_repr

#: bounds of gear_pair.teeth, and of every tooth number that sizes an array (--teeth, a
#: bag's or a CSV log's teeth): 500 teeth at most
TEETH_RANGE = (6, 500)

#: a float literal YAML 1.1 leaves as a string (``8.08e8``: no dot, no sign)
FLOAT_RE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


class Checker:
    """Typed access to one mapping of the raw config with dotted-key error messages."""

    def __init__(self, data: Any, prefix: str) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{prefix} = {short_repr(data)}: must be a mapping of keys")
        self.data = data
        self.prefix = prefix

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, value: Any, why: str) -> NoReturn:
        raise ConfigError(why, key=self.key(name), value=value)

    def get(self, name: str) -> Any:
        if name not in self.data:
            raise ConfigError(f"{self.key(name)} is missing")
        return self.data[name]

    def sub(self, name: str) -> Checker:
        return Checker(self.get(name), self.key(name))

    def no_unknown(self, known) -> None:
        for k in self.data:
            if k not in known:
                raise ConfigError(f"{self.key(str(k))}: unknown key"
                                  f"{did_you_mean(k, known)}")

    def number(self, name: str, lo: float | None = None, hi: float | None = None,
               unit: str = "", open_lo: bool = False, value: Any = None,
               key_suffix: str = "") -> float:
        v = self.get(name) if value is None else value
        label = name + key_suffix
        if isinstance(v, str) and FLOAT_RE.match(v.strip()):
            v = float(v)  # YAML 1.1 reads 8.08e8 (no dot, no sign) as a string
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(label, v, "must be a number")
        try:
            v = float(v)
        except OverflowError:  # an integer literal beyond the float range
            self.fail(label, v, "must be finite")
        if not math.isfinite(v):
            self.fail(label, v, "must be finite")
        u = f" {unit}" if unit else ""
        if lo is not None and (v < lo or (open_lo and v <= lo)):
            if hi is None:
                self.fail(label, v, f"must be {'>' if open_lo else '>='} {lo:g}{u}")
            self.fail(label, v, f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}]{u}")
        if hi is not None and v > hi:
            if lo is None:
                self.fail(label, v, f"must be <= {hi:g}{u}")
            self.fail(label, v, f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}]{u}")
        return v

    def integer(self, name: str, lo: int | None = None, hi: int | None = None,
                value: Any = None, key_suffix: str = "") -> int:
        v = self.get(name) if value is None else value
        label = name + key_suffix
        if isinstance(v, bool) or not isinstance(v, (int, float)) or \
                (isinstance(v, float) and (not math.isfinite(v) or v != int(v))):
            self.fail(label, v, "must be an integer")
        v = int(v)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            rng = f"[{lo}, {hi}]" if hi is not None else f">= {lo}"
            self.fail(label, v, f"must be {'in ' if hi is not None else ''}{rng}")
        return v

    def choice(self, name: str, options) -> str:
        v = self.get(name)
        if not isinstance(v, str) or v not in options:
            self.fail(name, v, f"must be one of {', '.join(options)}"
                      f"{did_you_mean(v, options) if isinstance(v, str) else ''}")
        return v

    def string(self, name: str) -> str:
        v = self.get(name)
        if not isinstance(v, str) or not v.strip():
            self.fail(name, v, "must be a non-empty string")
        return v

    @overload
    def seq(self, name: str, length: int | None = ..., min_len: int = ...,
            allow_none: Literal[False] = ...) -> list: ...

    @overload
    def seq(self, name: str, length: int | None = ..., min_len: int = ...,
            allow_none: bool = ...) -> list | None: ...

    def seq(self, name: str, length: int | None = None, min_len: int = 1,
            allow_none: bool = False) -> list | None:
        v = self.get(name)
        if v is None and allow_none:
            return None
        if not isinstance(v, (list, tuple)):
            self.fail(name, v, f"must be a list{f' of {length} values' if length else ''}")
        if length is not None and len(v) != length:
            self.fail(name, v, f"must be a list of {length} values "
                      f"({'[pinion, gear]' if length == 2 else ''})".replace(" ()", ""))
        if len(v) < min_len:
            self.fail(name, v, "must not be empty" if min_len == 1
                      else f"needs at least {min_len} values")
        return list(v)

    def pair_numbers(self, name: str, lo=None, hi=None, unit="", open_lo=False,
                     scale: float = 1.0, allow_none: bool = False):
        v = self.seq(name, 2, allow_none=allow_none)
        if v is None:
            return None
        return tuple(self.number(name, lo, hi, unit, open_lo, value=x,
                                 key_suffix=f"[{i}]") * scale for i, x in enumerate(v))

    def numbers(self, name: str, lo=None, hi=None, unit="", open_lo=False,
                scale: float = 1.0, allow_none: bool = False, min_len: int = 1):
        v = self.seq(name, allow_none=allow_none, min_len=min_len)
        if v is None:
            return None
        return tuple(self.number(name, lo, hi, unit, open_lo, value=x,
                                 key_suffix=f"[{i}]") * scale for i, x in enumerate(v))
