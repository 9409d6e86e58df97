"""Analysis of a recorded (twin) or imported (measured) bag: LTE, orders, RMS, segments.

Everything is computed from the topics of the bag contract (``docs/measured-data.md``,
README "ROS graph"), so a twin recording and a measured grating log imported with
``gear-twin import-csv`` are analysed by the same code:

* **LTE** from the gratings by Eq. 36 of the paper, δ = Δφ2 − Δφ1 / i12 (rad of the gear,
  reported in arcsec of the gear and in µm along the transverse line of action,
  δ·r_b2), with Δφ relative to the start of the analysed window and both angles taken
  positive in their direction of rotation (a logger that counts the gear negative gives
  the same δ); per window :func:`gear_twin.core.lte.window.analyze_lte`.
* **Peak-to-peak** per mesh cycle (the pinion turns 2π/z1 per cycle; complete cycles
  only, :func:`gear_twin.core.lte.cycles.per_cycle_ptp` — the same function as the
  ``lte_estimator`` node's), per pinion revolution, per gear revolution, of the whole
  window, and of the mesh-synchronous average.
* **Order spectrum** in orders of the pinion rotation (:mod:`gear_twin.core.lte.orders`).
* **RMS acceleration** (Eq. 35) of ``/rig/loa_accel`` over a whole number of mesh periods
  (:func:`gear_twin.analysis.rms.rms_over_mesh_periods`).
* **Run-up** (a bag with ``/rig/runup`` blocks): order tracking of ÿ and the LTE against
  speed and the core's amplitudes (:func:`gear_twin.analysis.order_tracking.analyze_runup`,
  key ``run_up``).
* **Segments**: plateaus of torque and speed in ``/rig/drive`` (and changes of the scheme
  named in the status topics); each is analysed after a settling fraction
  (:mod:`gear_twin.analysis.segments`).

The bag is read through the contract (:func:`gear_twin.io.bag.contract.read_bag_data`);
this module orchestrates: per segment it picks the windows and collects the figures.
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any
from collections.abc import Sequence

import numpy as np

from gear_twin.analysis.order_tracking import analyze_runup
from gear_twin.analysis.rms import rms_over_mesh_periods
from gear_twin.analysis.segments import (
    Segment,
    detect_segments,
    status_in,
    twin_windows,
    window_slice,
)
from gear_twin.config import load_config
from gear_twin.core import GearGeometry
from gear_twin.core.lte import analyze_lte, gap_free_runs
from gear_twin.errors import DataError, GearTwinError
from gear_twin.io import DRIVE, GRATINGS, LOA_ACCEL, RUNUP
from gear_twin.io.bag import BagData, Drive, Gratings, Series, read_bag_data

#: a twin window may start / end this close (s) outside its segment
WINDOW_SLACK_S = 1e-9


def _drop_nonfinite(data: BagData) -> tuple[BagData, list[str]]:
    """Samples with a non-finite stamp or value removed (gratings: either angle; drive:
    the speeds — a NaN torque means "not logged" and stays; LOA acceleration), with one
    warning per topic naming how many were dropped."""

    notes: list[str] = []
    ch: dict[str, Any] = {}
    g = data.gratings
    if g is not None:
        ok = np.isfinite(g.t) & np.isfinite(g.pinion) & np.isfinite(g.gear)
        if not ok.all():
            notes.append(f"{GRATINGS}: {int((~ok).sum())} of {ok.size} samples with a "
                         f"non-finite (NaN / inf) stamp or angle dropped")
            ch["gratings"] = Gratings(g.t[ok], g.pinion[ok], g.gear[ok])
    d = data.drive
    if d is not None:
        ok = np.isfinite(d.t) & np.isfinite(d.speed_in)
        if not ok.all():
            notes.append(f"{DRIVE}: {int((~ok).sum())} of {ok.size} samples with a "
                         f"non-finite stamp or speed dropped")
            ch["drive"] = Drive(d.t[ok], d.speed_in[ok], d.speed_out[ok], d.torque_in[ok],
                                d.torque_out[ok])
    a = data.loa_accel
    if a is not None:
        ok = np.isfinite(a.t) & np.isfinite(a.values)
        if not ok.all():
            notes.append(f"{LOA_ACCEL}: {int((~ok).sum())} of {ok.size} samples with a "
                         f"non-finite stamp or value dropped")
            ch["loa_accel"] = Series(a.t[ok], a.values[ok])
    if ch:
        for k, v in list(ch.items()):
            if v.t.size == 0:
                ch[k] = None
        data = replace(data, **ch)
    return data, notes



def analyze_bag(path: str | Path | BagData, *, teeth: Sequence[int] | None = None,
                base_radius_gear: float | None = None, settle: float = 0.1,
                spectrum: bool = False, segments: bool = True,
                min_mesh_cycles: float = 5.0, recover: bool = False,
                joints: Sequence[str] | None = None, cfg=None) -> dict:
    """Analyse a bag per drive segment (see the module docstring).

    ``teeth`` (z1, z2) default to the bag's ``gear_twin.teeth`` metadata, else the
    embedded default config; ``settle`` is the leading fraction of each segment skipped
    (transient after a load or speed step; the twin's own windows from
    ``/optimizer/status`` are used instead where the bag has them); ``recover`` reads a
    truncated bag's complete chunks (see :func:`read_bag`); ``joints`` the (pinion, gear)
    joint names of the gratings (default: the recorder's ``gear_twin.joint_names``
    metadata, else the twin's; a plain ``ros2 bag record`` of a rig needs them); ``cfg``
    the config whose model a run-up is compared with (default: the embedded one; a run
    with ``dynamics.model: shafts`` needs its config). Samples with a non-finite
    stamp or value are dropped with a warning.

    Raises
    ------
    DataError : unreadable bag, no analysable topic, inconsistent data.
    """
    if not (0.0 <= settle < 1.0):
        raise GearTwinError(f"settle fraction {settle!r}: must be in [0, 1)")
    data = path if isinstance(path, BagData) else read_bag_data(path, recover=recover,
                                                                joints=joints)
    data, dropped = _drop_nonfinite(data)
    if teeth is None:
        teeth = data.teeth
    if teeth is None or base_radius_gear is None:
        geo = GearGeometry.from_config(load_config())
        if teeth is None:
            teeth = geo.teeth
        if base_radius_gear is None and tuple(teeth) == tuple(geo.teeth):
            base_radius_gear = geo.base_radius[1]
    z1, z2 = int(teeth[0]), int(teeth[1])
    ranges = [s.t[[0, -1]] for s in (data.gratings, data.loa_accel) if s is not None]
    if data.drive is not None:
        ranges.append(data.drive.t[[0, -1]])
    if not ranges:
        raise DataError(f"bag {data.path!r} has none of {GRATINGS}, {LOA_ACCEL}, {DRIVE}: "
                        f"nothing to analyse (topics: {', '.join(sorted(data.counts))})")
    t_range = (min(float(r[0]) for r in ranges), max(float(r[1]) for r in ranges))
    if segments:
        segs = detect_segments(data.drive, t_range, data.status,
                               min_mesh_cycles=min_mesh_cycles, z1=z1)
    else:
        segs = []
    if not segs:
        sp = float(np.median(np.abs(data.drive.speed_in))) if data.drive is not None \
            else float("nan")
        segs = [Segment(0, t_range[0], t_range[1], None, None, sp)]
    warnings: list[str] = list(data.warnings) + dropped
    mixed = (data.custom or {}).get("gear_twin.mixed_sources")
    if mixed:       # the recorder saw more than one publisher of a sample topic
        warnings.append(f"the recording mixes sources (more than one publisher of a sample "
                        f"topic): {mixed}; the LTE may combine two streams")
    results = []
    windows = twin_windows(data.status)
    for seg in segs:
        last = seg is segs[-1]
        a0 = seg.t_start + settle * seg.duration
        win = next((w for w in windows if seg.t_start - WINDOW_SLACK_S <= w["window_start_s"]
                    and w["window_end_s"] <= seg.t_end + WINDOW_SLACK_S), None)
        row: dict[str, Any] = {
            "index": seg.index, "t_start_s": seg.t_start, "t_end_s": seg.t_end,
            "analysed_from_s": a0, "end_inclusive": last, "torque_Nm": seg.torque_Nm,
            "brake_torque_Nm": seg.brake_torque_Nm,
            "speed_rpm": seg.speed_rpm if math.isfinite(seg.speed_rad_s) else None,
            "scheme": seg.scheme, "lte": None, "rms_accel_m_s2": None}
        if win is not None:
            row["window_source"] = "/optimizer/status"
            row["twin"] = {k: win[k] for k in ("rms_accel_m_s2", "rms_accel_hb_m_s2",
                                               "lte_ptp_per_mesh_arcsec",
                                               "lte_ptp_quasistatic_arcsec")
                           if k in win}
        else:
            row["window_source"] = f"settle fraction {settle:g}"
        if data.gratings is not None:
            if win is not None and "lte_t_start" in win:
                # the twin's LTE window (the estimator's reset to its end)
                sl = window_slice(data.gratings.t, win["lte_t_start"], win["lte_t_end"], True)
                row["analysed_from_s"], row["lte_window_s"] = \
                    win["lte_t_start"], [win["lte_t_start"], win["lte_t_end"]]
            else:
                sl = window_slice(data.gratings.t, a0, seg.t_end, last)
            g = data.gratings
            runs = gap_free_runs(g.t[sl], None if g.seq is None else g.seq[sl],
                                 angles=(g.pinion[sl], g.gear[sl]))
            if len(runs) > 1:     # never an LTE across a gap: the longest stretch only
                a, b = max(runs, key=lambda r: r[1] - r[0])
                warnings.append(f"segment {seg.index}: {len(runs) - 1} gaps in the "
                                f"gratings across which the angles do not continue (or "
                                f"the sequence breaks); the LTE is of the longest "
                                f"gap-free stretch "
                                f"({b - a} of {sl.stop - sl.start} samples, "
                                f"{g.t[sl.start + a]:.6g}-{g.t[sl.start + b - 1]:.6g} s)")
                row["lte_gaps"] = len(runs) - 1
                sl = slice(sl.start + a, sl.start + b)
            if sl.stop - sl.start >= 4:
                try:
                    row["lte"] = analyze_lte(g.t[sl], g.pinion[sl], g.gear[sl], (z1, z2),
                                             base_radius_gear, spectrum=spectrum)
                except DataError as exc:
                    warnings.append(f"segment {seg.index}: LTE not analysed: {exc}")
                except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                    # garbage samples (a damaged bag): say so, keep the rest
                    warnings.append(f"segment {seg.index}: LTE not analysed: the grating "
                                    f"samples are not a usable record "
                                    f"({type(exc).__name__}: {exc})")
        if data.lte is not None:
            sl = window_slice(data.lte.t, a0, seg.t_end, last)
            if sl.stop - sl.start >= 2:
                y = data.lte.values[sl, 1]
                row["estimator_lte_ptp_total_arcsec"] = float(np.ptp(y))
        if data.loa_accel is not None:
            if win is not None:
                # the twin's collection window: whole mesh periods after settling
                sl = window_slice(data.loa_accel.t, win["window_start_s"], win["window_end_s"])
                row["accel_window_s"] = [win["window_start_s"], win["window_end_s"]]
            else:
                sl = window_slice(data.loa_accel.t, a0, seg.t_end, last)
            speed = seg.speed_rad_s
            if not math.isfinite(speed) and row["lte"] is not None:
                speed = 2 * math.pi * row["lte"]["pinion_revolutions"] / row["lte"]["duration_s"]
            r = rms_over_mesh_periods(data.loa_accel.t[sl], data.loa_accel.values[sl],
                                      speed, z1)
            if r is not None:
                row["rms_accel_m_s2"] = r["rms"]
                row["accel"] = r
        st = status_in(data.status, seg.t_start, math.inf if last else seg.t_end)
        if st:
            row["status"] = st
        results.append(row)
    out = {"bag": data.path, "topics": dict(data.counts), "teeth": [z1, z2],
           "gear_ratio": z2 / z1, "t_start_s": t_range[0], "t_end_s": t_range[1],
           "settle_fraction": settle, "segments": results, "warnings": warnings}
    if RUNUP in data.counts:                       # a run-up: order tracking
        out["run_up"] = analyze_runup(data.path, recover=recover, cfg=cfg).to_dict()
    return out
