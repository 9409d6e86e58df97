"""Where numba keeps compiled code: only in this user's private folder, verified before use.

numba's ``cache=True`` stores machine code and a pickled index (``.nbi``) that it *unpickles*
when it loads a function: a cache folder someone else can write is code execution. So
before the first ``numba.njit(cache=True)`` of gear_twin, :func:`numba_module`

* points numba's cache (``numba.config.CACHE_DIR``) at ``$NUMBA_CACHE_DIR`` only when that
  is a folder of this user with mode 0700, else at ``<user cache>/private/numba``
  (:func:`gear_twin.runtime.securefile.private_dir`, created 0700);
* verifies every file there against the folder's ``MANIFEST`` (an HMAC-SHA256 per file
  under this user's secret, :func:`~gear_twin.runtime.securefile.seal`): a file that is not
  listed or does not match — planted, rewritten, truncated to zero bytes — is deleted, so
  numba compiles it afresh instead of loading it;
* returns None with one note on stderr when no private folder can be made (read-only home
  and install): the callers then run their numpy path.

:func:`seal_after` wraps a compiled function so that after its first call (when numba has
compiled or loaded it) the folder's files are sealed into the MANIFEST.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from gear_twin.errors import GearTwinError
from gear_twin.runtime.securefile import (atomic_write, is_private, private_dir, seal,
                                          unseal)

MANIFEST = "MANIFEST"
_STATE: dict = {}


def cache_folder() -> Path:
    """The folder numba caches in (module doc); GearTwinError when none can be made."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env and is_private(Path(env)):
        return Path(env)
    return private_dir(private_dir() / "numba")


def _files(folder: Path) -> list[Path]:
    out = []
    for root, dirs, names in os.walk(folder, followlinks=False):
        for name in names:
            p = Path(root) / name
            if p.parent != folder or name != MANIFEST:
                out.append(p)
    return sorted(out)


def _tag(p: Path, folder: Path) -> str | None:
    try:
        if p.is_symlink() or not p.is_file():
            return None
        return seal(str(p.relative_to(folder)).encode(), p.read_bytes())
    except OSError:
        return None


def _manifest(folder: Path) -> dict:
    try:
        lines = (folder / MANIFEST).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return {}
    return dict(line.rsplit(" ", 1) for line in lines if " " in line)


def verify(folder: Path) -> int:
    """Delete every file of ``folder`` the MANIFEST does not vouch for; the count deleted."""
    listed, removed = _manifest(folder), 0
    for p in _files(folder):
        rel = str(p.relative_to(folder))
        tag = listed.get(rel)
        ok = False
        if tag is not None and not p.is_symlink() and p.is_file() and p.stat().st_size:
            try:
                ok = unseal(tag, rel.encode(), p.read_bytes())
            except OSError:
                ok = False
        if not ok:
            try:
                p.unlink()
                removed += 1
            except OSError:
                pass
    return removed


def seal_folder(folder: Path) -> None:
    """Write the MANIFEST of ``folder``'s current files (atomically)."""
    lines = []
    for p in _files(folder):
        tag = _tag(p, folder)
        if tag is not None:
            lines.append(f"{p.relative_to(folder)} {tag}")
    atomic_write(folder / MANIFEST, ("\n".join(lines) + "\n").encode(), perm=0o600)


def numba_module():
    """numba with its cache in a verified private folder, or None (one note) when no
    private folder can be had."""
    if "numba" in _STATE:
        return _STATE["numba"]
    try:
        folder = cache_folder()
        verify(folder)
    except GearTwinError as exc:
        print(f"gear-twin: note: compiled kernels off, numpy path used ({exc})",
              file=sys.stderr)
        _STATE["numba"] = None
        return None
    try:
        import numba
    except ImportError:
        _STATE["numba"] = None
        return None
    numba.config.CACHE_DIR = str(folder)
    _STATE["numba"], _STATE["folder"] = numba, folder
    return numba


def seal_after(fn):
    """``fn`` that seals the cache folder after its first call."""
    done = []

    def call(*args):
        out = fn(*args)
        if not done:
            done.append(True)
            try:
                seal_folder(_STATE["folder"])
            except (OSError, GearTwinError, KeyError):
                pass
        return out
    call.py_func = getattr(fn, "py_func", fn)
    return call
