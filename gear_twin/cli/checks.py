"""Checks of the command line that size work or judge results, before / after the core.

* **Sizes** — every option that sizes work is bounded before anything is built, by the
  config's bound where there is one: :func:`teeth_pair` (``gear_pair.teeth``: [6, 500]),
  :func:`ga_settings` (``optimizer.population / generations / seed``),
  :func:`workers_option` ([1, :data:`WORKERS_PER_CPU` x CPUs]); :func:`bounded` every other
  number (``--k-mesh``, run-up speeds, ``--refine``) with the bound in the message, and
  :func:`work_points` the product of counts (run-up loads x speeds).
* **Results** — :func:`require_finite`: a result holding NaN or inf is refused naming the
  entry and the inputs (``--torque 5e-324``: a normal force of 0 N) instead of printed.
* **Plots** — :func:`plot_path`: the file every ``--plot`` option writes, checked before
  any work (``X`` -> ``X.png``; an extension matplotlib cannot write is refused, listing
  the ones it can).

Errors are :class:`~gear_twin.errors.GearTwinError` naming the option and the value.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from collections.abc import Mapping

from gear_twin.config import TEETH_RANGE
from gear_twin.errors import GearTwinError

#: local worker processes per CPU at most (``--workers``)
WORKERS_PER_CPU = 4


# =========================================================================== sizes
def teeth_pair(option: str, value) -> tuple[int, int] | None:
    """``--teeth Z1 Z2`` (None: not given) within the config's bounds of
    ``gear_pair.teeth`` (:data:`gear_twin.config.checks.TEETH_RANGE`), checked before any
    array is sized by them."""
    if value is None:
        return None
    lo, hi = TEETH_RANGE
    z = [int(v) for v in value]
    if not all(lo <= v <= hi for v in z):
        raise GearTwinError(f"tooth numbers must be in [{lo}, {hi}] (the bounds of "
                            f"gear_pair.teeth)", key=option, value=z, shown=f"{z[0]} {z[1]}",
                            sep=" ")
    return z[0], z[1]


def max_workers() -> int:
    """Most local worker processes worth starting: 4 per CPU (each is a whole interpreter
    holding the compliance matrices; more only queue for the same cores)."""
    return WORKERS_PER_CPU * (os.cpu_count() or 1)


def workers_option(option: str, value: int | None) -> int | None:
    """``--workers N`` (None: not given) checked against [1, :func:`max_workers`]."""
    if value is None:
        return None
    hi = max_workers()
    if not 1 <= value <= hi:
        raise GearTwinError(f"must be in [1, {hi}] ({WORKERS_PER_CPU} per CPU of this "
                            f"machine)", key=option, value=value, shown=f"{value}", sep=" ")
    return int(value)


def ga_settings(args: argparse.Namespace, cfg) -> tuple[int, int, int]:
    """(population, generations, seed) of ``--pop/--generations/--seed`` (default: the
    config's ``optimizer``) within the config's bounds of ``optimizer.*``, checked before
    the GA sizes anything by them."""
    from gear_twin.config import SEED_RANGE
    from gear_twin.limits import GENERATIONS_RANGE, POPULATION_RANGE
    out = []
    for opt, attr, default, (lo, hi) in (
            ("--pop", "pop", cfg.optimizer.population, POPULATION_RANGE),
            ("--generations", "generations", cfg.optimizer.generations, GENERATIONS_RANGE),
            ("--seed", "seed", cfg.optimizer.seed, SEED_RANGE)):
        v = getattr(args, attr, None)
        if v is not None and not lo <= v <= hi:
            raise GearTwinError(f"must be in [{lo}, {hi}] (the bounds of optimizer."
                                f"{'population' if attr == 'pop' else attr})", key=opt,
                                value=v, shown=f"{v}", sep=" ")
        out.append(int(default if v is None else v))
    return out[0], out[1], out[2]


#: --k-mesh (N/m): a mesh stiffness of real gears is 1e7-1e10 N/m; beyond these bounds the
#: 12-DOF eigenproblem loses modes in floating point (1e300: 1 of 12 printed)
K_MESH_RANGE = (1e5, 1e12)
#: the lowest run-up speed (rpm; the highest is the config's bound of operating speeds,
#: ``config.loader.MAX_SPEED_RPM``): below 1 rpm the mesh frequency underflows the harmonic
#: balance (1e-300 rpm: NaN peaks)
RUNUP_SPEED_MIN_RPM = 1.0
#: run-up work: loads x speeds x modifications evaluated at most (default 7 x 300 x 1)
MAX_RUNUP_POINTS = 1_000_000
#: --refine of the FE mesh: element sizes divided by F; the tetrahedra grow as F^3 (F = 1:
#: 15 609 tetrahedra, 1.5 GB; F = 5: out of memory); the FE build's memory estimate
#: (gear_twin.core.contact.fe.build) refuses what does not fit within the bound
REFINE_RANGE = (0.5, 2.0)


def bounded(option: str, value: float | None, lo: float, hi: float, unit: str = "",
            why: str = "") -> float | None:
    """``value`` (None: not given) within [lo, hi]; GearTwinError naming ``option``, the
    value and the bound (NaN and inf refused)."""
    import numpy as np
    if value is None:
        return None
    v = float(value)
    if not (np.isfinite(v) and lo <= v <= hi):
        unit = f" {unit}" if unit else ""
        why = f" ({why})" if why else ""
        raise GearTwinError(f"must be in [{lo:g}, {hi:g}]{unit}{why}", key=option,
                            value=value, shown=repr(value), sep=" ")
    return v


def work_points(what: str, sizes: Mapping[str, int], limit: int) -> None:
    """GearTwinError when the product of ``sizes`` (option -> count) exceeds ``limit``."""
    import numpy as np
    total = int(np.prod([max(int(n), 1) for n in sizes.values()], dtype=object))
    if total > limit:
        parts = " x ".join(f"{n:,} ({o})" for o, n in sizes.items())
        raise GearTwinError(f"{' x '.join(sizes)}: {parts} = {total:,} {what}, at most "
                            f"{limit:,}; use fewer values")


# =========================================================================== results
def _first_nonfinite(value, path: str):
    """(key path, value) of the first NaN / inf number in a nested result, else None."""
    import numpy as np
    if isinstance(value, bool) or value is None or isinstance(value, (str, bytes)):
        return None
    if isinstance(value, (int, np.integer)):   # always finite (and may exceed int64)
        return None
    if isinstance(value, (float, complex, np.number)):
        return None if np.isfinite(value) else (path, value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fc":
            return None
        bad = np.flatnonzero(~np.isfinite(value))
        if bad.size:
            idx = np.unravel_index(bad[0], value.shape)
            return f"{path}[{', '.join(str(int(i)) for i in idx)}]", value[idx]
        return None
    if isinstance(value, Mapping):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(value))
    elif hasattr(value, "to_dict"):
        items = value.to_dict().items()
    else:
        return None
    for k, v in items:
        sub = f"{path}{k}" if str(k).startswith("[") else (f"{path}.{k}" if path else str(k))
        hit = _first_nonfinite(v, sub)
        if hit is not None:
            return hit
    return None


def require_finite(data, inputs: str) -> None:
    """Refuse to hand out a result holding NaN or inf: GearTwinError naming the first
    such entry and the ``inputs`` that led to it (they are outside what the model
    resolves in floating point, e.g. ``--torque 5e-324``: a normal force of 0 N)."""
    hit = _first_nonfinite(data, "")
    if hit is not None:
        key, value = hit
        raise GearTwinError(f"{inputs}: the result {key} = {value} is not a finite number; "
                            f"these inputs are outside what the model resolves (no result "
                            f"printed)")


# =========================================================================== plots
#: the figure format of a --plot path without an extension (``--plot out`` -> out.png)
DEFAULT_PLOT_FORMAT = "png"


def plot_path(option: str, value: str | None) -> str | None:
    """The file a ``--plot`` option writes, checked before any work is done: ``value``
    with ``.png`` appended if it has no extension; GearTwinError naming ``option`` for an
    empty path, an existing folder or an extension matplotlib cannot write (listing the
    ones it can). Every command with a --plot option calls this and reports its result.
    """
    if value is None:
        return None
    text = str(value)
    if not text.strip():
        raise GearTwinError("needs a file name (e.g. lte.png)", key=option, value=text,
                            shown="''")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        raise GearTwinError(f"is a folder; give a file name such as "
                            f"{str(path / 'plot.png')!r}", key=option, value=text,
                            shown=repr(text))
    ext = path.suffix.lstrip(".").lower()
    if not ext:
        return text + "." + DEFAULT_PLOT_FORMAT
    from matplotlib.backend_bases import FigureCanvasBase
    formats = sorted(FigureCanvasBase.get_supported_filetypes())
    if ext not in formats:
        raise GearTwinError(f"matplotlib cannot write '.{ext}' files (it writes "
                            f"{', '.join(formats)})", key=option, value=text, shown=repr(text))
    return text


def plot_prefix(option: str, value: str | None) -> str | None:
    """A ``--plot PREFIX`` (the command writes ``PREFIX_<name>.png`` files), checked before
    any work: GearTwinError naming ``option`` for an empty prefix, a folder, or a prefix
    whose folder does not exist."""
    if value is None:
        return None
    text = str(value)
    if not text.strip() or text.endswith(("/", os.sep)) or Path(text).is_dir():
        raise GearTwinError("needs a file name prefix such as 'plots/runup' "
                            "(PREFIX_<name>.png are written)", key=option, value=text,
                            shown=repr(text))
    folder = Path(text).parent
    if not folder.is_dir():
        raise GearTwinError(f"folder {str(folder)!r} does not exist", key=option, value=text,
                            shown=repr(text))
    return text
