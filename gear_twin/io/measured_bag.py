"""A measured grating log as a bag with the twin's topics, and a bag back as the CSV log.

:func:`write_bag` writes a :class:`~gear_twin.io.csv_import.MeasuredLog` as a rosbag2
directory with MCAP storage carrying the twin's ``/clock``, ``/rig/gratings`` and
``/rig/drive`` (the speeds, where the log has none, from the angles:
:func:`smoothed_speed`, the slope of a least-squares line over a centred window), so that
``gear-twin analyze`` and ``gear-twin compare`` treat measured and simulated runs alike.
:func:`export_csv` goes the other way: a recorded bag's gratings and drive as the CSV
format of ``docs/measured-data.md`` (angles in rad, torque in N·m, speed in rad/s).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gear_twin.units import rad_s_to_rpm
from gear_twin.errors import DataError, GearTwinError
from gear_twin.io.bag.contract import read_bag_data
from gear_twin.io.bag.bulk import bulk_items, write_log
from gear_twin.io.bag.cdr_encode import clock_payloads, joint_state_payloads
from gear_twin.io.bag.ownership import check_file_output, write_atomically
from gear_twin.io.bag.writer import BagWriter
from gear_twin.io.csv_import import MeasuredLog
from gear_twin.limits import DEFAULT_DRIVE_RATE_HZ
from gear_twin.io.topics import CLOCK, DRIVE, DRIVE_NAMES, GRATING_NAMES, GRATINGS

#: default rate of the /rig/drive and /clock messages written from a log (Hz)
# DEFAULT_DRIVE_RATE_HZ (drive messages per second): defined in the leaf gear_twin.limits


def smoothed_speed(t: np.ndarray, angle: np.ndarray, window_s: float = 0.05) -> np.ndarray:
    """Angular speed (rad/s) from sampled angles: slope of a least-squares line over a
    centred window of ``window_s`` (at least 3 samples), so grating noise is averaged."""
    n = t.size
    if n < 3:
        return np.full(n, (angle[-1] - angle[0]) / (t[-1] - t[0]))
    half = int(min(n, max(1, round(0.5 * window_s / float(np.median(np.diff(t)))))))
    out = np.empty(n)
    c1 = np.concatenate(([0.0], np.cumsum(t)))
    c2 = np.concatenate(([0.0], np.cumsum(t * t)))
    ca = np.concatenate(([0.0], np.cumsum(angle)))
    cta = np.concatenate(([0.0], np.cumsum(t * angle)))
    idx = np.arange(n)
    lo = np.clip(idx - half, 0, n - 1)
    hi = np.clip(idx + half, 0, n - 1) + 1
    m = hi - lo
    st, stt = c1[hi] - c1[lo], c2[hi] - c2[lo]
    sa, sta = ca[hi] - ca[lo], cta[hi] - cta[lo]
    den = m * stt - st * st
    with np.errstate(invalid="ignore", divide="ignore"):
        out = (m * sta - st * sa) / den
    return out


def write_bag(log: MeasuredLog, out: str | Path, *,
              drive_rate_hz: float = DEFAULT_DRIVE_RATE_HZ, overwrite: bool = False,
              progress=None) -> dict:
    """Write ``log`` as a rosbag2 directory (MCAP storage) with the twin's topics.

    * ``/rig/gratings`` — one ``sensor_msgs/JointState`` per row, name
      ``['pinion', 'gear']``, position = the measured angles (rad, unwrapped);
    * ``/rig/drive`` — ``JointState`` name ``['input', 'output']`` at ``drive_rate_hz``:
      velocity = [pinion, gear] (rad/s) from the speed columns, else from the angles
      (least-squares slope over 50 ms); effort = [drive torque, brake torque] (N·m),
      NaN where the log has no such column (rows averaged over each drive interval);
    * ``/clock`` — ``rosgraph_msgs/Clock`` at every drive message.

    Every message is stamped (header and bag time) with the log's time. The bag is
    written by :class:`gear_twin.io.bag.writer.BagWriter` (the recorder's writer), with the
    source file, units and teeth in the metadata's ``custom_data``; ``progress(rows,
    total)`` is called while writing (:func:`gear_twin.io.bag.bulk.write_log`: an interrupt
    leaves a bag marked partial, a write error none). Returns the bag path and the
    per-topic message counts.

    Raises
    ------
    DataError : ``out`` exists (and ``overwrite`` is false) or cannot be written.
    """

    out = Path(out)
    if not (drive_rate_hz > 0 and math.isfinite(drive_rate_hz)):
        raise GearTwinError(f"drive rate {drive_rate_hz!r} Hz: must be a number > 0")
    if out.exists() and not overwrite:
        raise DataError(f"output bag {str(out)!r} already exists (choose another --out "
                        f"or pass --force)")
    t = log.time_s
    w1 = log.speed_rad_s if log.speed_rad_s is not None else smoothed_speed(t, log.pinion_rad)
    w2 = (log.gear_speed_rad_s if log.gear_speed_rad_s is not None
          else smoothed_speed(t, log.gear_rad))
    nan = np.full(t.size, np.nan)
    tq_in = log.torque_Nm if log.torque_Nm is not None else nan
    tq_out = log.brake_torque_Nm if log.brake_torque_Nm is not None else nan

    # drive intervals: consecutive rows grouped by floor((t - t0) * rate)
    bins = np.floor((t - t[0]) * drive_rate_hz + 1e-9).astype(np.int64)
    starts = np.flatnonzero(np.concatenate(([True], np.diff(bins) > 0)))
    ends = np.concatenate((starts[1:], [t.size]))

    def avg(x):   # per drive interval: the mean, NaN where any sample is not finite
        ok = np.isfinite(x)
        sums = np.add.reduceat(np.where(ok, x, 0.0), starts)
        good = np.add.reduceat(ok.astype(np.int64), starts) == (ends - starts)
        return np.where(good, sums / (ends - starts), np.nan)

    # bag and header times must be >= 0: a log that starts at a negative time (times
    # relative to a trigger) is shifted to start at 0; the shift is in the metadata
    offset = -float(t[0]) if t[0] < 0 else 0.0
    stamps = np.round((t + offset) * 1e9).astype(np.int64)
    custom = {"gear_twin.source": log.source, "gear_twin.producer": "gear-twin import-csv",
              "gear_twin.units": " ".join(f"{k}={v}" for k, v in log.units.items())}
    if log.teeth is not None:
        custom["gear_twin.teeth"] = f"{log.teeth[0]} {log.teeth[1]}"
    if offset:
        custom["gear_twin.time_offset_s"] = repr(offset)
    ds = stamps[starts]
    items = bulk_items(t.size, starts, [
        (CLOCK, clock_payloads(ds)),
        (DRIVE, joint_state_payloads(ds, DRIVE_NAMES,
                                     velocity=np.column_stack([avg(w1), avg(w2)]),
                                     effort=np.column_stack([avg(tq_in), avg(tq_out)])))],
        (GRATINGS, joint_state_payloads(stamps, GRATING_NAMES, position=np.column_stack(
            [log.pinion_rad, log.gear_rad]))), stamps)
    writer = BagWriter(out, overwrite=overwrite, engine="lean")
    counts = write_log(writer, items, t.size, custom, progress)
    return {"bag": str(out), "messages": dict(counts)}


# --------------------------------------------------------------------------- export
def export_csv(bag: str | Path, out: str | Path, *, overwrite: bool = False) -> dict:
    """Write the ``/rig/gratings`` (and ``/rig/drive``) of a bag as a grating-log CSV.

    Angles in rad with 17 significant digits (lossless for float64), time in s (9
    decimals = the bag's ns resolution), torque and speed (zero-order hold of the drive
    topic) in N·m and rpm. The result reads back with :func:`read_csv`.
    """

    out = check_file_output(out, overwrite, inputs=Path(bag))
    data = read_bag_data(bag, topics=("/rig/gratings", "/rig/drive"))
    g = data.gratings
    if g is None or g.t.size < 2:
        raise DataError(f"bag {str(bag)!r} has no /rig/gratings messages to export")
    cols = ["time", "pinion", "gear"]
    series = [g.t, g.pinion, g.gear]
    units = ["time=s", "pinion=rad", "gear=rad"]
    d = data.drive
    if d is not None and d.t.size:
        idx = np.clip(np.searchsorted(d.t, g.t, side="right") - 1, 0, d.t.size - 1)
        if np.all(np.isfinite(d.torque_in)):      # (a partly logged torque: left out)
            cols.append("torque")
            series.append(d.torque_in[idx])
            units.append("torque=N*m")
        cols.append("speed")
        series.append(rad_s_to_rpm(d.speed_in[idx]))
        units.append("speed=rpm")
    fmt = ["%.9f", "%.17g", "%.17g"] + ["%.6f"] * (len(cols) - 3)
    header = [f"# gear_twin grating log exported from {bag}",
              "# units: " + " ".join(units)]
    if data.teeth is not None:
        header.append(f"# teeth: {data.teeth[0]} {data.teeth[1]}")
    def write(fh):
        fh.write("\n".join(header) + "\n" + ",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(series), fmt=fmt, delimiter=",")

    write_atomically(out, write)      # a temporary name, renamed when complete
    return {"csv": str(out), "rows": int(g.t.size), "columns": cols}
