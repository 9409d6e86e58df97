"""Reading a YAML config file safely: bounded size, no duplicate keys, no alias bombs.

:func:`read_config_yaml` is the one reader of config files (:mod:`gear_twin.config.loader`).
Before any value is built it checks, with one-line :class:`~gear_twin.errors.ConfigError`
messages naming the file (and the line where there is one):

* the path: empty, longer than :data:`PATH_MAX_CHARS`, missing, a directory, or not a
  regular file (a FIFO would block);
* the size: at most :data:`MAX_CONFIG_BYTES` bytes are read (the embedded default is
  about 6 kB), so a 2 GB file is refused after reading ``MAX_CONFIG_BYTES + 1`` bytes;
* duplicate keys in one mapping (``gear_pair:`` twice, or ``teeth:`` twice in a section):
  refused with both line numbers instead of "the last one wins" (merge keys ``<<`` may
  still be overridden, which is what they are for);
* the expanded size: YAML aliases let 500 bytes describe 10^9 values (an "alias bomb").
  The composed node graph is walked once with memoisation, counting every value as often
  as aliases repeat it, N_expanded = 1 + Σ N_expanded(child); more than
  :data:`MAX_EXPANDED_NODES` values, or an alias that contains itself, is refused before
  the Python objects exist;
* a single scalar (a string value or key) longer than :data:`MAX_SCALAR_CHARS`.

Only the safe YAML tags are built (``yaml.SafeLoader``): ``!!python/...`` is refused.

The pure-Python parse is the expensive part (~30 ms for the embedded default, which every
:func:`~gear_twin.config.loader.load_config` reads): the last :data:`PARSED_CACHE_SIZE`
successful parses are kept keyed by the SHA-256 of the file's bytes, and a later read
of the same bytes (from any path) returns a deep copy. Every check on the path and the
size still runs on each read; a changed file has other bytes and is parsed afresh;
refusals are never kept.

>>> import tempfile, os
>>> with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
...     _ = f.write("a: 1\\nb: 2\\na: 3\\n")
>>> try:
...     read_config_yaml(f.name)
... except ConfigError as exc:
...     print(str(exc).split(": ", 1)[1])
duplicate key 'a' at line 3 (first at line 1)
>>> os.unlink(f.name)
"""
from __future__ import annotations

import copy
import hashlib
import os
import stat
from collections import OrderedDict
from pathlib import Path
from typing import Any
from collections.abc import Mapping

import yaml

from gear_twin.errors import ConfigError, short_repr

#: largest config file read (bytes); the embedded default is about 6 kB
MAX_CONFIG_BYTES = 1 << 20
#: largest number of values a config may expand to through aliases (the default has ~300)
MAX_EXPANDED_NODES = 100_000
#: longest single string (a key, a label, a scheme name) in a config, characters
MAX_SCALAR_CHARS = 10_000
#: the longest config path (Linux PATH_MAX) and the longest shown in a message
PATH_MAX_CHARS = 4096
PATH_SHOWN_CHARS = 4200

_MERGE_TAG = "tag:yaml.org,2002:merge"
#: successful parses kept (keyed by the SHA-256 of the bytes; module docstring)
PARSED_CACHE_SIZE = 8
_PARSED: OrderedDict = OrderedDict()


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys of one mapping (with both line numbers)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _value in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:   # an unhashable key: SafeConstructor says so below
                    continue
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise _Refused(f"duplicate key {short_repr(key)} at line {line} "
                                   f"(first at line {first})")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        try:
            return super().construct_yaml_int(node)
        except ValueError:   # beyond Python's int digit limit (4300)
            raise _Refused(f"the integer at line {node.start_mark.line + 1} has too many "
                           f"digits ({len(node.value)} characters)") from None


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)


class _Refused(Exception):
    """Internal: a reason to refuse the file (becomes a ConfigError naming it)."""


def expanded_size(node: yaml.Node, limit: int = MAX_EXPANDED_NODES) -> int:
    """Number of values ``node`` expands to, aliases counted as often as they are used.

    Memoised on node identity (each distinct node walked once: linear in the file), so
    the count itself cannot explode. Raises ``_Refused`` above ``limit``, for a scalar
    longer than :data:`MAX_SCALAR_CHARS` and for a node that contains itself.
    """
    memo: dict[int, int] = {}
    active: set[int] = set()

    def walk(n: yaml.Node) -> int:
        key = id(n)
        if key in memo:
            return memo[key]
        if key in active:
            raise _Refused(f"the alias at line {n.start_mark.line + 1} contains itself "
                           f"(a recursive anchor)")
        if isinstance(n, yaml.ScalarNode):
            if len(n.value) > MAX_SCALAR_CHARS:
                raise _Refused(f"the value at line {n.start_mark.line + 1} has "
                               f"{len(n.value)} characters (at most {MAX_SCALAR_CHARS})")
            memo[key] = 1
            return 1
        active.add(key)
        children = n.value if isinstance(n, yaml.SequenceNode) else \
            [c for kv in n.value for c in kv]
        total = 1
        for c in children:
            total += walk(c)
            if total > limit:
                raise _Refused(f"it expands to more than {limit} values through its "
                               f"aliases (from line {n.start_mark.line + 1}; a gear_twin "
                               f"config has a few hundred)")
        active.discard(key)
        memo[key] = total
        return total

    return walk(node)


def _read_bytes(path: Path, shown: str) -> bytes:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"config file {shown} does not exist") from None
    except OSError as exc:
        raise ConfigError(f"config file {shown} cannot be read: "
                          f"{exc.strerror or type(exc).__name__}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"config file {shown} is a directory")
    if not stat.S_ISREG(st.st_mode):
        # a FIFO, socket or device would block or never end: refuse anything but a file
        raise ConfigError(f"config file {shown} is not a regular file "
                          f"(a FIFO, socket or device)")
    if st.st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {shown} has {st.st_size} bytes: a gear_twin config "
                          f"is at most {MAX_CONFIG_BYTES} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_CONFIG_BYTES + 1)   # it may have grown since the stat
    except OSError as exc:
        raise ConfigError(f"config file {shown} cannot be read: "
                          f"{exc.strerror or type(exc).__name__}") from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {shown} has more than {MAX_CONFIG_BYTES} bytes: "
                          f"a gear_twin config is at most {MAX_CONFIG_BYTES} bytes")
    return data


def read_config_yaml(path: str | Path) -> Mapping[str, Any]:
    """The top-level mapping of the YAML config file ``path`` ({} for an empty file).

    Raises :class:`~gear_twin.errors.ConfigError` (one line naming the file) for every
    refusal listed in the module docstring, for text that is not UTF-8 and for invalid
    YAML (with the line).
    """
    if str(path).strip() == "":
        raise ConfigError("config file '': the path is empty (give a YAML file, or leave "
                          "--config out for the embedded default)")
    if len(str(path)) > PATH_MAX_CHARS:   # a 50 MB string handed over as the path
        raise ConfigError(f"config file path {short_repr(str(path))} has "
                          f"{len(str(path))} characters (a path has at most "
                          f"{PATH_MAX_CHARS})")
    shown = short_repr(str(path), PATH_SHOWN_CHARS)
    data = _read_bytes(Path(path), shown)
    key = hashlib.sha256(data).digest()
    if key in _PARSED:
        _PARSED.move_to_end(key)
        return copy.deepcopy(_PARSED[key])
    doc = _parse(data, shown)
    _PARSED[key] = copy.deepcopy(doc)
    while len(_PARSED) > PARSED_CACHE_SIZE:
        _PARSED.popitem(last=False)
    return doc


def _parse(data: bytes, shown: str) -> Mapping[str, Any]:
    """The top-level mapping of a config file's bytes (the refusals of the module doc)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {shown} is not UTF-8 text (byte "
                          f"0x{exc.object[exc.start]:02x} at offset {exc.start})") from None
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is not None:
            expanded_size(node)
        doc = loader.construct_document(node) if node is not None else None
    except _Refused as exc:
        raise ConfigError(f"config file {shown}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"config file {shown} is not valid YAML{where}") from None
    except RecursionError:
        raise ConfigError(f"config file {shown} is nested too deeply to be a "
                          f"gear_twin config") from None
    finally:
        if loader is not None:
            loader.dispose()
    if doc is None:
        doc = {}
    if not isinstance(doc, Mapping):
        raise ConfigError(f"config file {shown}: top level must be a mapping of "
                          f"sections, got {type(doc).__name__}")
    return doc
