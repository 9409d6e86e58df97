"""RMS of the line-of-action acceleration over whole mesh periods (paper Eq. 35).

    a_RMS = sqrt( (1/N) Σ a_i² )  over the samples of the last n whole mesh periods,
    T_mesh = 2π / (z1 ω1)

The window is half-open, (t_end − n T_mesh, t_end], so that uniform samples of a periodic
signal are counted once per period.

>>> import numpy as np
>>> t = np.arange(2200) * 1e-5
>>> a = np.sqrt(2) * np.sin(2 * np.pi * 1000 * t)     # 1 kHz: 22 teeth at 2727 rpm
>>> round(rms_over_mesh_periods(t, a, 2 * np.pi * 1000 / 22, 22)["rms"], 6)
1.0
"""
from __future__ import annotations

import math

import numpy as np

#: slack on the number of whole mesh periods in the window
PERIOD_SLACK = 1e-9


def rms_over_mesh_periods(t: np.ndarray, a: np.ndarray, speed_rad_s: float,
                          z1: int) -> dict | None:
    """Eq. 35: RMS of ``a`` over the last whole number of mesh periods in the window."""
    if t.size < 4 or not (speed_rad_s > 0) or not math.isfinite(speed_rad_s):
        return None
    period = 2 * math.pi / (z1 * speed_rad_s)
    span = t[-1] - t[0]
    n = math.floor(span / period + PERIOD_SLACK)
    if n >= 1:
        # half-open window of exactly n periods: (t_end - n P, t_end], so that uniform
        # samples of a periodic signal are counted once per period
        dt = float(np.median(np.diff(t)))
        keep = t > t[-1] - n * period + 0.5 * dt
        t, a = t[keep], a[keep]
    with np.errstate(over="ignore", invalid="ignore"):
        return {"rms": float(np.sqrt(np.mean(a * a))), "mean": float(np.mean(a)),
                "ptp": float(np.ptp(a)), "samples": int(a.size), "mesh_periods": int(n)}
