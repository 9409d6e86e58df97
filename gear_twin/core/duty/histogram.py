"""Torque x speed histogram of a duty cycle and the Eq. 34 working conditions.

The drive time of a trace's operating points (:mod:`.vehicle`: pinion torque T_i > 0 and
speed n_i > 0, time share Δt_i) is binned on a regular grid of torque bins of width ΔT
(from 0) and speed bins of width Δn (from 0):

    h_jk = Σ_{i in bin jk} Δt_i / Σ_{i driving} Δt_i,       Σ_jk h_jk = 1

Braking samples (T < 0) load the coast flank and standstill samples load nothing: both
are left out of the map and reported as time shares. Every bin with h_jk ≥ ``min_weight``
becomes one working condition of the objective (Eq. 34): its torque and speed are the
time-weighted means of the samples in the bin (T̄_jk, n̄_jk), its weight h_jk renormalised
over the kept bins:

    f = Σ_jk w_jk X(T̄_jk, n̄_jk),   w_jk = h_jk / Σ_kept h                   (Eq. 34)

``kept_share`` = Σ_kept h says how much of the drive time the objective covers.

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.duty.trace import builtin_trace
>>> from gear_twin.core.duty.vehicle import operating_points
>>> cfg = load_config()
>>> m = duty_map(operating_points(cfg.vehicle, builtin_trace("wltp_class3b")),
...              cfg.duty_cycle.torque_bin_Nm, cfg.duty_cycle.speed_bin_rpm, 0.005)
>>> round(float(m.histogram.sum()), 12), round(sum(w for _, _, w in m.conditions), 12)
(1.0, 1.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_twin.core.duty.vehicle import OperatingPoints
from gear_twin.errors import GearTwinError

#: at most this many bins per axis
MAX_BINS = 1000


@dataclass(frozen=True)
class DutyMap:
    """The drive-time histogram ``histogram[j, k]`` over torque bin j x speed bin k and
    the working conditions (torque N·m, speed rpm, weight) of the kept bins."""

    torque_edges_Nm: np.ndarray
    speed_edges_rpm: np.ndarray
    histogram: np.ndarray
    mean_torque_Nm: np.ndarray      # per bin (NaN if empty)
    mean_speed_rpm: np.ndarray
    conditions: tuple[tuple[float, float, float], ...]
    kept_share: float
    min_weight: float
    time_share: dict
    drive_time_s: float

    @property
    def torque_centres_Nm(self) -> np.ndarray:
        e = self.torque_edges_Nm
        return 0.5 * (e[1:] + e[:-1])

    def weights(self) -> list[float]:
        return [w for _, _, w in self.conditions]

    def to_dict(self) -> dict:
        return {"torque_edges_Nm": self.torque_edges_Nm,
                "speed_edges_rpm": self.speed_edges_rpm,
                "histogram": self.histogram, "drive_time_s": self.drive_time_s,
                "min_weight": self.min_weight, "kept_share": self.kept_share,
                "time_share": dict(self.time_share),
                "conditions": [{"torque_Nm": T, "speed_rpm": n, "weight": w}
                               for T, n, w in self.conditions]}


def _edges(hi: float, width: float, what: str) -> np.ndarray:
    if not (math.isfinite(width) and width > 0):
        raise GearTwinError("must be a positive number", key=what, value=width)
    n = max(1, int(math.ceil(hi / width)))
    if hi >= n * width:            # a value exactly on the last edge
        n += 1
    if n > MAX_BINS:
        raise GearTwinError(f"gives {n} bins, at most {MAX_BINS}", key=what, value=width)
    return np.arange(n + 1) * width


def duty_map(op: OperatingPoints, torque_bin_Nm: float, speed_bin_rpm: float,
             min_weight: float = 0.0) -> DutyMap:
    """Histogram and working conditions of the operating points ``op``."""
    if not (math.isfinite(min_weight) and 0 <= min_weight < 1):
        raise GearTwinError("must be in [0, 1)", key="min_weight", value=min_weight)
    dt = op.dt_s
    T, n = op.torque_Nm, op.speed_rpm
    drive = (T > 0) & (n > 0)
    total = float(dt.sum())
    if not drive.any() or dt[drive].sum() <= 0:
        raise GearTwinError(f"speed trace {op.trace.name}: no driving sample (the vehicle "
                            f"never needs drive torque)")
    te = _edges(float(T[drive].max()), float(torque_bin_Nm), "torque_bin_Nm")
    se = _edges(float(n[drive].max()), float(speed_bin_rpm), "speed_bin_rpm")
    Td, nd, wd = T[drive], n[drive], dt[drive]
    drive_time = float(wd.sum())
    h, _, _ = np.histogram2d(Td, nd, bins=(te, se), weights=wd)
    hT, _, _ = np.histogram2d(Td, nd, bins=(te, se), weights=wd * Td)
    hn, _, _ = np.histogram2d(Td, nd, bins=(te, se), weights=wd * nd)
    with np.errstate(invalid="ignore", divide="ignore"):
        mT = np.where(h > 0, hT / h, np.nan)
        mn = np.where(h > 0, hn / h, np.nan)
    h = h / drive_time
    keep = np.argwhere((h > 0) & (h >= min_weight))
    if keep.size == 0:
        raise GearTwinError("no bin holds that share of the drive time (largest "
                            f"{h.max():.3g})", key="min_weight", value=min_weight)
    kept = float(sum(h[j, k] for j, k in keep))
    conds = tuple((float(mT[j, k]), float(mn[j, k]), float(h[j, k] / kept))
                  for j, k in keep)
    moving = op.trace.speed_m_s > 0
    share = {"driving": drive_time / total, "braking": float(dt[T < 0].sum()) / total,
             "standstill": float(dt[~moving].sum()) / total}
    return DutyMap(te, se, h, mT, mn, conds, kept, float(min_weight), share, drive_time)
