"""Files written or trusted safely: exclusive temporaries, private folders, capped reads.

The one implementation every cache writer and file reader of gear_twin uses:

* :func:`atomic_write` — the bytes go to a temporary file created *exclusively* in the
  target folder (``tempfile.mkstemp``: ``O_CREAT | O_EXCL`` with a random name, so a link
  planted at a guessable name is never followed), are flushed, and the file is renamed over
  the target (atomic on one filesystem). Any failure (disk full, a directory at the path)
  removes the temporary and raises ``OSError``; a full disk is one line naming the file.
* :func:`private_dir` — a folder owned by this user with mode 0700 (created so, a wider mode
  of one's own folder narrowed); a symlink, another owner or a non-folder is refused. Compiled
  kernels, JIT caches and the sealing key live only in such folders.
* :func:`read_capped` — a file input: refused unless it is a regular file (a FIFO, socket,
  device or folder is named as such, never opened for reading), and at most ``cap`` bytes.
* :func:`load_json` — a JSON file input: :func:`read_capped`, nesting bounded before the
  parser sees it, NaN / Infinity refused.
* :func:`seal` / :func:`unseal` — an HMAC-SHA256 of a payload under a per-user secret kept
  in the private folder: a cache file rewritten by anyone without the secret is refused.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> atomic_write(d / "x.bin", b"abc"); read_capped(d / "x.bin", 10, "--x")
b'abc'
>>> sorted(p.name for p in d.iterdir())    # no temporary left
['x.bin']
"""
from __future__ import annotations

import errno
import hashlib
import hmac
import json
import math
import os
import re
import secrets
import stat
import tempfile
from pathlib import Path

import numpy as np

from gear_twin.errors import GearTwinError

#: environment variable of the cache root (FE cache; kernels go to its private/ folder
#: only when it is not set: a shared cache folder never holds code)
CACHE_VAR = "GEAR_TWIN_CACHE"
_KEY_NAME = "seal.key"


def user_cache_root() -> Path:
    """``$XDG_CACHE_HOME/gear_twin`` or ``~/.cache/gear_twin`` (the user's own)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "gear_twin"


def _kind(mode: int) -> str:
    return ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
            "a folder" if stat.S_ISDIR(mode) else "a symlink" if stat.S_ISLNK(mode)
            else "not a regular file")


def private_dir(path: Path | None = None) -> Path:
    """``path`` (default ``user_cache_root()/private``) as a folder owned by this user with
    mode 0700; GearTwinError when it is a symlink, someone else's, or cannot be made."""
    path = Path(path) if path is not None else user_cache_root() / "private"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
        st = os.lstat(path)
    except OSError as exc:
        raise GearTwinError(f"private folder {path}: cannot be made "
                            f"({exc.strerror or type(exc).__name__})") from None
    if not stat.S_ISDIR(st.st_mode):
        raise GearTwinError(f"private folder {path}: is {_kind(st.st_mode)}, refused")
    if st.st_uid != os.getuid():
        raise GearTwinError(f"private folder {path}: owned by uid {st.st_uid}, not this "
                            f"user (uid {os.getuid()}), refused")
    if stat.S_IMODE(st.st_mode) & 0o077:
        try:
            os.chmod(path, 0o700)
        except OSError as exc:
            raise GearTwinError(f"private folder {path}: mode "
                                f"{stat.S_IMODE(st.st_mode):o} cannot be narrowed to 700 "
                                f"({exc.strerror})") from None
    return path


def is_private(path: Path) -> bool:
    """True when ``path`` is a real folder of this user that nobody else can write or read."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
            and not stat.S_IMODE(st.st_mode) & 0o077)


def disk_full_message(path, exc: OSError) -> str:
    """The one line of a failed write (``ENOSPC`` named as a full disk)."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"{path}: disk full (no space left on the device), write stopped"
    return f"{path}: cannot write ({exc.strerror or type(exc).__name__})"


def atomic_write(path: Path, data: bytes | None = None, writer=None,
                 mode: str = "wb", perm: int = 0o644) -> None:
    """Write ``data`` (or call ``writer(file)``; ``mode`` "w" for a text file, UTF-8) to a
    fresh exclusive temporary in ``path``'s folder and rename it over ``path`` with the
    permissions ``perm`` (an output others may read: 0644; a cache: 0600); on any failure
    the temporary is removed and the exception raised."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, perm)
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8") as fh:
            if writer is not None:
                writer(fh)
            else:
                fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_capped(path, cap: int, what: str) -> bytes:
    """The bytes of the regular file ``path`` (at most ``cap``); GearTwinError naming
    ``what`` (the option or key) otherwise. Opened with O_NONBLOCK so a FIFO never blocks."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise GearTwinError(f"cannot be read ({exc.strerror or type(exc).__name__})",
                            key=what, value=str(path), shown=repr(str(path))) from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise GearTwinError(f"is {_kind(st.st_mode)}, not a regular file", key=what,
                                value=str(path), shown=repr(str(path)))
        if st.st_size > cap:
            raise GearTwinError(f"{st.st_size:,} bytes, more than the {cap:,} bytes allowed",
                                key=what, value=str(path), shown=repr(str(path)))
        data = fh.read(cap + 1)
    if len(data) > cap:
        raise GearTwinError(f"more than the {cap:,} bytes allowed", key=what,
                            value=str(path), shown=repr(str(path)))
    return data


def _secret() -> bytes:
    """The per-user sealing key (32 random bytes, created exclusively, mode 0600)."""
    key = private_dir() / _KEY_NAME
    try:
        fd = os.open(key, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    except FileExistsError:
        pass
    except OSError as exc:
        raise GearTwinError(f"sealing key {key}: cannot be made ({exc.strerror})") from None
    else:
        with os.fdopen(fd, "wb") as fh:
            fh.write(secrets.token_bytes(32))
    try:
        fd = os.open(key, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as exc:
        raise GearTwinError(f"sealing key {key}: cannot be read ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        value = fh.read(64)
    if (not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() or len(value) != 32
            or stat.S_IMODE(st.st_mode) & 0o077):
        raise GearTwinError(f"sealing key {key}: not a 32-byte file of this user with mode "
                            f"600, refused (delete it to make a new one)")
    return value


def seal(*parts: bytes) -> str:
    """HMAC-SHA256 (hex) of ``parts`` under the per-user key."""
    mac = hmac.new(_secret(), digestmod=hashlib.sha256)
    for p in parts:
        mac.update(len(p).to_bytes(8, "little"))
        mac.update(p)
    return mac.hexdigest()


def unseal(tag: str, *parts: bytes) -> bool:
    """True when ``tag`` is :func:`seal` of ``parts`` (constant-time comparison)."""
    return hmac.compare_digest(str(tag), seal(*parts))


#: deepest JSON nesting read (a gear_twin result is < 10 deep)
MAX_JSON_DEPTH = 64
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def _refuse_constant(what: str, path):
    def refuse(name):
        raise GearTwinError(f"{what} = {str(path)!r}: holds {name}, not a finite number")
    return refuse


def load_json(path, cap: int, what: str, max_depth: int = MAX_JSON_DEPTH):
    """The JSON document of the regular file ``path`` (:func:`read_capped`), its nesting at
    most ``max_depth`` (checked before parsing), NaN / Infinity / overflowing numbers
    refused; GearTwinError naming ``what`` otherwise."""
    raw = read_capped(path, cap, what)
    bare = np.frombuffer(_JSON_STRING.sub(b'""', raw), dtype=np.uint8)
    step = (np.isin(bare, (91, 123)).astype(np.int64) - np.isin(bare, (93, 125)))
    depth = int(np.cumsum(step).max()) if step.size else 0
    if depth > max_depth:
        raise GearTwinError(f"{what} = {str(path)!r}: JSON nested {depth} deep, at most "
                            f"{max_depth}")

    def finite(s):
        v = float(s)
        if not math.isfinite(v):
            raise GearTwinError(f"{what} = {str(path)!r}: number {s[:20]} is not finite")
        return v
    try:
        return json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant(what, path),
                          parse_float=finite)
    except (ValueError, RecursionError) as exc:
        first = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
        raise GearTwinError(f"{what} = {str(path)!r}: not JSON ({first})") from None
