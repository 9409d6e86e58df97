"""Grating samples from a data-acquisition (DAQ) line stream: parsing, validation, counting.

A rig's DAQ (an encoder counter card, a PLC, a LabVIEW loop) sends one text line per
sample over TCP or UDP::

    # units: time=s pinion=counts gear=counts      (optional, any time)
    seq,time,pinion,gear                           (optional header, any column order)
    17,0.000100,1234,5678
    18,0.000200,1240,5680

The conventions are the CSV import's (:mod:`gear_twin.io.csv_import`, docs/measured-data.md):
the same column names and aliases (``t``/``timestamp``, ``phi1``, ``input_angle`` …), the
same unit names (``s``/``ms``/``us``/``ns``; ``rad``/``deg``/``arcsec``/``rev``/…), fields
separated by commas, semicolons, tabs or spaces, ``#`` lines are comments. One more angle
unit exists here: ``counts`` (encoder counts; ``counts_per_rev`` = grating lines ×
interpolation, e.g. 90 000 × 4096 for the RPN 886 of the paper's rig). One more column
is optional: the DAQ's **sequence number** (``seq`` / ``sequence`` / ``seqno``: a
non-negative integer, +1 per sample), named in the header or in ``columns``; a sender
without it keeps the default ``time,pinion,gear``.

Each data line gives the rig's own time stamp t (s), the two angles φ1, φ2 (rad after
conversion) and maybe a sequence number. Gaps, stamp jumps and unwrapping are the
:class:`~gear_twin.io.daq_segments.SegmentTracker`'s: the unwrapping never crosses a gap
(each gap starts a new segment). A line that cannot be used is counted by kind and never
published: ``malformed`` (not a number, too few fields, bad header or units line),
``nonfinite`` (NaN / inf), ``negative_stamp``, ``stamp_range`` (t ≥ 2³¹ s: no ROS stamp
holds it), ``out_of_range`` (an angle beyond ±:data:`MAX_ANGLE_RAD` after conversion),
``bad_sequence`` (not an integer in 0 … 2⁵³), and the tracker's ``backward_stamp``,
``stamp_jump``, ``unconfirmed``. A line with more fields than the header names is used
and counted in ``extra_fields``. Every conversion is bounded: no input raises.

Blocks of plain numeric lines (the steady state of a DAQ) are parsed with numpy in one go;
anything else (a header, a comment, a bad line) goes line by line, with the same result.

Example
-------
>>> p = DaqLineParser(angle_unit='counts', counts_per_rev=4000, sample_period_s=0.001)
>>> p.feed('time,gear,pinion').n                # a header: the column order
0
>>> s = p.feed_lines(['0.001,100,2000', '0.002,101,2001', '0.003;3999;2001'])
>>> s.stamp_ns.tolist(), bool(s.angles[2, 1] < 0)   # the gear counter wrapped backwards
([1000000, 2000000, 3000000], True)
>>> p.feed('0.002,5,5').n, p.feed('0.004,5,5').n    # a stray stamp: rejected, stream goes on
(0, 1)
>>> p.stats.to_dict()['rejected_backward_stamp'], p.stats.to_dict()['segments']
(1, 1)
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any
from collections.abc import Iterable

import numpy as np

from gear_twin.errors import ConfigError
from gear_twin.io.csv_import import ANGLE_UNITS, COLUMN_ALIASES, MAX_TIME_S, TIME_UNITS
from gear_twin.io.daq_segments import NS_PER_S, Samples, SegmentTracker
from gear_twin.units import REV

#: the kinds of rejected lines, in report order
REJECT_KINDS = ('malformed', 'nonfinite', 'negative_stamp', 'stamp_range', 'out_of_range',
                'bad_sequence', 'backward_stamp', 'stamp_jump', 'unconfirmed')
#: the columns a DAQ line must carry, in the default order
DAQ_COLUMNS = ('time', 'pinion', 'gear')
#: names of the optional sequence-number column
SEQ_ALIASES = ('seq', 'sequence', 'seqno')
#: longest line accepted (a runaway sender without newlines is cut and counted malformed)
MAX_LINE_CHARS = 4096
#: largest angle accepted after conversion (rad): a 64-bit counter of the RPN 886 spans
#: 3e11 rad; beyond 1e12 rad a float64 no longer resolves the grating anyway
MAX_ANGLE_RAD = 1e12
#: sequence numbers are carried as float64 on the block topic: exact below 2**53
MAX_SEQUENCE = 2.0 ** 53

_SPLIT = re.compile(r'[,;\t ]+')
_TO_COMMA = bytes.maketrans(b';\t', b',,')


@dataclass
class DaqStats:
    """What the parser saw: samples, rejected lines by kind, gaps and segments."""

    accepted: int = 0
    headers: int = 0
    extra_fields: int = 0
    last_error: str = ''
    tracker: SegmentTracker | None = None
    rejected_lines: dict | None = None

    @property
    def rejected(self) -> dict[str, int]:
        out = dict(self.rejected_lines or {})
        for k, v in (self.tracker.rejected if self.tracker else {}).items():
            out[k] = out.get(k, 0) + v
        return {k: v for k, v in out.items() if v}

    @property
    def rejected_total(self) -> int:
        return int(sum(self.rejected.values()))

    def to_dict(self) -> dict[str, Any]:
        tr = self.tracker
        rej = self.rejected
        out: dict[str, Any] = {
            'accepted': self.accepted, 'headers': self.headers,
            'wraps': tr.wraps, 'segments': tr.segments, 'segment_samples': tr.segment_samples,
            'gaps': tr.stats_gaps, 'lost_samples': tr.lost_samples,
            'sample_period_s': tr.period_ns / NS_PER_S, 'extra_fields': self.extra_fields,
            'rejected_total': self.rejected_total}
        out.update({f'gaps_{k}': int(tr.gap_kinds.get(k, 0)) for k in
                    ('stamp_gap', 'sequence_gap', 'clock_restart', 'sequence_restart')})
        out.update({f'rejected_{k}': int(rej.get(k, 0)) for k in REJECT_KINDS})
        out['last_error'] = self.last_error
        return out


def angle_factor(unit: str, counts_per_rev: float | None) -> float:
    """rad per unit of an angle column; ``counts`` needs ``counts_per_rev`` > 0."""
    if unit == 'counts':
        if counts_per_rev is None or not math.isfinite(counts_per_rev) or counts_per_rev <= 0:
            raise ConfigError(f"counts_per_rev = {counts_per_rev!r}: angle unit 'counts' "
                              f"needs a positive number of counts per revolution")
        return REV / float(counts_per_rev)
    if unit not in ANGLE_UNITS:
        raise ConfigError(f"angle_unit = {unit!r}: unknown; known: counts, "
                          f"{', '.join(k for k in ANGLE_UNITS if k.isascii())}")
    return ANGLE_UNITS[unit]


def time_factor(unit: str) -> float:
    """s per unit of the time column."""
    if unit not in TIME_UNITS:
        raise ConfigError(f"time_unit = {unit!r}: unknown; known: "
                          f"{', '.join(k for k in TIME_UNITS if k.isascii())}")
    return TIME_UNITS[unit]


def _canon(name: str) -> str | None:
    low = name.strip().lower()
    return 'seq' if low in SEQ_ALIASES else COLUMN_ALIASES.get(low)


class DaqLineParser:
    """Turns DAQ text into accepted :class:`~gear_twin.io.daq_segments.Samples` (module
    docstring). ``angle_unit`` / ``time_unit`` apply until a ``# units:`` line says
    otherwise (per column); ``counts_per_rev`` converts ``counts``; ``columns`` the column
    order until a header line; ``sample_period_s`` / ``gap_factor`` the gap rule. Never
    raises on input: a bad line is counted in :attr:`stats`.
    """

    def __init__(self, *, angle_unit: str = 'rad', counts_per_rev: float | None = None,
                 time_unit: str = 's', columns: Iterable[str] = DAQ_COLUMNS,
                 sample_period_s: float = 0.0, gap_factor: float = 1.5) -> None:
        self._counts_per_rev = counts_per_rev
        factor = angle_factor(angle_unit, counts_per_rev)
        self._factor = {'time': time_factor(time_unit), 'pinion': factor, 'gear': factor}
        if not (math.isfinite(sample_period_s) and sample_period_s >= 0.0):
            raise ConfigError(f'sample_period_s = {sample_period_s!r}: must be >= 0 '
                              f'(0: learned from the stream)')
        if not (math.isfinite(gap_factor) and gap_factor > 1.0):
            raise ConfigError(f'gap_factor = {gap_factor!r}: must be > 1')
        columns = [str(c) for c in columns]
        if self._set_columns(columns) is False:
            raise ConfigError(f'columns = {",".join(columns)!r}: must name each of '
                              f'{", ".join(DAQ_COLUMNS)} once (and maybe seq)')
        self.tracker = SegmentTracker(sample_period_s=sample_period_s, gap_factor=gap_factor)
        self._rejected: dict[str, int] = {}
        self.stats = DaqStats(tracker=self.tracker, rejected_lines=self._rejected)

    def restart(self) -> None:
        """A reconnected DAQ may restart its clock and counters: the next sample starts a
        new segment (a held candidate is counted ``unconfirmed``); columns and units stay."""
        self.tracker.drop_candidate()
        self.tracker.restart()

    # ------------------------------------------------------------------ input
    def feed(self, line: str) -> Samples:
        """One line; the samples it releases (0, 1, or 2 when it confirms a held one)."""
        return self.feed_lines([line])

    def feed_lines(self, lines: Iterable[str]) -> Samples:
        """Lines without their newline; the samples they release, in order."""
        out: list[Samples] = []
        rows: list[list[float]] = []
        for line in lines:
            self._line(line, rows, out)
        out.append(self._rows(rows))
        return Samples.concat(out)

    def feed_bytes(self, data: bytes) -> Samples:
        """Complete lines as bytes (a receive buffer); the samples they release."""
        fast = self._fast(data)
        if fast is not None:
            return fast
        return self.feed_lines(ln.decode('utf-8', 'replace') for ln in data.split(b'\n'))

    # ------------------------------------------------------------------ fast path
    def _fast(self, data: bytes) -> Samples | None:
        """Plain numeric lines of exactly the declared width, parsed by numpy; ``None``
        when the buffer needs the line-by-line path."""
        if not data.endswith(b'\n') or b'\r' in data:
            return None
        text = data.translate(_TO_COMMA)
        n_lines = text.count(b'\n')
        fields = text.replace(b'\n', b',').split(b',')
        if len(fields) != n_lines * self._ncols + 1:
            return None
        buf = np.frombuffer(text, dtype=np.uint8)
        newline = buf == 10
        if np.max(np.diff(np.flatnonzero(newline), prepend=-1)) > MAX_LINE_CHARS:
            return None
        line_of_comma = np.cumsum(newline)[buf == 44]
        per_line = np.bincount(line_of_comma, minlength=n_lines + 1)[:n_lines]
        if np.any(per_line != self._ncols - 1):
            return None
        try:
            values = np.array(fields[:-1], dtype=float)
        except (ValueError, OverflowError):
            return None
        return self._matrix(values.reshape(n_lines, self._ncols))

    # ------------------------------------------------------------------ line by line
    def _line(self, line: str, rows: list, out: list) -> None:
        text = line.strip()
        if not text:
            return
        if len(text) > MAX_LINE_CHARS:
            self._reject('malformed', f'line longer than {MAX_LINE_CHARS} characters')
            return
        if text.startswith('#'):
            body = text[1:].strip()
            if body.lower().startswith('units:'):
                out.append(self._rows(rows))
                self._units_line(body[len('units:'):])
            return
        fields = [f.strip().strip('"\'') for f in _SPLIT.split(text) if f.strip()]
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if fields and all(_canon(f) is not None for f in fields):
                out.append(self._rows(rows))
                if self._set_columns(fields) is False:
                    self._reject('malformed', f'header {fields} must name each of '
                                              f'{", ".join(DAQ_COLUMNS)} once')
                else:
                    self.stats.headers += 1
                return
            self._reject('malformed', f'not a number in {_clip(text)!r}')
            return
        if len(values) < self._width:
            self._reject('malformed', f'{len(values)} fields, expected {self._width} in '
                                      f'{_clip(text)!r}')
            return
        if len(values) > self._ncols:
            self.stats.extra_fields += 1
        rows.append(values[:self._width])

    def _rows(self, rows: list) -> Samples:
        if not rows:
            return Samples.empty()
        m = np.array(rows, dtype=float)
        rows.clear()
        return self._matrix(m)

    # ------------------------------------------------------------------ validation
    def _matrix(self, m: np.ndarray) -> Samples:
        """Rows of raw numbers (the current column order) → validated, tracked samples."""
        ix = self._index
        raw_t = m[:, ix['time']]
        raw_a = m[:, [ix['pinion'], ix['gear']]]
        raw_s = m[:, ix['seq']] if 'seq' in ix else None
        with np.errstate(over='ignore', invalid='ignore'):
            t_s = raw_t * self._factor['time']
            ang = raw_a * np.array([self._factor['pinion'], self._factor['gear']])
            kind = np.zeros(m.shape[0], dtype=np.int8)      # 0: good
            checks = [
                (~np.isfinite(raw_t) | ~np.all(np.isfinite(raw_a), axis=1)
                 | (False if raw_s is None else ~np.isfinite(raw_s)), 'nonfinite'),
                (t_s < 0.0, 'negative_stamp'),
                (~(t_s < MAX_TIME_S), 'stamp_range'),
                (~np.all(np.abs(ang) <= MAX_ANGLE_RAD, axis=1), 'out_of_range'),
            ]
            if raw_s is not None:
                checks.append((~((raw_s >= 0) & (raw_s < MAX_SEQUENCE)
                                 & (raw_s == np.floor(raw_s))), 'bad_sequence'))
        for code, (mask, name) in enumerate(checks, start=1):
            hit = mask & (kind == 0)
            n_hit = int(np.count_nonzero(hit))
            if n_hit:
                kind[hit] = code
                first = int(np.argmax(hit))
                self._reject(name, f'line with {m[first].tolist()!r}', n_hit)
        good = kind == 0
        if not np.all(good):
            t_s, ang = t_s[good], ang[good]
            raw_s = None if raw_s is None else raw_s[good]
        ns = np.rint(t_s * NS_PER_S).astype(np.int64)
        seq = None if raw_s is None else raw_s.astype(np.int64)
        out = self.tracker.push(ns, ang, seq)
        self.stats.accepted += out.n
        return out

    # ------------------------------------------------------------------ control lines
    def _set_columns(self, fields: list[str]) -> bool:
        canon = [_canon(f) for f in fields]
        if any(c is None for c in canon) or len(set(canon)) != len(canon) or \
                any(c not in canon for c in DAQ_COLUMNS):
            return False
        self._index = {name: canon.index(name) for name in DAQ_COLUMNS + ('seq',)
                       if name in canon}
        self._width = max(self._index.values()) + 1
        self._ncols = len(canon)
        return True

    def _units_line(self, body: str) -> None:
        factors = dict(self._factor)
        seen: set[str] = set()
        for item in (s for s in _SPLIT.split(body.strip()) if s):
            col, _, unit = item.partition('=')
            canon = COLUMN_ALIASES.get(col.strip().lower())
            if canon is None or not unit or canon in seen:
                self._reject('malformed', f'units entry {_clip(item)!r}')
                return
            seen.add(canon)
            if canon not in factors:
                continue    # a column the bridge does not publish (torque, speed)
            try:
                factors[canon] = (time_factor(unit.strip()) if canon == 'time'
                                  else angle_factor(unit.strip(), self._counts_per_rev))
            except ConfigError as exc:
                self._reject('malformed', f'units entry {_clip(item)!r}: {exc}')
                return
        self._factor = factors
        self.stats.headers += 1

    def _reject(self, kind: str, why: str, n: int = 1) -> None:
        self._rejected[kind] = self._rejected.get(kind, 0) + n
        self.stats.last_error = f'{kind}: {_clip(why, 200)}'


def _clip(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[:n] + '…'
