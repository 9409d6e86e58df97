"""Peak-to-peak of the LTE per complete cycle (mesh cycle, pinion or gear revolution): the
headline number, one implementation for the estimator node and the bag analysis.

Cycle k of a record with rotation θ (rad, from its first sample, increasing) holds the
samples with ``floor(θ / P + 1e-9) = k`` (P the cycle's angle: 2π/z1 for a mesh cycle,
2π for a pinion revolution, 2π·i12 for a gear revolution), and its peak-to-peak is
``max δ − min δ`` over those samples.

Completeness rule
    Each sample stands for the interval of one sample spacing h (the median of the θ
    steps) that follows it, so cycle k is *complete* when the record reaches within 1.5 h
    of its end:

        θ_last + 1.5 h ≥ (k + 1) P                   (k = 0 … n − 1 are used)

    A record of exactly n uniformly sampled cycles (θ = 0, h, …, nP − h) therefore has n
    complete cycles — its last sample lies one spacing before the next cycle's start; the
    extra half spacing absorbs the jitter of a measured encoder. The same convention
    ("the record stands for span + one spacing") is used by the order spectrum. The
    stricter rule ``θ_last ≥ (k + 1) P`` (an earlier copy in the bag analysis) dropped the
    last complete cycle of every such record, so the node and the analysis disagreed on
    the same samples. Cycles without a sample are skipped; a cycle holding one sample has a
    peak-to-peak of 0 (only below one sample per cycle, where the analysis warns anyway).

>>> import numpy as np
>>> theta = np.arange(40) * (2 * np.pi / 10)          # 4 revolutions, 10 samples each
>>> per_cycle_ptp(theta, np.sin(theta), 2 * np.pi).size
4
"""
from __future__ import annotations

import math

import numpy as np

#: slack on a cycle index (θ / P) so that a sample exactly on a cycle boundary starts it
INDEX_SLACK = 1e-9
#: a cycle is complete when the samples reach within this many spacings of its end
COMPLETE_SPACINGS = 1.5


def sample_spacing(theta: np.ndarray) -> float:
    """The median step of ``theta`` (0 for fewer than two samples)."""
    return float(np.median(np.diff(theta))) if theta.size > 1 else 0.0


def complete_cycles(theta: np.ndarray, period: float, spacing: float | None = None) -> int:
    """Number of complete cycles of angle ``period`` in ``theta`` (see the module rule)."""
    if not theta.size:
        return 0
    h = sample_spacing(theta) if spacing is None else spacing
    return int(math.floor((theta[-1] + COMPLETE_SPACINGS * h) / period + INDEX_SLACK))


def per_cycle_ptp(theta: np.ndarray, values: np.ndarray, period: float,
                  spacing: float | None = None) -> np.ndarray:
    """Peak-to-peak of ``values`` in each complete cycle of ``theta`` (rad from the first
    sample, ≥ 0) of angle ``period``, in cycle order; cycles without samples skipped.
    ``spacing`` defaults to :func:`sample_spacing` of ``theta``."""
    theta = np.asarray(theta, dtype=float)
    values = np.asarray(values, dtype=float)
    complete = complete_cycles(theta, period, spacing)
    if complete < 1 or not values.size:
        return np.zeros(0)
    index = np.floor(theta / period + INDEX_SLACK).astype(np.int64)
    mask = (index >= 0) & (index < complete)
    idx, val = index[mask], values[mask]
    if not idx.size:
        return np.zeros(0)
    if np.any(np.diff(idx) < 0):
        order = np.argsort(idx, kind='stable')
        idx, val = idx[order], val[order]
    starts = np.flatnonzero(np.concatenate(([True], np.diff(idx) != 0)))
    hi = np.maximum.reduceat(val, starts)
    lo = np.minimum.reduceat(val, starts)
    out = np.full(complete, np.nan)
    out[idx[starts]] = hi - lo
    return out[np.isfinite(out)]
