"""Loaded transmission error from two circular gratings (paper Eq. 36), streaming.

    δ = Δφ2 − Δφ2' = Δφ2 − Δφ1 / i12                                    (Eq. 36)

Δφ1, Δφ2 are the pinion and gear angles measured since the *reference* — the first
accepted sample of a run — and i12 = z2 / z1. δ is an angle of the gear (rad; reported
also in arcsec and, multiplied by the gear base radius r_b2, in µm along the transverse
line of action). Under load the gear lags, so δ is negative and its variation over a
mesh cycle is the loaded transmission error the paper compares (6.9″ vs. 6.8″).

:class:`LteEstimator` takes samples one at a time or in chunks; a sample with a NaN /
infinite value, a negative stamp, a stamp not later than the last accepted one, or one
closer to it than ``1 / max_rate_hz`` (an absurd rate) is rejected, counted by reason
(:data:`REJECT_REASONS`; the caller adds the messages it could not read, e.g. by joint
name, frame or layout, with :meth:`LteEstimator.reject`) and never enters the state.

Gaps end a segment. Samples missing from a steady stream (a DAQ or a best-effort
transport that drops) are a *gap*: an accepted interval Δt of at least 1.5 × the
reference period (the median of the previous :data:`GAP_WINDOW` intervals; counted as
round(Δt / period) − 1 missing sample periods in ``gaps``), a DAQ sequence number that
does not follow the previous one by 1 (``seq_gaps``: the numbers missing; a number that
goes back is a restart; one that stays the same is no sequence number and ignored — a
driver that fills ``effort`` with zeros).
The sample after a gap starts a new *segment* with its own reference: Eq. 36 restarts
there, so an angle that jumped across the gap (a counter unwrapped over a long loss skips
whole revolutions) never enters δ. :meth:`LteEstimator.summary` computes every figure per
segment (:mod:`gear_twin.core.lte.summary`: peak-to-peak per mesh cycle — mesh cycles
counted in the pinion angle, z1 per pinion revolution — and per gear revolution, the
mesh-order amplitudes from the order spectrum in the pinion angle domain) and says how
much was used: segments, samples used / unused, the longest segment.

:meth:`LteEstimator.push_block` takes a block of consecutive samples (the block topic,
:mod:`gear_twin.io.sample_block`) vectorised, with the same rules; a block that is not
finite, not increasing or not later than the last sample goes through the per-sample
rules instead, so every sample is judged the same way on both paths.

Example
-------
>>> import numpy as np
>>> est = LteEstimator(teeth=(22, 59))
>>> phi1 = np.linspace(0.0, 4 * np.pi, 4001)          # two pinion revolutions
>>> delta = 2e-6 * np.sin(22 * phi1)                   # 2 µrad at the mesh order
>>> phi2 = phi1 * 22 / 59 + delta                      # gear angle giving that δ
>>> _ = est.push(np.arange(phi1.size) * 1e-3, phi1, phi2)
>>> s = est.summary()
>>> round(s.mesh_order_amplitudes_arcsec[0] / (2e-6 / ARCSEC), 3)
1.0
"""
from __future__ import annotations

import math
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.config.schema import Config
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.lte.angles import lte_from_angles
from gear_twin.core.lte.summary import REJECT_REASONS, LteSummary, summarize
from gear_twin.errors import GearTwinError
from gear_twin.units import ARCSEC, to_um

__all__ = ['GAP_FACTOR', 'GAP_WINDOW', 'REJECT_REASONS', 'LteEstimator', 'LteSummary',
           'summarize']

#: intervals whose median is the reference period of the gap count
GAP_WINDOW = 16
#: an interval this many reference periods long (or longer) holds missing samples
GAP_FACTOR = 1.5


class LteEstimator:
    """Eq. 36 on a stream of grating samples, with the summary of :class:`LteSummary`.

    Parameters
    ----------
    teeth : (z1, z2); i12 = z2 / z1 unless ``gear_ratio`` is given.
    gear_base_radius : r_b2 (m) for the µm values (0: those are NaN).
    max_samples : window bound; beyond it the oldest half is dropped (counted).
    mesh_harmonics : number of mesh-order harmonics in the summary.
    max_rate_hz : samples closer than 1 / max_rate_hz to the previous one are rejected
        (``absurd_rate``).
    """

    def __init__(self, teeth: Sequence[int] = (22, 59), *, gear_ratio: float | None = None,
                 gear_base_radius: float = 0.0, max_samples: int = 1 << 20,
                 mesh_harmonics: int = 5, max_rate_hz: float = 1e7) -> None:
        self.teeth = (int(teeth[0]), int(teeth[1]))
        if min(self.teeth) < 1:
            raise GearTwinError(f'teeth = {teeth!r}: must be >= 1')
        self.gear_ratio = float(gear_ratio) if gear_ratio else self.teeth[1] / self.teeth[0]
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise GearTwinError(f'gear_ratio = {gear_ratio!r}: must be a finite number > 0')
        self.gear_base_radius = float(gear_base_radius)
        self.max_samples = max(16, int(max_samples))
        self.mesh_harmonics = int(mesh_harmonics)
        if not (math.isfinite(max_rate_hz) and max_rate_hz > 0):
            raise GearTwinError(f'max_rate_hz = {max_rate_hz!r}: must be a finite number > 0')
        self.min_interval = 1.0 / float(max_rate_hz)
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self.reset()

    @classmethod
    def from_config(cls, cfg: Config, *, gear_ratio: float | None = None,
                    max_samples: int = 1 << 20, mesh_harmonics: int = 5,
                    max_rate_hz: float = 1e7) -> LteEstimator:
        """The estimator of the configured pair: teeth (z1, z2) and r_b2 from ``cfg``."""
        geo = GearGeometry.from_config(cfg)
        return cls(tuple(cfg.pair.teeth), gear_ratio=gear_ratio,
                   gear_base_radius=float(geo.base_radius[1]), max_samples=max_samples,
                   mesh_harmonics=mesh_harmonics, max_rate_hz=max_rate_hz)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start a new run: the next accepted sample becomes the reference. The rejection
        counts are kept (they count over the estimator's life)."""
        self.reference: tuple[float, float] | None = None
        self.last_stamp = -math.inf
        self.last_seq: int | None = None
        self._cap = 1024
        self._t = np.empty(self._cap)
        self._p1 = np.empty(self._cap)
        self._d = np.empty(self._cap)
        self._g = np.empty(self._cap)
        self._n = 0
        self._pending: list[tuple[float, float, float, float]] = []
        self.dropped = 0
        self.accepted = 0
        self.gaps = 0
        self.seq_gaps = 0
        self.segment = -1               # index of the current segment (-1: none yet)
        self._new_segment = True
        self._intervals: list[float] = []
        self._period = math.nan

    def _note_interval(self, dt: float) -> bool:
        """Gap count of one accepted interval (see the module docstring); True: a gap."""
        per = self._period
        if per > 0 and dt >= GAP_FACTOR * per:
            self.gaps += max(1, int(round(dt / per)) - 1)
            return True                 # a gap does not enter the reference period
        iv = self._intervals
        iv.append(dt)
        if len(iv) >= GAP_WINDOW:
            iv.sort()
            self._period = iv[len(iv) // 2]
            iv.clear()
        elif not per > 0 and len(iv) >= 3:
            self._period = sorted(iv)[len(iv) // 2]
        return False

    def _note_seq(self, seq: int) -> bool:
        """True when ``seq`` does not follow the previous sequence number."""
        last = self.last_seq
        self.last_seq = seq
        if last is None or seq == last + 1 or seq == last:
            return False                # (a number that stays is no sequence: ignored)
        if seq > last:
            self.seq_gaps += seq - last - 1
        return True

    def _append(self, t: np.ndarray, p1: np.ndarray, d: np.ndarray, g: np.ndarray) -> None:
        k = t.size
        half = self.max_samples // 2
        if self._n + k > self.max_samples:
            keep = max(0, min(self._n, half - k))
            drop = self._n - keep
            if drop:
                for arr in (self._t, self._p1, self._d, self._g):
                    arr[:keep] = arr[drop:self._n]
                self._n = keep
                self.dropped += drop
            if k > half:                # a huge chunk: keep its newest part only
                self.dropped += k - half
                t, p1, d, g = (x[-half:] for x in (t, p1, d, g))
                k = t.size
        if self._n + k > self._cap:
            cap = self._cap
            while self._n + k > cap:
                cap *= 2
            for name in ('_t', '_p1', '_d', '_g'):
                new = np.empty(cap)
                new[:self._n] = getattr(self, name)[:self._n]
                setattr(self, name, new)
            self._cap = cap
        sl = slice(self._n, self._n + k)
        self._t[sl], self._p1[sl], self._d[sl], self._g[sl] = t, p1, d, g
        self._n += k

    def push(self, stamp: Any, phi1: Any, phi2: Any, seq: Any = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """Add samples (scalars or equal-length arrays; stamps in s, angles in rad,
        ``seq`` DAQ sequence numbers or None), one at a time through :meth:`push_sample`.

        Returns ``(stamps, delta)`` of the accepted samples (δ in rad of the gear);
        rejected samples are counted in :attr:`rejected`.
        """
        t = np.atleast_1d(np.asarray(stamp, dtype=float))
        p1 = np.atleast_1d(np.asarray(phi1, dtype=float))
        p2 = np.atleast_1d(np.asarray(phi2, dtype=float))
        self._flush_pending()
        if not (t.shape == p1.shape == p2.shape) or t.ndim != 1:
            raise ValueError(f'stamp, phi1, phi2 must have one equal length, got '
                             f'{t.shape}, {p1.shape}, {p2.shape}')
        sq = None if seq is None else np.atleast_1d(np.asarray(seq, dtype=np.int64))
        keep = np.zeros(t.size, dtype=bool)
        out = np.empty(t.size)
        for k in range(t.size):
            d = self.push_sample(float(t[k]), float(p1[k]), float(p2[k]),
                                 None if sq is None else int(sq[k]))
            if d is not None:
                keep[k] = True
                out[k] = d
        self._flush_pending()
        return t[keep], out[keep]

    def push_sample(self, stamp: float, phi1: float, phi2: float,
                    seq: int | None = None) -> float | None:
        """One sample (s, rad, rad; ``seq`` its DAQ sequence number or None) without numpy
        overhead; returns δ (rad, from its segment's reference) or None if rejected."""
        if not (math.isfinite(stamp) and math.isfinite(phi1) and math.isfinite(phi2)):
            self.rejected['nonfinite'] += 1
            return None
        if stamp < 0:
            self.rejected['negative_stamp'] += 1
            return None
        last = self.last_stamp
        if stamp <= last:
            self.rejected['duplicate' if stamp == last else 'out_of_order'] += 1
            return None
        if stamp - last < self.min_interval:
            self.rejected['absurd_rate'] += 1
            return None
        gap = self._note_interval(stamp - last) if last > -math.inf else False
        if seq is not None and self._note_seq(seq):
            gap = True
        if gap or self._new_segment or self.reference is None:
            self.reference = (float(phi1), float(phi2))
            self.segment += 1
            self._new_segment = False
        d = lte_from_angles(float(phi1), float(phi2), self.gear_ratio, self.reference)
        self._pending.append((stamp, phi1, d, self.segment))
        if len(self._pending) >= 4096:
            self._flush_pending()
        self.last_stamp = stamp
        self.accepted += 1
        return d

    def push_block(self, stamp: Any, phi1: Any, phi2: Any, seq: Any = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """A block of consecutive samples, vectorised (see the module docstring); returns
        ``(stamps, delta)`` of the accepted samples like :meth:`push`."""
        t = np.asarray(stamp, dtype=float).reshape(-1)
        p1 = np.asarray(phi1, dtype=float).reshape(-1)
        p2 = np.asarray(phi2, dtype=float).reshape(-1)
        sq = None if seq is None else np.asarray(seq, dtype=np.int64).reshape(-1)
        n = t.size
        if not (p1.size == p2.size == n) or (sq is not None and sq.size != n):
            raise ValueError(f'stamp, phi1, phi2, seq must have one length, got {n}, '
                             f'{p1.size}, {p2.size}, {None if sq is None else sq.size}')
        if n == 0:
            return t, t.copy()
        dt = np.diff(t) if self.last_stamp == -math.inf else \
            np.diff(t, prepend=self.last_stamp)
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p1)) and
                np.all(np.isfinite(p2)) and t[0] >= 0 and
                (not dt.size or dt.min() >= self.min_interval)):
            return self.push(t, p1, p2, sq)         # the per-sample rules decide
        self._flush_pending()
        first = self.last_stamp > -math.inf     # does dt[0] lead into this block?
        brk = np.zeros(n, dtype=bool)
        per = self._period
        if not per > 0:
            body = dt[1:] if first else dt
            if body.size >= 3:
                per = float(np.median(body))
        if per > 0 and dt.size:
            gap = dt >= GAP_FACTOR * per
            self.gaps += int(np.maximum(1, np.rint(dt[gap] / per) - 1).sum())
            brk[(1 if not first else 0):][gap] = True
            steady = dt[~gap]
            if steady.size >= GAP_WINDOW or (not self._period > 0 and steady.size >= 3):
                self._period = float(np.median(steady))
        if sq is not None:
            prev = self.last_seq
            ds = np.diff(sq) if prev is None else np.diff(sq, prepend=prev)
            jump = (ds != 1) & (ds != 0)
            self.seq_gaps += int(ds[jump & (ds > 1)].sum() - (jump & (ds > 1)).sum())
            brk[(1 if prev is None else 0):][jump] = True
            self.last_seq = int(sq[-1])
        if self._new_segment or self.reference is None:
            brk[0] = True
            self._new_segment = False
        starts = np.flatnonzero(brk)
        seg = self.segment + np.cumsum(brk)
        if starts.size:
            owner = np.maximum.accumulate(np.where(brk, np.arange(n), -1))
            r1 = np.where(owner >= 0, p1[np.maximum(owner, 0)], 0.0)
            r2 = np.where(owner >= 0, p2[np.maximum(owner, 0)], 0.0)
            if owner[0] < 0:
                r1[owner < 0], r2[owner < 0] = self.reference
            self.reference = (float(p1[starts[-1]]), float(p2[starts[-1]]))
            self.segment = int(seg[-1])
            d = lte_from_angles(p1, p2, self.gear_ratio, (r1, r2))
        else:
            d = lte_from_angles(p1, p2, self.gear_ratio, self.reference)
        self._append(t, p1, d, seg.astype(float))
        self.last_stamp = float(t[-1])
        self.accepted += n
        return t, d

    def reject(self, reason: str, count: int = 1) -> None:
        """Count ``count`` samples the caller could not read (one of
        :data:`REJECT_REASONS`, e.g. ``unknown_names``, ``frame_id``): they never enter
        the state."""
        if reason not in self.rejected:
            raise ValueError(f'reject reason {reason!r}: not one of {REJECT_REASONS}')
        self.rejected[reason] += int(count)

    def point(self, delta: float) -> tuple[float, float, float]:
        """δ (rad of the gear) as published: (rad, arcsec, µm along the line of action,
        δ · r_b2)."""
        return delta, delta / ARCSEC, to_um(delta * self.gear_base_radius)

    def _flush_pending(self) -> None:
        if self._pending:
            arr = np.asarray(self._pending, dtype=float)
            self._pending = []
            self._append(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3])

    # ------------------------------------------------------------------ data
    @property
    def size(self) -> int:
        self._flush_pending()
        return self._n

    @property
    def stamps(self) -> np.ndarray:
        self._flush_pending()
        return self._t[:self._n].copy()

    @property
    def delta(self) -> np.ndarray:
        """δ (rad of the gear, from its segment's reference) of the samples in the window."""
        self._flush_pending()
        return self._d[:self._n].copy()

    @property
    def segments(self) -> np.ndarray:
        """The segment index of each sample in the window."""
        self._flush_pending()
        return self._g[:self._n].astype(np.int64)

    @property
    def pinion_angle(self) -> np.ndarray:
        """φ1 (rad) of the samples in the window (the summary takes each segment's
        rotation from its first sample)."""
        self._flush_pending()
        return self._p1[:self._n].copy()

    def summary(self) -> LteSummary:
        """The :class:`LteSummary` of the samples since the last :meth:`reset`."""
        self._flush_pending()
        n = self._n
        return summarize(self._t[:n], self._p1[:n], self._d[:n], self.teeth,
                         gear_ratio=self.gear_ratio, gear_base_radius=self.gear_base_radius,
                         mesh_harmonics=self.mesh_harmonics, rejected=dict(self.rejected),
                         dropped=self.dropped, gaps=self.gaps, segment=self._g[:n])
