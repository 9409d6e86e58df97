"""Vehicle speed traces: the shipped WLTC class 3b table and any CSV.

A trace is the vehicle speed v_i (m/s) at strictly increasing times t_i (s). Each sample
stands for the time share (trapezoidal rule, the same rule as the distance)

    Δt_0 = (t_1 − t_0)/2,  Δt_i = (t_{i+1} − t_{i−1})/2,  Δt_{n−1} = (t_{n−1} − t_{n−2})/2

so Σ Δt_i = t_{n−1} − t_0, and the distance is s = Σ Δt_i v_i (= the trapezoid
∫ v dt). The acceleration is the second-order finite difference ``a = dv/dt``
(``numpy.gradient`` on the non-uniform grid; for 1 Hz data the central difference
(v_{i+1} − v_{i−1})/2 of GTR 15).

CSV: a header row naming the columns, ``#`` comment lines anywhere; a time column
``time_s`` (or ``t_s``) and a speed column ``speed_km_h`` / ``speed_kmh`` / ``speed_m_s``
(the unit is in the name: km/h or m/s). Refused, with
the cause and the first bad data row (1-based, as counted after the header) and its file
line: a non-number, NaN, a negative speed, a time that does not increase.

>>> tr = builtin_trace("wltp_class3b")
>>> tr.samples, round(tr.duration_s), round(tr.distance_m / KM, 3)
(1801, 1800, 23.266)
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gear_twin.errors import DataError, GearTwinError
from gear_twin.runtime.securefile import read_capped
from gear_twin.units import KM, KMH

#: the traces shipped in ``gear_twin/core/duty/data`` (name -> file)
BUILTIN_TRACES = {"wltp_class3b": "wltp_class3b.csv"}
#: time column names accepted
TIME_COLUMNS = ("time_s", "t_s")
#: speed column names accepted -> factor to m/s
SPEED_COLUMNS = {"speed_km_h": KMH, "speed_kmh": KMH, "speed_m_s": 1.0}
#: rows read at most from a CSV (a 10 h trace at 10 Hz)
MAX_ROWS = 360_000
#: largest CSV file read (MAX_ROWS rows of ~90 characters)
MAX_BYTES = 32 << 20


@dataclass(frozen=True)
class SpeedTrace:
    """Vehicle speed ``speed_m_s`` (m/s) at the strictly increasing ``time_s`` (s)."""

    name: str
    time_s: np.ndarray
    speed_m_s: np.ndarray
    source: str = ""
    phases: tuple = field(default=(), repr=False)    # per-sample phase names, if given

    @property
    def samples(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def dt_s(self) -> np.ndarray:
        """Time share of each sample (trapezoidal, sums to the duration), s."""
        t = self.time_s
        if t.size == 1:
            return np.zeros(1)
        d = np.diff(t)
        out = np.empty_like(t)
        out[0], out[-1] = d[0] / 2, d[-1] / 2
        out[1:-1] = (d[:-1] + d[1:]) / 2
        return out

    @property
    def accel_m_s2(self) -> np.ndarray:
        if self.samples < 2:
            return np.zeros(self.samples)
        order = 2 if self.samples > 2 else 1
        return np.gradient(self.speed_m_s, self.time_s, edge_order=order)

    @property
    def distance_m(self) -> float:
        return float(np.sum(self.dt_s * self.speed_m_s))

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "samples": self.samples,
                "duration_s": self.duration_s, "distance_km": self.distance_m / KM,
                "max_speed_km_h": float(self.speed_m_s.max() / KMH),
                "mean_speed_km_h": self.distance_m / self.duration_s / KMH
                if self.duration_s > 0 else 0.0}


def check_trace(time_s, speed_m_s, where=None, what: str = "speed trace") -> None:
    """Raise DataError naming the cause and the first bad row (``where(i)`` describes
    row i; default ``row i+1``): NaN / infinite, negative speed, non-increasing time."""
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(speed_m_s, dtype=float)
    where = where or (lambda i: f"row {i + 1}")
    if t.size < 2:
        raise DataError(f"{what}: {t.size} samples, needs at least 2")
    checks = (
        (~np.isfinite(t), "time is not a finite number"),
        (~np.isfinite(v), "speed is not a finite number (NaN or infinite)"),
        (v < 0, "negative speed"),
    )
    firsts = [(int(np.flatnonzero(m)[0]), why) for m, why in checks if m.any()]
    back = np.flatnonzero(np.diff(t) <= 0) if np.isfinite(t).all() else np.array([], int)
    if back.size:
        firsts.append((int(back[0]) + 1, "time does not increase (non-monotonic time)"))
    if firsts:
        i, why = min(firsts)
        raise DataError(f"{what} {where(i)}: {why} (time {_fmt(t[i])} s, speed "
                        f"{_fmt(v[i])} m/s)")


def _fmt(x: float) -> str:
    return f"{x:g}" if math.isfinite(x) else str(x)


def trace_from_arrays(time_s, speed_m_s, name: str = "trace", source: str = "") -> SpeedTrace:
    """A checked :class:`SpeedTrace` from arrays (s, m/s)."""
    check_trace(time_s, speed_m_s)
    t = np.array(time_s, dtype=float)
    v = np.array(speed_m_s, dtype=float)
    t.setflags(write=False)
    v.setflags(write=False)
    return SpeedTrace(name, t, v, source)


def parse_trace_csv(text: str, name: str = "trace", source: str = "<text>") -> SpeedTrace:
    """A :class:`SpeedTrace` from CSV text (see the module docstring for the columns)."""
    lines = [(n + 1, ln) for n, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"speed trace {source}: no header row (time_s, speed_km_h)")
    reader = csv.reader(io.StringIO("\n".join(ln for _, ln in lines)))
    rows = list(reader)
    header = [h.strip().lower() for h in rows[0]]
    tcol = next((header.index(c) for c in TIME_COLUMNS if c in header), None)
    scol = next((c for c in SPEED_COLUMNS if c in header), None)
    both = [c for c in SPEED_COLUMNS if c in header]
    if len({SPEED_COLUMNS[c] for c in both}) > 1:
        raise DataError(f"speed trace {source}: columns {' and '.join(both)} give the speed "
                        f"in two units: ambiguous, keep one")
    if tcol is None or scol is None:
        raise DataError(f"speed trace {source}: header {','.join(header)!r} needs a time "
                        f"column ({' or '.join(TIME_COLUMNS)}) and a speed column "
                        f"({', '.join(SPEED_COLUMNS)})")
    vcol, factor = header.index(scol), SPEED_COLUMNS[scol]
    pcol = header.index("phase") if "phase" in header else None
    data = rows[1:]
    if len(data) > MAX_ROWS:
        raise DataError(f"speed trace {source}: {len(data)} rows, at most {MAX_ROWS}")
    t = np.empty(len(data))
    v = np.empty(len(data))
    phases = []
    for i, r in enumerate(data):
        line = lines[i + 1][0]
        try:
            t[i] = float(r[tcol])
            v[i] = float(r[vcol]) * factor
        except (ValueError, IndexError):
            raise DataError(f"speed trace {source} row {i + 1} (line {line}): not a number "
                            f"in {header[tcol]} / {scol}: {','.join(r)!r}") from None
        if pcol is not None and pcol < len(r):
            phases.append(r[pcol].strip())
    check_trace(t, v, lambda i: f"row {i + 1} (line {lines[i + 1][0]})",
                f"speed trace {source}")
    t.setflags(write=False)
    v.setflags(write=False)
    return SpeedTrace(name, t, v, source, tuple(phases) if len(phases) == t.size else ())


def read_trace_csv(path) -> SpeedTrace:
    """A :class:`SpeedTrace` from a CSV file (errors name the file and the row)."""
    p = Path(path)
    raw = read_capped(p, MAX_BYTES, "trace")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"speed trace {str(p)!r}: is not UTF-8 text (byte "
                        f"0x{raw[exc.start]:02x} at offset {exc.start})") from None
    return parse_trace_csv(text, p.stem, str(p))


def builtin_trace(name: str) -> SpeedTrace:
    """A trace shipped with the package (:data:`BUILTIN_TRACES`)."""
    if name not in BUILTIN_TRACES:
        raise GearTwinError(f"not a shipped trace ({', '.join(BUILTIN_TRACES)}) and not a CSV "
                            "file", key="trace", value=name)
    path = Path(__file__).with_name("data") / BUILTIN_TRACES[name]
    tr = read_trace_csv(path)
    return SpeedTrace(name, tr.time_s, tr.speed_m_s, f"{name} (shipped: {path.name})",
                      tr.phases)


def load_trace(spec: str, base_dir=None) -> SpeedTrace:
    """A shipped trace by name, else a CSV path (relative to ``base_dir`` if given)."""
    if spec in BUILTIN_TRACES:
        return builtin_trace(spec)
    p = Path(spec)
    if not p.is_absolute() and base_dir is not None and not p.exists():
        p = Path(base_dir) / p
    if not p.exists():
        raise GearTwinError(f"not a shipped trace ({', '.join(BUILTIN_TRACES)}) and no such "
                            "CSV file", key="trace", value=spec)
    return read_trace_csv(p)
