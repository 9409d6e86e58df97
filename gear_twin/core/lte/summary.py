"""The LTE summary of a record, computed per gap-free segment.

A record of grating samples may hold gaps (lines a DAQ or a best-effort transport lost).
Across a gap the angles cannot be trusted to continue: a counter unwrapped over a gap
longer than half a revolution skips whole revolutions, so a δ referred to the start of
the record would jump by a multiple of 2π/i12. The record is therefore cut at every gap
into *segments* (the caller gives the segment of each sample: the streaming estimator
starts one at every gap in the stamps or the DAQ sequence numbers); each segment has its
own reference (Eq. 36 restarts there) and its own mesh-cycle and revolution counting.

Used / rejected
    A segment is *used* when it holds at least one complete mesh cycle (the rule of
    :func:`~gear_twin.core.lte.cycles.per_cycle_ptp`); a shorter one cannot give a
    per-mesh-cycle peak-to-peak and is *rejected* (its samples counted in
    ``samples_unused``, never in a figure). The figures over used segments:

    * per-cycle peak-to-peak (mesh, gear revolution): the complete cycles of every used
      segment, pooled;
    * ``ptp_arcsec``: the largest peak-to-peak of δ within one used segment; ``mean``
      over the used samples;
    * mesh-order amplitudes: the order spectrum of each used segment (over whole pinion
      revolutions when the segment covers one, else whole mesh cycles), averaged with the
      segment's pinion rotation as weight;
    * ``segments``, ``segments_used``, ``samples_used``, ``longest_segment_samples``.

A record without gaps is one segment, and every figure is what the record gives as a
whole (the bag analysis calls this function on one window that way).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.core.lte.cycles import per_cycle_ptp, sample_spacing
from gear_twin.core.lte.joints import NAME_REASONS
from gear_twin.core.lte.orders import order_spectrum
from gear_twin.units import ARCSEC, to_um

#: reasons a sample is rejected (the first three from the values and stamps, then the
#: stamp checks, then what a node could not read: joint names, frame, message layout)
REJECT_REASONS = ('nonfinite', 'out_of_order', 'duplicate', 'negative_stamp',
                  'absurd_rate') + NAME_REASONS + ('frame_id',)
#: a record this close (relative) to a whole pinion revolution is analysed per revolution
REVOLUTION_SLACK = 1e-6


@dataclass(frozen=True)
class LteSummary:
    """Summary of the LTE over the samples since the last reset. Angles in arcsec of the
    gear (δ), the µm values along the transverse line of action (δ · r_b2)."""

    samples: int                        # accepted samples in the window
    t_start: float                      # s (stamp of the first sample)
    t_end: float                        # s
    pinion_revolutions: float           # over the used segments
    gear_revolutions: float
    mesh_cycles: int                    # complete mesh cycles analysed
    mean_arcsec: float
    ptp_arcsec: float                   # largest within one used segment
    ptp_per_mesh_arcsec: float          # mean over complete mesh cycles
    ptp_per_mesh_max_arcsec: float
    ptp_per_mesh_min_arcsec: float
    ptp_per_rev_arcsec: float           # mean over complete gear revolutions (NaN: none)
    ptp_per_mesh_um: float
    mesh_orders: tuple[float, ...]      # orders per pinion revolution (h · z1)
    mesh_order_amplitudes_arcsec: tuple[float, ...]
    rejected: dict[str, int] = field(default_factory=dict)
    dropped: int = 0                    # oldest samples dropped by the window bound
    gaps: int = 0                       # missing sample periods
    segments: int = 0                   # gap-free segments in the window
    segments_used: int = 0              # of those, with >= 1 complete mesh cycle
    samples_used: int = 0               # samples of the used segments
    samples_unused: int = 0             # samples of segments too short to use
    longest_segment_samples: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def key_values(self) -> list[tuple[str, str]]:
        """Flat (key, value) strings for a diagnostic_msgs/KeyValue list."""
        out: list[tuple[str, str]] = []
        for k, v in self.to_dict().items():
            if k == 'mesh_orders':
                continue
            if k == 'mesh_order_amplitudes_arcsec':
                for o, amp in zip(self.mesh_orders, v):
                    out.append((f'mesh_order_{o:g}_amplitude_arcsec', f'{amp:.9g}'))
            elif k == 'rejected':
                for reason in REJECT_REASONS:
                    out.append((f'rejected_{reason}', str(int(v.get(reason, 0)))))
            elif isinstance(v, float):
                out.append((k, f'{v:.9g}'))
            else:
                out.append((k, str(v)))
        return out


def _bounds(segment: np.ndarray | None, n: int) -> list[tuple[int, int]]:
    """[start, end) index ranges of the runs of equal ``segment`` values."""
    if segment is None or n == 0:
        return [(0, n)] if n else []
    cut = np.flatnonzero(np.diff(segment) != 0) + 1
    edges = np.concatenate(([0], cut, [n]))
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def summarize(stamps: Any, pinion_angle: Any, delta: Any, teeth: Sequence[int], *,
              gear_ratio: float | None = None, gear_base_radius: float = 0.0,
              mesh_harmonics: int = 5, rejected: dict[str, int] | None = None,
              dropped: int = 0, gaps: int = 0, segment: Any = None) -> LteSummary:
    """Summary of an LTE record: ``pinion_angle`` Δφ1 (rad), ``delta`` δ (rad of the gear,
    referred to its segment's first sample), ``segment`` the segment of each sample
    (equal values in runs; ``None``: one segment). Within a segment, mesh cycle m holds
    the samples with ``floor(z1 Δφ1 / 2π) = m`` (Δφ1 taken from the segment's first
    sample), gear revolution r those with ``floor(Δφ1 / (2π i12)) = r``; only complete
    ones are used (the rule of :func:`~gear_twin.core.lte.cycles.per_cycle_ptp`, which
    ``gear-twin analyze`` uses too). Samples with a NaN / inf stamp, angle or δ are
    dropped and added to ``rejected['nonfinite']``."""
    z1, z2 = int(teeth[0]), int(teeth[1])
    i12 = float(gear_ratio) if gear_ratio else z2 / z1
    t = np.asarray(stamps, dtype=float)
    p1 = np.asarray(pinion_angle, dtype=float)
    d = np.asarray(delta, dtype=float)
    seg = None if segment is None else np.asarray(segment)
    rejected = dict(rejected or {})
    finite = np.isfinite(t) & np.isfinite(p1) & np.isfinite(d)
    if not finite.all():        # a record with NaN / inf samples: drop them, count them
        rejected['nonfinite'] = rejected.get('nonfinite', 0) + int((~finite).sum())
        t, p1, d = t[finite], p1[finite], d[finite]
        seg = None if seg is None else seg[finite]
    nan = math.nan
    orders = tuple(float(h * z1) for h in range(1, mesh_harmonics + 1))
    bounds = _bounds(seg, d.size)
    mesh_parts, rev_parts, used = [], [], []
    spans, amp_rows = [], []
    for a, b in bounds:
        rel = np.abs(p1[a:b] - p1[a])
        spacing = sample_spacing(rel)
        mesh_ptp = per_cycle_ptp(rel, d[a:b], 2 * math.pi / z1, spacing)
        if not mesh_ptp.size:
            continue
        used.append((a, b))
        mesh_parts.append(mesh_ptp)
        rev_parts.append(per_cycle_ptp(rel, d[a:b], 2 * math.pi * i12, spacing))
        whole_rev = rel[-1] + spacing >= 2 * math.pi * (1 - REVOLUTION_SLACK)
        spec = order_spectrum(rel, d[a:b] / ARCSEC,
                              period=2 * math.pi if whole_rev else 2 * math.pi / z1)
        spans.append(float(rel[-1]))
        amp_rows.append([spec.at(o) for o in orders])
    n_used = sum(b - a for a, b in used)
    counts = dict(segments=len(bounds), segments_used=len(used), samples_used=n_used,
                  samples_unused=int(d.size) - n_used,
                  longest_segment_samples=max((b - a for a, b in bounds), default=0))
    if not used:
        return LteSummary(int(d.size), float(t[0]) if t.size else nan,
                          float(t[-1]) if t.size else nan, 0.0, 0.0, 0, nan, nan, nan,
                          nan, nan, nan, nan, orders, tuple(nan for _ in orders), rejected,
                          int(dropped), int(gaps), **counts)
    mesh_ptp = np.concatenate(mesh_parts)
    rev_ptp = np.concatenate(rev_parts)
    d_used = np.concatenate([d[a:b] for a, b in used])
    span = float(sum(spans))
    w = np.asarray(spans) / span if span > 0 else np.full(len(spans), 1.0 / len(spans))
    amps = tuple(float(x) for x in w @ np.asarray(amp_rows, dtype=float))
    ptp_mesh = float(np.mean(mesh_ptp))
    return LteSummary(
        samples=int(d.size), t_start=float(t[0]), t_end=float(t[-1]),
        pinion_revolutions=span / (2 * math.pi),
        gear_revolutions=span / (2 * math.pi * i12),
        mesh_cycles=int(mesh_ptp.size),
        mean_arcsec=float(np.mean(d_used / ARCSEC)),
        ptp_arcsec=max(float(np.ptp(d[a:b] / ARCSEC)) for a, b in used),
        ptp_per_mesh_arcsec=ptp_mesh / ARCSEC,
        ptp_per_mesh_max_arcsec=float(np.max(mesh_ptp)) / ARCSEC,
        ptp_per_mesh_min_arcsec=float(np.min(mesh_ptp)) / ARCSEC,
        ptp_per_rev_arcsec=float(np.mean(rev_ptp)) / ARCSEC if rev_ptp.size else nan,
        ptp_per_mesh_um=to_um(ptp_mesh * gear_base_radius) if gear_base_radius else nan,
        mesh_orders=orders,
        mesh_order_amplitudes_arcsec=amps,
        rejected=rejected, dropped=int(dropped), gaps=int(gaps), **counts)


def gap_free_runs(stamps: Any, sequence: Any = None, gap_factor: float = 1.5,
                  angles: Sequence[Any] = (), slack_rev: float = 0.25
                  ) -> list[tuple[int, int]]:
    """[start, end) index ranges of a record's stretches that may be analysed as one: a
    gap is an interval of at least ``gap_factor`` × the median interval, or a sequence
    number that does not follow the previous one by 1 (one that stays the same is no
    sequence number). With ``angles`` (the shafts' angles, rad) a gap in the stamps cuts
    the record only when an angle does not continue across it: its step differs from the
    rate before the gap times the gap by more than ``slack_rev`` revolutions (a counter
    unwrapped across the loss skipped whole revolutions, or the speed changed too much to
    tell); a few missing lines of a steady shaft do not cut.

    >>> gap_free_runs([0.0, 0.1, 0.2, 0.5, 0.6, 0.7])
    [(0, 3), (3, 6)]
    >>> gap_free_runs([0.0, 0.1, 0.2, 0.3], sequence=[0, 1, 5, 6])
    [(0, 2), (2, 4)]
    >>> a = [0.0, 1.0, 2.0, 5.0, 6.0, 7.0]               # 1 rad per 0.1 s, continues
    >>> gap_free_runs([0.0, 0.1, 0.2, 0.5, 0.6, 0.7], angles=[a])
    [(0, 6)]
    >>> b = a[:3] + [x + 6.2832 for x in a[3:]]          # one revolution skipped
    >>> gap_free_runs([0.0, 0.1, 0.2, 0.5, 0.6, 0.7], angles=[b])
    [(0, 3), (3, 6)]
    """
    t = np.asarray(stamps, dtype=float)
    if t.size < 2:
        return [(0, int(t.size))] if t.size else []
    dt = np.diff(t)
    brk = dt >= gap_factor * float(np.median(dt))
    if len(angles):                     # cut only where an angle does not continue
        qs = [np.asarray(q, dtype=float) for q in angles]
        for k in np.flatnonzero(brk):
            lo = max(0, k - 8)
            brk[k] = k == lo or any(
                not abs(q[k + 1] - q[k] - (q[k] - q[lo]) / (t[k] - t[lo]) * dt[k])
                <= slack_rev * 2 * math.pi for q in qs)
    if sequence is not None:
        ds = np.diff(np.asarray(sequence, dtype=np.int64))
        brk |= (ds != 1) & (ds != 0)    # a number that stays is no sequence number
    return _bounds(np.concatenate(([0], np.cumsum(brk))), int(t.size))
