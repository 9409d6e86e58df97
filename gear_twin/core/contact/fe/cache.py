"""On-disk cache of the FE flank influence matrices, keyed by a hash and sealed.

One ``.npz`` file per gear and refinement. Its *name* hashes what identifies the gear (pair,
rack, material, which gear): ``fe-gear<k>-<sha256[:16]>.npz`` in the cache folder (a
``--refine F`` build other than 1 adds ``-r<F>``, so it never evicts the normal entry). Its
*content* carries the full key — the same plus the FE model version and every mesh / grid
setting — the arrays (G, G_next, the grid's rolls and faces, the diagnostics ``info``) and a
``seal``: an HMAC-SHA256 of the key and every array's bytes under this user's secret
(:mod:`gear_twin.runtime.securefile`). Reading gives one of

* ``ok``: the seal verifies, the stored key is the expected one and every array has the
  shape of the grid it was built for: the arrays are returned;
* ``missing``: no file;
* ``stale``: a readable file built for other settings or another model version — it is
  rebuilt (never used);
* ``corrupt``: not a regular file, larger than :data:`MAX_BYTES`, a file numpy cannot read,
  one that lacks an array, whose seal does not verify (rewritten by someone else, or by an
  older gear_twin) or whose arrays have the wrong shape / non-finite values — it is rebuilt.

The caller reports a stale or corrupt file in one line naming the file and the cause. The
folder is ``$GEAR_TWIN_CACHE`` if set, else ``$XDG_CACHE_HOME/gear_twin``, else
``~/.cache/gear_twin``; a file at that path is refused in one line. Files are written to an
exclusive temporary in the folder and renamed (:func:`.securefile.atomic_write`): a planted
link is never followed and a failed write leaves nothing behind.
"""
from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path

import numpy as np

from gear_twin.errors import GearTwinError
from gear_twin.runtime.securefile import (CACHE_VAR, atomic_write, read_capped, seal,
                                          unseal, user_cache_root)

#: arrays a cache file must hold
ARRAYS = ("key", "G", "G_next", "roll", "face", "info", "seal")
#: largest cache file read (a 4000-point grid's two float64 matrices: 256 MB)
MAX_BYTES = 256 << 20


def cache_dir(override: str | os.PathLike | None = None) -> Path:
    """The FE cache folder (``override``, $GEAR_TWIN_CACHE, $XDG_CACHE_HOME/gear_twin or
    ~/.cache/gear_twin); GearTwinError when that path exists and is not a folder."""
    env = os.environ.get(CACHE_VAR)
    source, path = (("--cache", Path(override)) if override is not None else
                    (CACHE_VAR, Path(env)) if env else ("cache folder", user_cache_root()))
    if path.exists() and not path.is_dir():
        raise GearTwinError(f"{source} = {str(path)!r}: is a file, not a folder")
    return path


def digest(text: str, n: int = 16) -> str:
    """The first ``n`` hex digits of sha256(text)."""
    return hashlib.sha256(text.encode()).hexdigest()[:n]


def cache_path(folder: Path, gear: int, identity: str, refine: float = 1.0) -> Path:
    """The file of gear ``gear`` whose identity text is ``identity`` (refinement
    ``refine``: its own file unless 1)."""
    tag = "" if float(refine) == 1.0 else f"-r{float(refine):g}"
    return folder / f"fe-gear{gear}-{digest(identity)}{tag}.npz"


def _parts(arrays: dict) -> list[bytes]:
    return [str(arrays["key"]).encode(),
            *(np.ascontiguousarray(arrays[n], dtype=float).tobytes()
              + str(np.shape(arrays[n])).encode()
              for n in ("G", "G_next", "roll", "face", "info"))]


def _shape_cause(data: dict, n_roll: int | None, n_face: int | None,
                 n_info: int | None) -> str:
    roll, face, info, G = data["roll"], data["face"], data["info"], data["G"]
    if roll.ndim != 1 or face.ndim != 1 or (n_roll is not None and roll.size != n_roll) \
            or (n_face is not None and face.size != n_face):
        return f"grid of shape {roll.shape} x {face.shape}, expected ({n_roll},) x ({n_face},)"
    if info.ndim != 1 or (n_info is not None and info.size != n_info):
        return f"info array of shape {info.shape}, expected ({n_info},)"
    n = roll.size * face.size
    if G.shape != (n, n) or data["G_next"].shape != (n, n):
        return f"influence matrix of shape {G.shape} for a {n}-point grid"
    if not all(np.all(np.isfinite(data[k])) for k in ("G", "G_next", "roll", "face", "info")):
        return "non-finite values"
    return ""


def read(path: Path, key: str, n_roll: int | None = None, n_face: int | None = None,
         n_info: int | None = None) -> tuple[str, dict | None, str]:
    """(status, arrays, cause): status ok / missing / stale / corrupt (module doc);
    ``n_roll, n_face, n_info`` the sizes the caller's grid and diagnostics have."""
    if not os.path.lexists(path):
        return "missing", None, ""
    try:
        raw = read_capped(path, MAX_BYTES, "FE cache file")
    except GearTwinError as exc:
        return "corrupt", None, exc.reason
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as d:
            stored = str(d["key"])
            if stored != key:      # another model version or settings: not read further
                return "stale", None, f"built with key {digest(stored, 12)}, this model " \
                                      f"and settings have {digest(key, 12)}"
            data = {name: d[name] for name in ARRAYS}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return "corrupt", None, f"{type(exc).__name__}: {str(exc).splitlines()[0][:80]}" \
            if str(exc) else type(exc).__name__
    cause = _shape_cause(data, n_roll, n_face, n_info)
    if cause:
        return "corrupt", None, cause
    if not _sealed_ok(data):
        return "corrupt", None, "content seal does not verify (file rewritten or not " \
                                "written by this user)"
    return "ok", data, ""


def _sealed_ok(data: dict) -> bool:
    try:
        return unseal(str(data["seal"]), *_parts(data))
    except (TypeError, ValueError):
        return False


def write(path: Path, key: str, G: np.ndarray, G_next: np.ndarray, roll: np.ndarray,
          face: np.ndarray, info: np.ndarray) -> None:
    """Store the arrays sealed, atomically (exclusive temporary + rename); OSError on
    failure, with no temporary left."""
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"key": np.array(key), "G": G, "G_next": G_next, "roll": roll, "face": face,
              "info": info}
    arrays["seal"] = np.array(seal(*_parts(arrays)))
    atomic_write(path, writer=lambda fh: np.savez(fh, **arrays), perm=0o600)
