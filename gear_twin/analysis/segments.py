"""Segments of a bag: the plateaus of the drive, and the time windows analysed in each.

A test rig run is a sequence of operating points (load, speed, modification scheme); the
analysis takes each plateau of ``/rig/drive`` apart (:func:`detect_segments`: torque within
max(2 N·m, 2 %) and speed within max(0.02 rad/s, 2 %) of the plateau's running mean, split
also where the scheme named in the status topics changes; plateaus shorter than 5 mesh
cycles are ramps and dropped). Within a segment the analysed window is half-open,
``t0 <= t < t1`` (:func:`window_slice`), closed for the last segment; where the twin's
optimizer published its own windows (``/optimizer/status``: ``window_start_s`` /
``window_end_s``, ``lte_t_start`` / ``lte_t_end``) those are used (:func:`twin_windows`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np

from gear_twin.io import OPTIMIZER_STATUS
from gear_twin.io.bag import Drive, StatusMessage
from gear_twin.units import rad_s_to_rpm

#: a scheme change this close (s) before a drive sample applies to it
LABEL_SLACK_S = 1e-12


@dataclass(frozen=True)
class Segment:
    """A plateau of the drive: constant torque, speed (and scheme) from t_start to t_end."""

    index: int
    t_start: float
    t_end: float
    torque_Nm: float | None       # median drive torque (None: not logged)
    brake_torque_Nm: float | None
    speed_rad_s: float            # median pinion speed
    scheme: str | None = None

    @property
    def speed_rpm(self) -> float:
        return rad_s_to_rpm(self.speed_rad_s)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


def label_timeline(status: Sequence[StatusMessage],
                    keys=("scheme", "modification")) -> list[tuple[float, str]]:
    """(time, scheme name) at each change of the scheme named in any status message."""
    out: list[tuple[float, str]] = []
    for m in status:
        for _name, kv in m.statuses:
            for k in keys:
                if k in kv and kv[k]:
                    if not out or out[-1][1] != kv[k]:
                        out.append((m.t, kv[k]))
                    break
    return out


def detect_segments(drive: Drive | None, t_range: tuple[float, float],
                    status: Sequence[StatusMessage] = (), *, torque_tol: float = 2.0,
                    torque_rel: float = 0.02, speed_rel: float = 0.02,
                    speed_tol: float = 0.02, min_duration: float = 0.0,
                    min_mesh_cycles: float = 5.0, z1: int = 22) -> list[Segment]:
    """Plateaus of the drive topic (torque within max(torque_tol N·m, torque_rel) and
    speed within max(speed_tol rad/s, speed_rel) of the plateau's running mean), split
    also where the scheme named in the status topics changes. Plateaus shorter than
    ``min_duration`` s or than ``min_mesh_cycles`` mesh cycles are ramps and dropped.
    Without a drive topic, the whole ``t_range`` is one segment.
    """
    labels = label_timeline(status)

    def label_at(t: float) -> str | None:
        cur = None
        for tl, name in labels:
            if tl <= t + LABEL_SLACK_S:
                cur = name
            else:
                break
        return cur

    if drive is None or drive.t.size < 2:
        return [Segment(0, t_range[0], t_range[1], None, None, float("nan"),
                        label_at(t_range[0]))]
    t = drive.t
    tq = drive.torque_in
    w = np.abs(drive.speed_in)
    has_tq = bool(np.all(np.isfinite(tq)))
    bounds = [0]
    n = t.size
    s_tq = s_w = 0.0
    cnt = 0
    label_times = [tl for tl, _ in labels]
    li = 0
    for i in range(n):
        split = False
        while li < len(label_times) and label_times[li] <= t[i]:
            # a change of the scheme splits; the first label only names the scheme
            if li > 0 and i > bounds[-1]:
                split = True
            li += 1
        if cnt:
            mt, mw = s_tq / cnt, s_w / cnt
            if has_tq and abs(tq[i] - mt) > max(torque_tol, torque_rel * abs(mt)):
                split = True
            if abs(w[i] - mw) > max(speed_tol, speed_rel * abs(mw)):
                split = True
        if split:
            bounds.append(i)
            s_tq = s_w = 0.0
            cnt = 0
        s_tq += tq[i] if has_tq else 0.0
        s_w += w[i]
        cnt += 1
    bounds.append(n)
    segs: list[Segment] = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        t0 = t[a]
        t1 = t[b] if b < n else max(t[-1], t_range[1])
        sp = float(np.median(w[a:b]))
        dur = t1 - t0
        cycles = dur * sp * z1 / (2 * math.pi)
        if dur < min_duration or cycles < min_mesh_cycles or b - a < 2:
            continue
        brake = drive.torque_out[a:b]
        segs.append(Segment(len(segs), float(t0), float(t1),
                            float(np.median(tq[a:b])) if has_tq else None,
                            float(np.median(brake)) if np.all(np.isfinite(brake)) else None,
                            sp, label_at(0.5 * (t0 + t1))))
    return segs


# --------------------------------------------------------------------------- whole bag
def twin_windows(status: Sequence[StatusMessage]) -> list[dict]:
    """The optimizer's per-row windows (``window_start_s`` / ``window_end_s`` of the RMS
    collection, ``lte_t_start`` / ``lte_t_end`` of the LTE) with its numbers, as floats."""
    out = []
    for m in status:
        if m.topic != OPTIMIZER_STATUS:
            continue
        for _name, kv in m.statuses:
            if "window_start_s" in kv and "window_end_s" in kv:
                w: dict[str, Any] = {}
                for k, v in kv.items():
                    try:
                        w[k] = float(v)
                    except (TypeError, ValueError):
                        w[k] = v
                if isinstance(w["window_start_s"], float) and \
                        isinstance(w["window_end_s"], float):
                    out.append(w)
    return out


def segment_slice(t: np.ndarray, row: Mapping[str, Any]) -> slice:
    """The samples (of stamps ``t``) that :func:`analyze_bag` analysed for a segment row."""
    if row.get("lte_window_s"):
        return window_slice(t, row["lte_window_s"][0], row["lte_window_s"][1], True)
    return window_slice(t, row["analysed_from_s"], row["t_end_s"], bool(row.get("end_inclusive")))


def window_slice(t: np.ndarray, t0: float, t1: float, closed: bool = False) -> slice:
    """Samples with t0 <= t < t1 (t <= t1 if ``closed``: the last segment)."""
    i0 = int(np.searchsorted(t, t0, side="left"))
    i1 = int(np.searchsorted(t, t1, side="right" if closed else "left"))
    return slice(i0, i1)


def status_in(status: Sequence[StatusMessage], t0: float, t1: float) -> dict:
    """The last key/values of each (topic, status name) published in [t0, t1)."""
    out: dict[str, dict] = {}
    for m in status:
        if t0 <= m.t < t1:
            for name, kv in m.statuses:
                out[f"{m.topic}:{name}"] = dict(kv)
    return out
