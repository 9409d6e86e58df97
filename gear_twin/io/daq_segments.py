"""Gap-free segments of a DAQ sample stream: gap detection, resynchronisation, unwrapping.

:class:`SegmentTracker` takes validated rows (stamp in int ns, the two raw angles in rad,
an optional DAQ sequence number) in arrival order and gives the accepted samples with their
**unwrapped** angles and a **segment number**. A counter that wraps once per revolution is
unwrapped sample by sample (``φ_k ← φ_k − 2π · round((φ_k − φ_{k−1}) / 2π)``), which is
exact only while a shaft turns less than half a revolution between two *consecutive*
samples. Across lost lines that is not known (at 5000 rpm 6 ms of loss is half a
revolution), so the unwrapping never crosses a gap: a gap ends the segment and the next
sample starts a new one, with its whole-turn count reset.

A row is the **regular successor** of the previous sample when

* its stamp is later, by at most ``gap_factor`` × the nominal sample period (the
  ``sample_period_s`` given, or the median of the first :data:`LEARN_INTERVALS`
  intervals of the stream when it is 0; until then any later stamp is regular), and
* its sequence number, when both rows carry one, is the previous one + 1 (a row with a
  sequence number after one without, or the reverse, is not regular).

A row that is not a regular successor is held as a **candidate** (one row, never more).
The next row decides: if it is the regular successor of the last accepted sample, the
candidate was a stray line (below); else, if it is the candidate's, the stream really
jumped (lost lines, a DAQ clock restart, a stamp far ahead): the candidate starts a new
segment and the jump is counted in ``gaps`` (by kind in ``gap_kinds``: ``stamp_gap``,
``sequence_gap``, ``clock_restart``, ``sequence_restart``; ``lost_samples`` adds the
missing sequence numbers, or the missing sample periods without them). A stray line
(one absurd stamp, a reordered or repeated datagram) is rejected as ``backward_stamp``
(not later than the last accepted stamp) or ``stamp_jump``, and the segment goes on. So one
absurd line costs one line, and a restarted DAQ clock costs none. The first row of a
stream (or after :meth:`SegmentTracker.restart`) is a candidate as well; a candidate the
stream never confirms is counted ``unconfirmed``.

Rows of a regular stretch are processed with numpy in one go (the same arithmetic as one
row at a time, so the result does not depend on how lines were split into chunks).

>>> import numpy as np
>>> tr = SegmentTracker(sample_period_s=0.001)
>>> ns = np.array([1, 2, 3, 7, 8, 9]) * 1_000_000     # 3 ms of lost lines after the third
>>> out = tr.push(ns, np.zeros((6, 2)), None)
>>> out.segment.tolist(), tr.stats_gaps, dict(tr.gap_kinds)
([1, 1, 1, 2, 2, 2], 1, {'stamp_gap': 1})
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from gear_twin.io.bag.messages import seconds_to_ns
from gear_twin.units import REV

#: intervals whose median is the nominal period when ``sample_period_s`` is 0
LEARN_INTERVALS = 16
#: int ns per s (from the one conversion of io.bag.messages)
NS_PER_S = seconds_to_ns(1.0)


@dataclass
class Samples:
    """Accepted samples in order: ``stamp_ns`` (n,) int64, ``angles`` (n, 2) rad unwrapped,
    ``seq`` (n,) int64 (−1: the line had none), ``segment`` (n,) int64 segment numbers."""

    stamp_ns: np.ndarray
    angles: np.ndarray
    seq: np.ndarray
    segment: np.ndarray

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.stamp_ns.shape[0])

    @staticmethod
    def empty() -> Samples:
        """No samples."""
        z = np.zeros(0, dtype=np.int64)
        return Samples(z, np.zeros((0, 2)), z.copy(), z.copy())

    @staticmethod
    def concat(parts: list[Samples]) -> Samples:
        """The samples of ``parts`` one after the other."""
        parts = [p for p in parts if p.n]
        if not parts:
            return Samples.empty()
        if len(parts) == 1:
            return parts[0]
        return Samples(np.concatenate([p.stamp_ns for p in parts]),
                       np.concatenate([p.angles for p in parts]),
                       np.concatenate([p.seq for p in parts]),
                       np.concatenate([p.segment for p in parts]))


class SegmentTracker:
    """Gap detection, candidate resynchronisation and per-segment unwrapping (module
    docstring). ``push`` returns the samples accepted by the rows it was given (a held
    candidate comes out with the row that confirms it)."""

    def __init__(self, *, sample_period_s: float = 0.0, gap_factor: float = 1.5) -> None:
        self._fixed_period = sample_period_s > 0.0
        self._bound = (int(round(sample_period_s * gap_factor * NS_PER_S))
                       if self._fixed_period else None)
        self._gap_factor = float(gap_factor)
        self._learn: list[int] = []
        self.segments = 0
        self.stats_gaps = 0
        self.gap_kinds: Counter = Counter()
        self.rejected: Counter = Counter()
        self.lost_samples = 0
        self.wraps = 0
        self.segment_samples = 0
        self.restart()

    def restart(self) -> None:
        """Forget the stream (a reconnected DAQ): the next row starts a new segment."""
        self._last_ns: int | None = None
        self._last_seq = -1
        self._last_raw = np.zeros(2)
        self._turns = np.zeros(2)
        self._cand: tuple[int, np.ndarray, int] | None = None

    @property
    def period_ns(self) -> float:
        """The nominal sample period in ns (0 while it is being learned)."""
        return 0.0 if self._bound is None else self._bound / self._gap_factor

    def pending(self) -> int:
        """Rows held as candidate (0 or 1)."""
        return int(self._cand is not None)

    def drop_candidate(self) -> None:
        """At the end of a stream: a candidate never confirmed is counted ``unconfirmed``."""
        if self._cand is not None:
            self.rejected['unconfirmed'] += 1
            self._cand = None

    # ------------------------------------------------------------------ rows
    def _regular(self, ns0: int, seq0: int, ns1: int, seq1: int) -> bool:
        dt = ns1 - ns0
        if dt <= 0 or (self._bound is not None and dt > self._bound):
            return False
        if (seq0 < 0) != (seq1 < 0):
            return False
        return seq0 < 0 or seq1 == seq0 + 1

    def push(self, ns: np.ndarray, raw: np.ndarray, seq: np.ndarray | None) -> Samples:
        """Rows ``ns`` (m,) int64, ``raw`` (m, 2) rad, ``seq`` (m,) int64 or ``None``."""
        m = int(ns.shape[0])
        if m == 0:
            return Samples.empty()
        ns = np.asarray(ns, dtype=np.int64)
        raw = np.asarray(raw, dtype=float)
        seq = np.full(m, -1, dtype=np.int64) if seq is None else np.asarray(seq, np.int64)
        breaks, mask_bound = self._breaks(ns, seq, 0), self._bound
        out: list[Samples] = []
        seg_col: list[int] = []
        scalar: list[tuple[int, np.ndarray, int]] = []
        i = 0
        while i < m:
            if (self._cand is None and self._last_ns is not None and self._bound is not None
                    and self._regular(self._last_ns, self._last_seq, int(ns[i]), int(seq[i]))):
                if mask_bound != self._bound:     # the period was learned in this push
                    breaks, mask_bound = self._breaks(ns, seq, i), self._bound
                nxt = breaks[np.searchsorted(breaks, i, side='right'):]
                k = int(nxt[0]) if nxt.size else m
                if scalar:
                    out.append(self._scalar_samples(scalar, seg_col))
                out.append(self._run(ns[i:k], raw[i:k], seq[i:k]))
                i = k
                continue
            self._step(int(ns[i]), raw[i].copy(), int(seq[i]), scalar, seg_col)
            i += 1
        if scalar:
            out.append(self._scalar_samples(scalar, seg_col))
        return Samples.concat(out)

    def _breaks(self, ns: np.ndarray, seq: np.ndarray, start: int) -> np.ndarray:
        """Indices >= ``start`` of the rows that are not the regular successor of the row
        before them (all of them while the period is unknown)."""
        m = ns.shape[0]
        reg = np.zeros(m, dtype=bool)
        if self._bound is not None and m - start > 1:
            dt = np.diff(ns[start:])
            a, b = seq[start:-1], seq[start + 1:]
            ok_seq = np.where(b < 0, a < 0, (a >= 0) & (b == a + 1))
            reg[start + 1:] = (dt > 0) & (dt <= self._bound) & ok_seq
        return np.flatnonzero(~reg)

    def _run(self, ns, raw, seq) -> Samples:
        """A regular stretch after the last accepted sample, vectorised."""
        prev = np.vstack([self._last_raw[None, :], raw[:-1]])
        jumps = np.round((raw - prev) / REV)
        turns = self._turns - np.cumsum(jumps, axis=0)
        self.wraps += int(np.count_nonzero(jumps))
        self._last_raw, self._turns = raw[-1].copy(), turns[-1].copy()
        self._last_ns, self._last_seq = int(ns[-1]), int(seq[-1])
        self.segment_samples += int(ns.shape[0])
        return Samples(ns.copy(), raw + turns * REV, seq.copy(),
                       np.full(ns.shape[0], self.segments, dtype=np.int64))

    def _scalar_samples(self, rows, seg_col) -> Samples:
        s = Samples(np.array([r[0] for r in rows], dtype=np.int64),
                    np.array([r[1] for r in rows], dtype=float).reshape(-1, 2),
                    np.array([r[2] for r in rows], dtype=np.int64),
                    np.array(seg_col, dtype=np.int64))
        rows.clear()
        seg_col.clear()
        return s

    def _step(self, ns: int, raw: np.ndarray, seq: int, rows, seg_col) -> None:
        """One row through the candidate rule (the first row of a stream is a candidate
        too: it is published once a regular successor confirms it)."""
        last = self._last_ns
        if self._cand is None:
            if last is not None and self._regular(last, self._last_seq, ns, seq):
                self._continue(ns, raw, seq, rows, seg_col)
            else:
                self._cand = (ns, raw, seq)
            return
        c_ns, c_raw, c_seq = self._cand
        if last is not None and self._regular(last, self._last_seq, ns, seq):
            self._reject_candidate()          # the segment goes on: a stray line
            self._continue(ns, raw, seq, rows, seg_col)
        elif self._regular(c_ns, c_seq, ns, seq):
            if last is not None:
                self._count_gap(c_ns, c_seq)  # the stream jumped: a new segment
            self._cand = None
            self._start(c_ns, c_raw, c_seq, rows, seg_col)
            self._continue(ns, raw, seq, rows, seg_col)
        else:
            self._reject_candidate()
            self._cand = (ns, raw, seq)

    def _reject_candidate(self) -> None:
        c_ns = self._cand[0]
        last = self._last_ns
        self.rejected['unconfirmed' if last is None else
                      'backward_stamp' if c_ns <= last else 'stamp_jump'] += 1
        self._cand = None

    def _count_gap(self, ns: int, seq: int) -> None:
        self.stats_gaps += 1
        if ns <= self._last_ns:
            kind = 'clock_restart'
        elif seq >= 0 and self._last_seq >= 0:
            kind = 'sequence_gap' if seq > self._last_seq + 1 else 'sequence_restart'
        else:
            kind = 'stamp_gap'
        self.gap_kinds[kind] += 1
        if kind == 'sequence_gap':
            self.lost_samples += seq - self._last_seq - 1
        elif kind == 'stamp_gap' and self.period_ns > 0:
            self.lost_samples += max(0, int(round((ns - self._last_ns) / self.period_ns)) - 1)

    def _start(self, ns: int, raw: np.ndarray, seq: int, rows, seg_col) -> None:
        self.segments += 1
        self.segment_samples = 1
        self._turns = np.zeros(2)
        self._accept(ns, raw, seq, raw.copy(), rows, seg_col)

    def _continue(self, ns: int, raw: np.ndarray, seq: int, rows, seg_col) -> None:
        jumps = np.round((raw - self._last_raw) / REV)
        self._turns = self._turns - jumps
        self.wraps += int(np.count_nonzero(jumps))
        if not self._fixed_period and self._bound is None:
            self._learn.append(ns - self._last_ns)
            if len(self._learn) >= LEARN_INTERVALS:
                self._bound = int(round(float(np.median(self._learn)) * self._gap_factor))
        self.segment_samples += 1
        self._accept(ns, raw, seq, raw + self._turns * REV, rows, seg_col)

    def _accept(self, ns, raw, seq, angle, rows, seg_col) -> None:
        self._last_ns, self._last_seq, self._last_raw = ns, seq, raw
        rows.append((ns, angle, seq))
        seg_col.append(self.segments)


def block_ranges(stamp_ns: np.ndarray, segment: np.ndarray, max_samples: int,
                 max_span_ns: int) -> list[tuple[int, int]]:
    """Split samples into blocks ``[a, z)``: each inside one segment, at most
    ``max_samples`` samples, and its stamps less than ``max_span_ns`` after its first. The
    last range may be a block still open (the caller keeps it until it is full, its
    segment ends, or it is old enough).

    >>> block_ranges(np.array([0, 1, 2, 3, 10, 11]), np.array([1, 1, 1, 1, 2, 2]), 3, 100)
    [(0, 3), (3, 4), (4, 6)]
    """
    n = int(stamp_ns.shape[0])
    cuts = np.flatnonzero(np.diff(segment)) + 1
    bounds = [0, *cuts.tolist(), n]
    out = []
    for a, z in zip(bounds, bounds[1:]):
        b = a
        while b < z:
            span = int(np.searchsorted(stamp_ns[b:z], stamp_ns[b] + max_span_ns)) + b
            end = max(b + 1, min(b + max_samples, z, span))
            out.append((b, end))
            b = end
    return out
