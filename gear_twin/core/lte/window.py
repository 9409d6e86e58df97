"""The LTE figures of one window of grating samples, as `gear-twin analyze` reports them.

From the two grating angles: δ by Eq. 36 (:func:`~gear_twin.core.lte.angles.lte_from_gratings`),
in arcsec of the gear and, with the gear base radius r_b2, in µm along the transverse line
of action (δ·r_b2). The headline ``ptp_arcsec`` is the mean over complete mesh cycles of the
per-cycle peak-to-peak — :func:`~gear_twin.core.lte.estimator.summarize`, the same function
the ``lte_estimator`` node's :class:`~gear_twin.core.lte.estimator.LteEstimator` reports —
and every per-cycle statistic uses :func:`~gear_twin.core.lte.cycles.per_cycle_ptp`. Orders
come from :mod:`gear_twin.core.lte.orders`.
"""
from __future__ import annotations

import math
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.config.checks import TEETH_RANGE
from gear_twin.core.lte.angles import lte_from_gratings
from gear_twin.core.lte.cycles import per_cycle_ptp
from gear_twin.core.lte.estimator import summarize
from gear_twin.core.lte.orders import (
    named_orders,
    order_amplitudes,
    pinion_order_spectrum,
    synchronous_average,
)
from gear_twin.errors import DataError
from gear_twin.units import ARCSEC, ARCSEC_PER_RAD, to_um

#: below this many samples per mesh cycle the per-cycle peak-to-peak is flagged unreliable
MIN_SAMPLES_PER_MESH = 6
#: the spectrum reported reaches this many mesh orders
SPECTRUM_MESH_ORDERS = 6
#: orders up to SPECTRUM_MESH_ORDERS · z1 within this slack are kept
ORDER_SLACK = 1e-9


def _stats(v: np.ndarray) -> dict | None:
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()),
            "std": float(v.std()), "n": int(v.size)}


def analyze_lte(t: np.ndarray, pinion: np.ndarray, gear: np.ndarray,
                teeth: Sequence[int], base_radius_gear: float | None = None,
                spectrum: bool = False, mesh_harmonics: int = 5) -> dict:
    """LTE figures of one window of grating samples (see the module docstring).

    All LTE values in arcsec of the gear; ``ptp_um`` along the transverse line of action
    (δ · r_b2) if ``base_radius_gear`` (m) is given. ``ptp_arcsec`` is the headline: the
    mean over complete mesh cycles of the per-cycle peak-to-peak.
    """
    with np.errstate(over="ignore", invalid="ignore"):   # damaged data: NaN, not noise
        return _analyze_lte(t, pinion, gear, teeth, base_radius_gear, spectrum,
                            mesh_harmonics)


def _analyze_lte(t, pinion, gear, teeth, base_radius_gear, spectrum, mesh_harmonics):
    z1, z2 = int(teeth[0]), int(teeth[1])
    lo, hi = TEETH_RANGE   # they size the per-mesh-cycle arrays: check before allocating
    if not (lo <= z1 <= hi and lo <= z2 <= hi):
        raise DataError(f"teeth = {z1} {z2}: tooth numbers must be in [{lo}, {hi}] (the "
                        f"bounds of gear_pair.teeth)")
    t = np.asarray(t, float)
    theta, delta = lte_from_gratings(np.asarray(pinion, float), np.asarray(gear, float),
                                     (z1, z2))
    x = delta * ARCSEC_PER_RAD
    summ = summarize(t, theta, delta, (z1, z2), gear_base_radius=base_radius_gear or 0.0,
                     mesh_harmonics=mesh_harmonics)
    mesh = 2 * math.pi / z1
    density = theta.size / (theta[-1] / mesh)
    sync = synchronous_average(theta, x, mesh)
    names = named_orders((z1, z2), mesh_harmonics)
    amp, ph = order_amplitudes(theta, x, [o for _n, o in names])

    def fin(v):
        return float(v) if v is not None and math.isfinite(v) else None

    # per-cycle ptp in rad, then in arcsec: the same arrays (and divisions) as summarize's
    per_mesh = per_cycle_ptp(theta, delta, mesh) / ARCSEC
    per_pinion_rev = per_cycle_ptp(theta, delta, 2 * math.pi) / ARCSEC
    per_gear_rev = per_cycle_ptp(theta, delta, 2 * math.pi * (z2 / z1)) / ARCSEC
    out: dict[str, Any] = {
        "samples": int(theta.size),
        "duration_s": float(t[-1] - t[0]),
        "samples_per_mesh_cycle": float(density),
        "mesh_cycles": float(theta[-1] / mesh),
        "pinion_revolutions": float(theta[-1] / (2 * math.pi)),
        "gear_revolutions": float(summ.gear_revolutions),
        "ptp_arcsec": fin(summ.ptp_per_mesh_arcsec),
        "ptp_mesh_cycle_arcsec": _stats(per_mesh),
        "ptp_sync_average_arcsec": float(np.ptp(sync)) if sync.size else None,
        "ptp_pinion_rev_arcsec": _stats(per_pinion_rev),
        "ptp_gear_rev_arcsec": _stats(per_gear_rev),
        "ptp_total_arcsec": fin(summ.ptp_arcsec),
        "mean_arcsec": fin(summ.mean_arcsec),
        "rms_ac_arcsec": float(np.std(x)),
        "mesh_order_amplitudes_fft_arcsec": [fin(a) for a in
                                             summ.mesh_order_amplitudes_arcsec],
        "orders": [{"name": n, "order_pinion": o, "order_gear": o * z2 / z1,
                    "amplitude_arcsec": float(a) if np.isfinite(a) else None,
                    "phase_deg": float(math.degrees(p)) if np.isfinite(p) else None}
                   for (n, o), a, p in zip(names, amp, ph)],
    }
    if density < MIN_SAMPLES_PER_MESH:
        out["warning"] = (f"only {density:.1f} samples per mesh cycle: per-cycle "
                          f"peak-to-peak values are unreliable")
    if base_radius_gear:
        f = to_um(base_radius_gear / ARCSEC_PER_RAD)
        out["ptp_um"] = fin(summ.ptp_per_mesh_um)
        out["ptp_sync_average_um"] = (out["ptp_sync_average_arcsec"] * f
                                      if out["ptp_sync_average_arcsec"] is not None else None)
    if spectrum:
        sp = pinion_order_spectrum(theta, x, (z1, z2))
        keep = sp.order <= SPECTRUM_MESH_ORDERS * z1 + ORDER_SLACK
        out["spectrum"] = {"orders_pinion": sp.order[keep].tolist(),
                           "amplitude_arcsec": sp.amplitude[keep].tolist(),
                           "periods": int(sp.periods), "period_rad": float(sp.period)}
    return out
