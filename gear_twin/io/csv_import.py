"""Measured grating logs (CSV) in and out of rosbag2 MCAP bags with the twin's topics.

A rig's data logger writes the two circular-grating angles (and, if it has them, the
torque-meter and tachometer readings) as a CSV file. :func:`read_csv` parses such a file
into a :class:`MeasuredLog` (SI units); :mod:`gear_twin.io.measured_bag` writes it as a
rosbag2 directory with MCAP storage carrying the same topics as the twin (``/clock``,
``/rig/gratings``, ``/rig/drive``), so that ``gear-twin analyze`` and ``gear-twin
compare`` treat measured and simulated runs alike, and goes the other way (a recorded
twin bag to the same CSV format), which is how a simulated run is handed to a tool that
reads the rig's CSV files, and how the round trip is tested.

The format is documented in ``docs/measured-data.md``; in short::

    # gear_twin grating log
    # units: time=s pinion=deg gear=deg torque=N*m speed=rpm
    # teeth: 22 59
    time,pinion,gear,torque,speed
    0.000000,0.00000000,0.00000000,100.10,14.002
    0.004000,0.33600512,0.12528003,99.97,14.001

Required columns ``time``, ``pinion``, ``gear`` (grating angles, unwrapped or wrapped
modulo one revolution: wrapped angles are unwrapped); optional ``torque`` (drive torque
on the pinion), ``brake_torque`` (brake torque on the gear shaft), ``speed`` (pinion
speed), ``gear_speed``. Every bad line raises :class:`~gear_twin.errors.DataError` whose
one-line message names the file, the line number and the column.

Example
-------
>>> from pathlib import Path
>>> log = read_csv(Path(__file__).parents[2] / "test/data/measured_lte_example.csv")
>>> log.teeth
(22, 59)
>>> round(log.torque_Nm.mean())
100
"""
from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from collections.abc import Mapping, Sequence

import numpy as np

from gear_twin.errors import DataError
from gear_twin.limits import ANGLE_UNITS, SPEED_UNITS, TIME_UNITS, TORQUE_UNITS

# --------------------------------------------------------------------------- units
# TIME_UNITS, ANGLE_UNITS, TORQUE_UNITS, SPEED_UNITS (unit name -> SI factor): defined
# in the leaf gear_twin.limits


#: canonical column -> (quantity, accepted aliases)
COLUMNS: dict[str, tuple[str, tuple[str, ...]]] = {
    "time": ("time", ("time", "t", "timestamp")),
    "pinion": ("angle", ("pinion", "pinion_angle", "phi1", "angle1", "input_angle")),
    "gear": ("angle", ("gear", "gear_angle", "phi2", "angle2", "output_angle")),
    "torque": ("torque", ("torque", "drive_torque", "input_torque", "pinion_torque")),
    "brake_torque": ("torque", ("brake_torque", "output_torque", "gear_torque")),
    "speed": ("speed", ("speed", "pinion_speed", "input_speed")),
    "gear_speed": ("speed", ("gear_speed", "output_speed")),
}


REQUIRED = ("time", "pinion", "gear")


_UNIT_TABLES = {"time": TIME_UNITS, "angle": ANGLE_UNITS, "torque": TORQUE_UNITS,
                "speed": SPEED_UNITS}


#: column alias (lower case) -> canonical column name
COLUMN_ALIASES = {alias: canon for canon, (_q, aliases) in COLUMNS.items() for alias in aliases}


#: latest time a bag can stamp (s): builtin_interfaces/Time has an int32 sec field
MAX_TIME_S = float(2**31 - 1)


def _unit_factor(quantity: str, unit: str, where: str) -> float:
    table = _UNIT_TABLES[quantity]
    if unit in table:
        return table[unit]
    folded = {k.lower(): v for k, v in table.items()}
    if unit.lower() in folded:
        return folded[unit.lower()]
    raise DataError(f"{where}: unknown {quantity} unit {unit!r}; "
                    f"known: {', '.join(k for k in table if k.isascii())}")


# --------------------------------------------------------------------------- the log
@dataclass(frozen=True)
class MeasuredLog:
    """A grating log in SI units (s, rad, N·m, rad/s); optional series are ``None``.

    ``pinion_rad`` / ``gear_rad`` are unwrapped measured angles (as logged, including
    their sign convention); ``units`` records the unit each column was read in;
    ``meta`` holds the header key/values (``# key: value`` lines) and notes of the import.
    """

    time_s: np.ndarray
    pinion_rad: np.ndarray
    gear_rad: np.ndarray
    torque_Nm: np.ndarray | None = None
    brake_torque_Nm: np.ndarray | None = None
    speed_rad_s: np.ndarray | None = None
    gear_speed_rad_s: np.ndarray | None = None
    teeth: tuple[int, int] | None = None
    units: Mapping[str, str] = field(default_factory=dict)
    meta: Mapping[str, str] = field(default_factory=dict)
    source: str = ""

    @property
    def n(self) -> int:
        return int(self.time_s.size)

    @property
    def sample_rate_hz(self) -> float:
        """Median sample rate (Hz)."""
        return float(1.0 / np.median(np.diff(self.time_s))) if self.n > 1 else float("nan")

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if self.n else 0.0


def _parse_units_line(text: str, where: str) -> dict[str, str]:
    """``time=s pinion=deg torque=N*m`` (separated by spaces, commas or semicolons)."""
    out: dict[str, str] = {}
    for item in re.split(r"[\s,;]+", text.strip()):
        if not item:
            continue
        if "=" not in item:
            raise DataError(f"{where}: units entry {item!r} must read column=unit, "
                            f"e.g. 'pinion=deg'")
        col, unit = (s.strip() for s in item.split("=", 1))
        canon = COLUMN_ALIASES.get(col.lower())
        if canon is None:
            raise DataError(f"{where}: units entry names an unknown column {col!r}; "
                            f"known: {', '.join(COLUMNS)}")
        _unit_factor(COLUMNS[canon][0], unit, f"{where}, column {col!r}")
        if canon in out:
            raise DataError(f"{where}: the units name column {canon!r} twice "
                            f"({out[canon]} and {unit})")
        out[canon] = unit
    return out


def _split(line: str, delimiter: str | None) -> list[str]:
    """Fields of one line; a field in double quotes (``"time"``, ``"1,5"``) loses them."""
    if delimiter is None:
        fields = line.split()
    elif '"' in line:
        fields = next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))
    else:
        fields = line.split(delimiter)
    return [f.strip().strip('"').strip() for f in fields]


def _detect_delimiter(header: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in header:
            return d
    return None  # runs of white space


def _read_text(path: Path) -> tuple[str, list[str]]:
    """The file's text (BOM dropped, line ends made ``\n``) and notes on what was done."""
    name = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise DataError(f"CSV file {name!r} does not exist") from None
    except OSError as exc:
        raise DataError(f"CSV file {name!r} cannot be read: {exc.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise DataError(f"CSV file {name!r} is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise DataError(f"CSV file {name!r} is not a regular file (a FIFO, socket or "
                        f"device); refusing to read it")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"CSV file {name!r} cannot be read: {exc.strerror or exc}") from None
    notes = []
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if b"\r" in raw:
        if b"\n" not in raw:
            notes.append("line ends: CR only (old Mac format), read as line breaks")
            raw = raw.replace(b"\r", b"\n")
        else:
            raw = raw.replace(b"\r\n", b"\n")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataError(f"{name} line {line}: not UTF-8 text") from None
    return text, notes


def _slow_rows(lines: list[str], first_lineno: int, columns: list[str],
               col_names_raw: list[str], delimiter: str | None, decimal: str,
               name: str) -> tuple[list[list[float]], list[int]]:
    """Parse data lines one by one (the exact line / column of the first bad value)."""
    rows: list[list[float]] = []
    row_lines: list[int] = []
    for lineno, line in enumerate(lines, start=first_lineno):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{name} line {lineno}"
        fields = _split(stripped, delimiter)
        if len(fields) != len(columns):
            raise DataError(f"{where}: {len(fields)} fields, expected {len(columns)} "
                            f"({', '.join(col_names_raw)})")
        values = []
        for i, f in enumerate(fields):
            try:
                values.append(float(f.replace(",", ".") if decimal == "," else f))
            except ValueError:
                raise DataError(f"{where}, column {col_names_raw[i]!r}: {f!r} is not "
                                f"a number" + (" (decimal comma? pass --decimal-comma)"
                                               if decimal == "." and "," in f else "")
                                ) from None
        rows.append(values)
        row_lines.append(lineno)
    return rows, row_lines


def _fast_rows(source: str | Path, ncols: int, delimiter: str | None, decimal: str,
               skip: int) -> np.ndarray | None:
    """numpy's C parser over the data lines (of the file at ``source`` after ``skip``
    lines, or of the text ``source``); None where it refuses (the slow parser then says
    why)."""
    if isinstance(source, str):
        source = io.StringIO(source.replace(",", ".") if decimal == "," else source)
        skip = 0
    try:
        with warnings.catch_warnings():       # "input contained no data": we say it
            warnings.simplefilter("ignore")
            arr = np.loadtxt(source, delimiter=delimiter, comments="#", quotechar='"',
                             dtype=np.float64, ndmin=2, skiprows=skip,
                             encoding="utf-8-sig")
    except (ValueError, UnicodeDecodeError):
        return None
    if arr.size == 0:
        return np.zeros((0, ncols))
    return arr if arr.shape[1] == ncols else None


def read_csv(path: str | Path, *, time_unit: str | None = None,
             angle_unit: str | None = None, torque_unit: str | None = None,
             speed_unit: str | None = None, teeth: Sequence[int] | None = None,
             unwrap: bool = True, decimal: str = ".") -> MeasuredLog:
    """Parse a grating log CSV (format: module docstring, ``docs/measured-data.md``).

    Units come from the ``# units:`` header line; an option given here overrides the
    header for every column of its quantity (``angle_unit`` for ``pinion`` and ``gear``,
    and so on). A column without a unit is an error that says how to give one. Column
    names may be quoted (``"time","pinion",...``); ``decimal=","`` reads decimal commas
    (``0,125``; the delimiter must then be ``;``, tab or blanks). The data lines are parsed
    by numpy's C parser; a line it refuses is located and named by a line-by-line pass.

    Raises
    ------
    DataError : one line naming the file, the line number and the column.
    """
    path = Path(path)
    name = str(path)
    if decimal not in (".", ","):
        raise DataError(f"decimal separator {decimal!r}: must be '.' or ','")
    text, notes = _read_text(path)

    header_units: dict[str, str] = {}
    meta: dict[str, str] = {}
    columns: list[str] | None = None
    col_names_raw: list[str] = []
    delimiter: str | None = None
    pos = 0
    lineno = 0
    while pos < len(text) and columns is None:
        end = text.find("\n", pos)
        end = len(text) if end < 0 else end
        line, pos = text[pos:end], end + 1
        lineno += 1
        stripped = line.strip()
        if not stripped:
            continue
        where = f"{name} line {lineno}"
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if ":" in body:
                key, value = (s.strip() for s in body.split(":", 1))
                key = key.lower()
                if key == "units":
                    for canon, unit in _parse_units_line(value, where).items():
                        if canon in header_units:
                            raise DataError(f"{where}: the units name column {canon!r} "
                                            f"twice ({header_units[canon]} and {unit})")
                        header_units[canon] = unit
                elif re.fullmatch(r"[a-z][a-z0-9_ ]*", key):
                    meta[key.replace(" ", "_")] = value
                    if key == "teeth" and teeth is None:
                        nums = re.findall(r"\d+", value)
                        if len(nums) != 2 or min(int(x) for x in nums) < 1:
                            raise DataError(f"{where}: '# teeth:' needs two positive "
                                            f"integers (pinion gear), got {value!r}")
                        teeth = (int(nums[0]), int(nums[1]))
            continue
        delimiter = _detect_delimiter(stripped)
        if decimal == "," and delimiter == ",":
            raise DataError(f"{where}: a decimal comma needs another delimiter (';', "
                            f"tab or blanks) than the comma this header uses")
        col_names_raw = _split(stripped, delimiter)
        columns = []
        for i, c in enumerate(col_names_raw, start=1):
            canon = COLUMN_ALIASES.get(c.lower())
            if canon is None:
                try:
                    float(c)
                except ValueError:
                    pass
                else:
                    raise DataError(f"{where}: the first non-comment line must be "
                                    f"the column names ({', '.join(REQUIRED)}, ...), "
                                    f"got numbers")
                raise DataError(f"{where}, column {i}: unknown column name {c!r}; "
                                f"known: {', '.join(COLUMNS)}")
            if canon in columns:
                raise DataError(f"{where}, column {i}: column {c!r} given twice")
            columns.append(canon)
        missing = [c for c in REQUIRED if c not in columns]
        if missing:
            raise DataError(f"{where}: required column(s) {', '.join(missing)} "
                            f"missing (columns: {', '.join(col_names_raw)})")
    header_lines = lineno

    if columns is None:
        what = "an empty file" if not text.strip() else "only comment lines"
        raise DataError(f"{name}: no column-name line and no data ({what})")
    pos = min(pos, len(text))
    direct = decimal == "." and not notes    # the file as it is: numpy reads it itself
    data = _fast_rows(path if direct else text[pos:], len(columns), delimiter, decimal,
                      header_lines)
    n_lines = text.count("\n", pos) + (0 if text.endswith("\n") or pos == len(text) else 1)
    if data is not None and data.shape[0] == n_lines:
        row_lines = np.arange(data.shape[0]) + header_lines + 1   # one row per line
    else:
        rows, row_lines = _slow_rows(text[pos:].split("\n"), header_lines + 1, columns,
                                     col_names_raw, delimiter, decimal, name)
        data = np.asarray(rows, dtype=float).reshape(len(rows), len(columns))
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, c = (int(v) for v in bad[0])
        raise DataError(f"{name} line {row_lines[r]}, column {col_names_raw[c]!r}: "
                        f"{float(data[r, c])!r} is not a finite number")
    if data.shape[0] < 2:
        raise DataError(f"{name}: {data.shape[0]} data row(s); a log needs at least 2")

    # units: options override the header
    units: dict[str, str] = {}
    overrides = {"time": time_unit, "angle": angle_unit, "torque": torque_unit,
                 "speed": speed_unit}
    for canon in columns:
        quantity = COLUMNS[canon][0]
        unit = overrides[quantity] or header_units.get(canon)
        if unit is None:
            opt = {"time": "--time-unit", "angle": "--angle-unit",
                   "torque": "--torque-unit", "speed": "--speed-unit"}[quantity]
            raise DataError(f"{name}: no unit for column {canon!r}: add a header line "
                            f"'# units: {canon}=...' or pass {opt}")
        _unit_factor(quantity, unit, f"{name}, column {canon!r}")
        units[canon] = unit

    series: dict[str, np.ndarray] = {}
    for i, canon in enumerate(columns):
        series[canon] = data[:, i] * _unit_factor(COLUMNS[canon][0], units[canon], name)

    t = series["time"]
    dt = np.diff(t)
    ti = columns.index("time")
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(f"{name} line {row_lines[k]}, column 'time': {float(data[k, ti])!r} "
                        f"does not increase (previous {float(data[k - 1, ti])!r} "
                        f"at line {row_lines[k - 1]})")
    # a bag stamps in whole nanoseconds: closer samples would share a stamp
    bad = np.flatnonzero(dt < 1e-9)
    if bad.size:
        k = int(bad[0]) + 1
        raise DataError(f"{name} line {row_lines[k]}, column 'time': {float(data[k, ti])!r} is "
                        f"{dt[k - 1]:.3g} s after the previous sample (line "
                        f"{row_lines[k - 1]}); a bag resolves 1 ns")
    if t[-1] - min(t[0], 0.0) > MAX_TIME_S:
        k = int(np.argmax(t - min(t[0], 0.0) > MAX_TIME_S))
        raise DataError(f"{name} line {row_lines[k]}, column 'time': {float(data[k, ti])!r} is "
                        f"beyond the bag's time range ({MAX_TIME_S:.3g} s)")

    for canon in ("pinion", "gear"):
        a = series[canon]
        step = np.diff(a)
        if unwrap and np.any(np.abs(step) > math.pi):
            series[canon] = np.unwrap(a)
            notes.append(f"{canon} angle unwrapped")
    if teeth is not None:
        teeth = (int(teeth[0]), int(teeth[1]))
        if min(teeth) < 1:
            raise DataError(f"teeth {teeth}: must be two positive integers")
    if notes:
        meta["import_notes"] = "; ".join(notes)
    return MeasuredLog(
        time_s=t, pinion_rad=series["pinion"], gear_rad=series["gear"],
        torque_Nm=series.get("torque"), brake_torque_Nm=series.get("brake_torque"),
        speed_rad_s=series.get("speed"), gear_speed_rad_s=series.get("gear_speed"),
        teeth=teeth, units=units, meta=meta, source=name)


def with_teeth(log: MeasuredLog, teeth: Sequence[int]) -> MeasuredLog:
    """A copy of ``log`` with the tooth numbers set (pinion, gear)."""
    return replace(log, teeth=(int(teeth[0]), int(teeth[1])))
