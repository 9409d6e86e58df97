"""Flank charts and topographies as CSV: the exchange format of ``gear-twin sheet``.

One layout for a topography grid, profile traces and lead traces, so that what we write
for a CAM or measuring program can be read back (``gear-twin sheet --measured``)::

    # gear_twin flank relief v1
    # relief_um: transverse relief along the base tangent, + = material removed
    trace,flank,roll_length_mm,roll_angle_deg,diameter_mm,face_mm,relief_um
    topography,drive,6.767470,16.0676,50.125108,-16.500000,12.3456
    ...

* ``trace``: ``topography`` (a full roll × face grid), ``profile`` (one face position),
  ``lead`` (one roll length);
* ``flank``: ``drive`` or ``coast`` (optional; default drive);
* ``roll_length_mm``: roll length ξ_L from the base-circle tangent point (mm);
  ``roll_angle_deg`` and ``diameter_mm`` are written for people and ignored on reading;
* ``face_mm``: face position from mid-face (mm); ``relief_um``: µm, + = material removed
  (a measuring machine's deviation is −relief).

Reading refuses anything but a regular file, more than :data:`MAX_BYTES`, unknown
columns, a quantity in another unit (``relief_mm``), NaN / inf, and reliefs beyond
:data:`MAX_RELIEF_UM`; each with one line naming the column and the line.
"""
from __future__ import annotations

import csv
import io
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_twin.core.flank.topography import Topography, from_charts
from gear_twin.errors import DataError
from gear_twin.units import MM, UM, to_deg, to_mm, to_um

HEADER = ("trace", "flank", "roll_length_mm", "roll_angle_deg", "diameter_mm", "face_mm",
          "relief_um")
REQUIRED = ("trace", "roll_length_mm", "face_mm", "relief_um")
IGNORED = ("roll_angle_deg", "diameter_mm")
TRACES = ("topography", "profile", "lead")
#: largest file read (bytes): a 1000 × 1000 topography is ~60 MB; measured charts are small
MAX_BYTES = 64 << 20
#: largest |relief| accepted (µm): more is a unit error (mm written as µm, say)
MAX_RELIEF_UM = 2000.0


def write_rows(path: Path, rows: list[tuple], comments: list[str]) -> None:
    """Write ``rows`` (tuples in :data:`HEADER` order, lengths in m, relief in m) with
    ``comments`` as ``#`` lines; the file is replaced atomically."""
    path = Path(path)
    buf = io.StringIO()
    buf.write("# gear_twin flank relief v1\n")
    buf.write("# relief_um: transverse relief along the base tangent, + = material removed\n")
    for c in comments:
        buf.write(f"# {c}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(HEADER)
    for trace, flank, roll, roll_angle, diameter, face, relief in rows:
        w.writerow((trace, flank, f"{to_mm(roll):.6f}", f"{to_deg(roll_angle):.6f}",
                    f"{to_mm(diameter):.6f}", f"{to_mm(face):.6f}", f"{to_um(relief):.6f}"))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(buf.getvalue())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class ReliefTable:
    """Rows read from a relief CSV: per row ``trace``, ``flank``, ``roll`` (m), ``face``
    (m), ``relief`` (m, transverse)."""

    trace: np.ndarray
    flank: np.ndarray
    roll: np.ndarray
    face: np.ndarray
    relief: np.ndarray
    path: str

    def select(self, trace: str, flank: str) -> ReliefTable:
        m = (self.trace == trace) & (self.flank == flank)
        return ReliefTable(self.trace[m], self.flank[m], self.roll[m], self.face[m],
                           self.relief[m], self.path)

    @property
    def n(self) -> int:
        return int(self.trace.size)


def _read_capped(path: Path) -> str:
    shown = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise DataError(f"--measured = {shown}: no such file") from None
    except OSError as exc:
        raise DataError(f"--measured = {shown}: cannot be read ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise DataError(f"--measured = {shown}: not a regular file (a directory, FIFO "
                            f"or device)")
        data = fh.read(MAX_BYTES + 1)
    if len(data) > MAX_BYTES:
        raise DataError(f"--measured = {shown}: more than {MAX_BYTES} bytes")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DataError(f"--measured = {shown}: not UTF-8 text") from None


def _number(text: str, column: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise DataError(f"{where}: {column} = {text[:40]!r}: not a number") from None
    if not math.isfinite(v):
        raise DataError(f"{where}: {column} = {text[:40]!r}: must be finite")
    return v


def read_relief_csv(path: str | Path) -> ReliefTable:
    """Read a relief CSV (module doc); DataError naming the column / line on bad input."""
    path = Path(path)
    text = _read_capped(path)
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{path}: no header line (need columns {', '.join(REQUIRED)})")
    head_no, head = lines[0]
    columns = [c.strip() for c in next(csv.reader([head]))]
    known = set(HEADER)
    for c in columns:
        if c not in known:
            stem = c.rsplit("_", 1)[0]
            hint = [h for h in HEADER if h.rsplit("_", 1)[0] == stem]
            why = (f"wrong unit, expected {hint[0]!r}" if hint else
                   f"unknown column (known: {', '.join(HEADER)})")
            raise DataError(f"{path} line {head_no}: column {c!r}: {why}")
    for c in REQUIRED:
        if c not in columns:
            raise DataError(f"{path} line {head_no}: column {c!r} missing")
    idx = {c: columns.index(c) for c in columns}
    trace, flank, roll, face, relief = [], [], [], [], []
    for no, ln in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([ln]))]
        where = f"{path} line {no}"
        if len(cells) != len(columns):
            raise DataError(f"{where}: {len(cells)} fields, the header has {len(columns)}")
        t = cells[idx["trace"]]
        if t not in TRACES:
            raise DataError(f"{where}: trace = {t[:40]!r}: must be one of {', '.join(TRACES)}")
        f = cells[idx["flank"]] if "flank" in idx else "drive"
        if f not in ("drive", "coast"):
            raise DataError(f"{where}: flank = {f[:40]!r}: must be drive or coast")
        r = _number(cells[idx["relief_um"]], "relief_um", where)
        if abs(r) > MAX_RELIEF_UM:
            raise DataError(f"{where}: relief_um = {r:g}: beyond +-{MAX_RELIEF_UM:g} um "
                            f"(a unit error?)")
        trace.append(t)
        flank.append(f)
        roll.append(_number(cells[idx["roll_length_mm"]], "roll_length_mm", where) * MM)
        face.append(_number(cells[idx["face_mm"]], "face_mm", where) * MM)
        relief.append(r * UM)
    if not trace:
        raise DataError(f"{path}: no data rows")
    return ReliefTable(np.array(trace), np.array(flank), np.array(roll), np.array(face),
                       np.array(relief), str(path))


def topography_from_table(table: ReliefTable, flank: str, cos_bb: float) -> Topography:
    """The :class:`~gear_twin.core.flank.topography.Topography` of ``flank`` in ``table``:
    its ``topography`` rows as a full grid, else its ``profile`` and ``lead`` traces
    combined (:func:`~gear_twin.core.flank.topography.from_charts`)."""
    topo = table.select("topography", flank)
    if topo.n:
        rolls, ri = np.unique(topo.roll, return_inverse=True)
        faces, fi = np.unique(topo.face, return_inverse=True)
        grid = np.full((rolls.size, faces.size), np.nan)
        count = np.zeros_like(grid)
        np.add.at(count, (ri, fi), 1)
        grid[ri, fi] = topo.relief
        if np.any(count != 1):
            raise DataError(f"{table.path}: topography rows of flank {flank} do not form a "
                            f"full grid ({rolls.size} roll_length_mm x {faces.size} face_mm "
                            f"values, {topo.n} rows; each pair exactly once)")
        return Topography(rolls, faces, grid, cos_bb, flank, f"topography {table.path}")
    prof, lead = table.select("profile", flank), table.select("lead", flank)
    if not prof.n or not lead.n:
        raise DataError(f"{table.path}: no topography rows and no profile + lead traces "
                        f"for flank {flank} (column trace)")
    for name, sub, col, vals in (("profile", prof, "face_mm", prof.face),
                                 ("lead", lead, "roll_length_mm", lead.roll)):
        if np.ptp(vals) > 1e-9:
            raise DataError(f"{table.path}: the {name} trace has more than one {col} "
                            f"value (give one trace of each)")
    po, lo = np.argsort(prof.roll), np.argsort(lead.face)
    return from_charts(prof.roll[po], prof.relief[po], float(prof.face[0]),
                       lead.face[lo], lead.relief[lo], float(lead.roll[0]), cos_bb, flank)
