"""Analysis of a recorded (twin) or imported (measured) bag: LTE, orders, RMS, segments.

Everything is computed from the topics of the bag contract (``docs/measured-data.md``,
README "ROS graph"), so a twin recording and a measured grating log imported with
``gear-twin import-csv`` are analysed by the same code:

* **LTE** from the gratings by Eq. 36 of the paper, δ = Δφ2 − Δφ1 / i12 (rad of the gear,
  reported in arcsec of the gear and in µm along the transverse line of action,
  δ·r_b2), with Δφ relative to the start of the analysed window and both angles taken
  positive in their direction of rotation (a logger that counts the gear negative gives
  the same δ).
* **Peak-to-peak** per mesh cycle (the pinion turns 2π/z1 per cycle; complete cycles
  only), per pinion revolution, per gear revolution, of the whole window, and of the
  mesh-synchronous average (the mean LTE over one mesh cycle, which keeps only the mesh
  order and its harmonics: the quantity an LTCA computes).
* **Order spectrum** in orders of the pinion rotation (the mesh order is z1 = 22, the
  gear's once-per-revolution is z1/z2 = 0.373): an FFT of δ resampled on a uniform
  pinion-angle grid over a whole number of pinion revolutions, and a least-squares fit of
  the named orders (mesh order × 1…5, pinion and gear once per revolution) on the
  original samples, which is exact for orders that do not fall on an FFT bin.
* **RMS acceleration** (Eq. 35) of ``/rig/loa_accel`` over a whole number of mesh periods.
* **Segments**: plateaus of torque and speed in ``/rig/drive`` (and changes of the scheme
  named in the status topics); each is analysed after a settling fraction.

Example
-------
>>> import numpy as np
>>> theta = np.linspace(0, 4 * np.pi, 4001)            # two pinion revolutions
>>> x = 3.0 * np.cos(22 * theta) + 0.5 * np.cos(theta)   # arcsec
>>> amp = order_amplitudes(theta, x, [22, 1])[0]
>>> [round(float(a), 6) for a in amp]
[3.0, 0.5]
"""
from __future__ import annotations

import math
import re
import shutil
import struct
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import yaml

from gear_twin.config.loader import load_config
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.lte import estimator as _lte
from gear_twin.errors import DataError, GearTwinError
from gear_twin.io.bag import bagio
from gear_twin.io.topics import TOPIC_TYPES
from gear_twin.units import to_um

ARCSEC_PER_RAD = 180.0 / math.pi * 3600.0

GRATINGS = "/rig/gratings"
DRIVE = "/rig/drive"
LTE = "/rig/lte"
LOA_ACCEL = "/rig/loa_accel"
TRUTH = "/rig/truth"
CLOCK = "/clock"
STATUS_TOPICS = ("/rig/lte/summary", "/optimizer/status", "/rig/dynamics/status")


# --------------------------------------------------------------------------- bag data
@dataclass(frozen=True)
class Gratings:
    t: np.ndarray        # s
    pinion: np.ndarray   # rad, as measured (unwrapped)
    gear: np.ndarray     # rad


@dataclass(frozen=True)
class Drive:
    t: np.ndarray          # s
    speed_in: np.ndarray   # rad/s pinion
    speed_out: np.ndarray  # rad/s gear
    torque_in: np.ndarray  # N m drive (NaN: not logged)
    torque_out: np.ndarray  # N m brake


@dataclass(frozen=True)
class Series:
    t: np.ndarray
    values: np.ndarray   # (n,) or (n, k)


@dataclass(frozen=True)
class StatusMessage:
    t: float
    topic: str
    statuses: tuple[tuple[str, dict], ...]   # (status name, {key: value})


@dataclass(frozen=True)
class BagData:
    path: str
    counts: Mapping[str, int]
    gratings: Gratings | None = None
    drive: Drive | None = None
    lte: Series | None = None          # columns: rad, arcsec, um
    loa_accel: Series | None = None    # m/s^2
    truth: Series | None = None        # columns: pinion, gear, loa, v_p, v_g, v_loa, force
    status: tuple[StatusMessage, ...] = ()
    teeth: tuple[int, int] | None = None
    custom: Mapping[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _custom_data(path: Path) -> dict:
    meta = path / "metadata.yaml" if path.is_dir() else None
    if meta is None or not meta.is_file():
        return {}
    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8")) or {}
        info = doc.get("rosbag2_bagfile_information", {}) or {}
        return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    except Exception:  # a metadata file we cannot parse: no custom data
        return {}


def _columns(td, topic: str, want: Sequence[str], key: str, path: Path) -> np.ndarray:
    """Columns of a JointState field ordered by joint ``want`` names (NaN if absent)."""
    names = list(td.fields.get("names", ()))
    missing = [n for n in want if n not in names]
    if missing:
        raise DataError(f"bag {str(path)!r}: {topic} joint names {names} lack {missing}")
    arr = td.fields[key]
    out = np.full((len(td), len(want)), np.nan)
    for j, n in enumerate(want):
        i = names.index(n)
        if arr.ndim == 2 and arr.shape[1] > i:
            out[:, j] = arr[:, i]
    return out


# --------------------------------------------------------------------------- fast CDR
_FAST_TYPES = ("sensor_msgs/msg/JointState", "geometry_msgs/msg/AccelStamped",
               "geometry_msgs/msg/PointStamped")


def _align(pos: int, n: int) -> int:
    """XCDR1 alignment (relative to the end of the 4-byte encapsulation header)."""
    return 4 + ((pos - 4 + n - 1) // n) * n


def _layout(raw: bytes, msgtype: str) -> dict | None:
    """Byte offsets of the fields of one little-endian CDR message of ``msgtype``:
    ``{'fixed': [(start, end)], field: (offset, count)}``; None if not parseable."""

    if len(raw) < 16 or raw[1] != 1:
        return None
    pos = 12                                   # after encapsulation + stamp
    pos = _align(pos, 4)
    (n,) = struct.unpack_from("<I", raw, pos)
    pos += 4 + n
    fixed = [(12, pos)]                        # frame_id must be the same in all messages
    out: dict = {}
    if msgtype == "sensor_msgs/msg/JointState":
        pos = _align(pos, 4)
        start = pos
        (cnt,) = struct.unpack_from("<I", raw, pos)
        pos += 4
        for _ in range(cnt):
            pos = _align(pos, 4)
            (n,) = struct.unpack_from("<I", raw, pos)
            pos += 4 + n
        fixed.append((start, pos))             # the joint names
        for key in ("position", "velocity", "effort"):
            pos = _align(pos, 4)
            (cnt,) = struct.unpack_from("<I", raw, pos)
            fixed.append((pos, pos + 4))
            pos += 4
            if cnt:
                pos = _align(pos, 8)
            out[key] = (pos, cnt)
            pos += 8 * cnt
    elif msgtype in ("geometry_msgs/msg/AccelStamped", "geometry_msgs/msg/PointStamped"):
        pos = _align(pos, 8)
        k = 6 if msgtype.endswith("AccelStamped") else 3
        out["values"] = (pos, k)
        pos += 8 * k
    else:
        return None
    if pos != len(raw):
        return None
    out["fixed"] = fixed
    return out


def _decode_fast(raws: list, msgtype: str) -> dict | None:
    """Vectorised decode of equally laid-out messages (stamps and float arrays).

    Every message must have the same length and the same bytes in the non-numeric
    parts (frame_id, joint names, sequence lengths) as the first one; otherwise None
    (the caller then decodes message by message)."""
    if not raws:
        return None
    first = bytes(raws[0])
    lay = _layout(first, msgtype)
    if lay is None or any(len(r) != len(first) for r in raws):
        return None
    buf = np.frombuffer(b"".join(bytes(r) for r in raws), dtype=np.uint8).reshape(
        len(raws), len(first))
    for a, b in lay["fixed"]:
        if b > a and not np.array_equal(buf[:, a:b], np.broadcast_to(buf[0, a:b],
                                                                     (len(raws), b - a))):
            return None
    sec = buf[:, 4:8].copy().view("<i4").ravel().astype(np.int64)
    nsec = buf[:, 8:12].copy().view("<u4").ravel().astype(np.int64)
    out = {"stamp": (sec * 1_000_000_000 + nsec) * 1e-9}
    for key, v in lay.items():
        if key == "fixed":
            continue
        off, cnt = v
        out[key] = buf[:, off:off + 8 * cnt].copy().view("<f8").reshape(len(raws), cnt)
    return out


def _read_fast(path: Path, topics: Sequence[str]) -> tuple[dict, set]:
    """Stamps and arrays of the high-rate topics, decoded in bulk; returns (per-topic
    arrays, topics that need the general decoder). Spot-checked against rosbags'
    decoder (first, middle, last message)."""

    raws: dict[str, list] = {}
    types: dict[str, str] = {}
    reader = bagio._open_reader(path)
    try:
        conns = [c for c in reader.connections if c.topic in topics and
                 c.msgtype in _FAST_TYPES and c.msgtype == TOPIC_TYPES.get(c.topic)]
        if not conns:      # (an empty list would mean "every topic" to the reader)
            return {}, set()
        for c in conns:
            types[c.topic] = c.msgtype
            raws.setdefault(c.topic, [])
        for conn, _t, raw in reader.messages(connections=conns):
            raws[conn.topic].append(raw)
        out, slow = {}, set()
        for topic, lst in raws.items():
            dec = _decode_fast(lst, types[topic])
            if dec is not None:
                for i in sorted({0, len(lst) // 2, len(lst) - 1}):
                    m = reader.deserialize(lst[i], types[topic])
                    st = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                    ok = abs(st - dec["stamp"][i]) < 1e-9
                    if types[topic] == "sensor_msgs/msg/JointState":
                        ok = ok and np.array_equal(np.asarray(m.position, float),
                                                   dec["position"][i])
                    if not ok:
                        dec = None
                        break
            if dec is None:
                slow.add(topic)
            else:
                dec["names"] = tuple(reader.deserialize(lst[0], types[topic]).name) \
                    if types[topic] == "sensor_msgs/msg/JointState" else ()
                out[topic] = dec
    except DataError:
        raise
    except Exception as exc:
        raise DataError(f"bag {str(path)!r} is corrupt: {exc}") from None
    finally:
        reader.close()
    return out, slow


@dataclass(frozen=True)
class _Fast:
    """A TopicData look-alike for the bulk-decoded topics."""

    stamp: np.ndarray
    fields: dict
    msgtype: str

    def __len__(self) -> int:
        return int(self.stamp.size)


def read_bag(path: str | Path, topics: Iterable[str] | None = None, *,
             recover: bool = False) -> BagData:
    """:func:`read_bag_strict`. With ``recover``, a bag whose MCAP file is truncated or
    unfinished (the writer was killed, a copy stopped: the file lacks the MCAP end
    magic) is read through :func:`gear_twin.io.bag.bagio.recover` — every complete chunk before
    the damage — with a warning in ``BagData.warnings``; without it, such a bag is the
    one-line error of the reader (``gear-twin analyze --recover`` opts in)."""


    path = Path(path)
    try:
        return read_bag_strict(path, topics)
    except DataError as first:
        # only a file that lacks the MCAP end magic (cut short / writer killed) is
        # recoverable; any other damage stays the error it is
        magic = b"\x89MCAP0\r\n"
        files = sorted(path.glob("*.mcap")) if path.is_dir() else []

        def truncated(f: Path) -> bool:
            try:
                with open(f, "rb") as fh:
                    head = fh.read(8)
                    fh.seek(max(0, f.stat().st_size - 8))
                    return head == magic and fh.read(8) != magic
            except OSError:
                return False

        if not files or not any(truncated(f) for f in files):
            raise
        if not recover:
            raise DataError(f"bag {str(path)!r} is truncated or unfinished (its MCAP file "
                            f"has no end); analyse its complete chunks with "
                            f"'gear-twin analyze --recover'") from None
        tmp = Path(tempfile.mkdtemp(prefix="gear_twin_recover_"))
        try:
            try:
                rec = bagio.recover(path, tmp / "bag")
            except Exception:  # noqa: BLE001 - not recoverable: the original error
                raise first from None
            if not sum(rec["messages"].values()):
                raise first from None
            try:
                data = read_bag_strict(tmp / "bag", topics)
            except DataError:
                raise first from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        note = (f"bag {str(path)!r} is truncated or unfinished ({first}); analysed the "
                f"{sum(rec['messages'].values())} messages of its complete chunks "
                f"(gear_twin.io.bag.bagio.recover)")
        return replace(data, path=str(path), warnings=data.warnings + (note,),
                       custom=_custom_data(path) or data.custom)


def read_bag_strict(path: str | Path, topics: Iterable[str] | None = None) -> BagData:
    """Read the contract topics of a rosbag2 bag (MCAP or sqlite3) into arrays (SI).

    Decoding is :func:`gear_twin.io.bag.bagio.read_bag`; this adds the contract's layout
    (joint names, fields) and sorts every series by its stamp (simulated time). The time
    of a sample is the message's header stamp. ``topics`` limits what is decoded
    (default: all contract topics present).

    Raises
    ------
    DataError : the bag is missing, unreadable, or a contract topic has the wrong type
        or layout (named in the message).
    """

    path = Path(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file() and \
            not any(path.glob("*.mcap")):
        raise DataError(f"{str(path)!r} is not a rosbag2 directory (no metadata.yaml)")
    wanted = [t for t in (topics if topics is not None else
                          (GRATINGS, DRIVE, LTE, LOA_ACCEL, TRUTH, CLOCK) + STATUS_TOPICS)]
    high = [t for t in wanted if t in (GRATINGS, DRIVE, LTE, LOA_ACCEL, TRUTH)]
    fast, slow = _read_fast(path, high) if high else ({}, set())
    present = bagio.bag_counts(path)
    rest = [t for t in wanted if t not in fast and t in present]
    # (an empty list would mean "every topic" to the reader underneath)
    raw: dict = bagio.read_bag(path, topics=rest) if rest else {}
    for t, dec in fast.items():
        mt = TOPIC_TYPES[t]
        if mt == "sensor_msgs/msg/JointState":
            f = {"names": dec["names"], "position": dec["position"],
                 "velocity": dec["velocity"], "effort": dec["effort"]}
        elif mt == "geometry_msgs/msg/AccelStamped":
            f = {"linear": dec["values"][:, :3], "angular": dec["values"][:, 3:]}
        else:
            f = {k: dec["values"][:, i] for i, k in enumerate("xyz")}
        raw[t] = _Fast(dec["stamp"], f, mt)
    counts = {t: len(td) for t, td in raw.items()}
    for t, td in raw.items():
        if t in TOPIC_TYPES and td.msgtype != TOPIC_TYPES[t]:
            raise DataError(f"bag {str(path)!r}: topic {t} has type {td.msgtype}, "
                            f"expected {TOPIC_TYPES[t]}")
    counts = {**present, **counts}

    def order(td):
        return np.argsort(td.stamp, kind="stable")

    g = d = lte = la = tr = None
    if GRATINGS in raw and len(raw[GRATINGS]):
        td = raw[GRATINGS]
        o = order(td)
        pos = _columns(td, GRATINGS, ("pinion", "gear"), "position", path)[o]
        g = Gratings(td.stamp[o], pos[:, 0], pos[:, 1])
    if DRIVE in raw and len(raw[DRIVE]):
        td = raw[DRIVE]
        o = order(td)
        v = _columns(td, DRIVE, ("input", "output"), "velocity", path)[o]
        e = _columns(td, DRIVE, ("input", "output"), "effort", path)[o]
        d = Drive(td.stamp[o], v[:, 0], v[:, 1], e[:, 0], e[:, 1])
    if LTE in raw and len(raw[LTE]):
        td = raw[LTE]
        o = order(td)
        lte = Series(td.stamp[o], np.column_stack([td.fields[k] for k in "xyz"])[o])
    if LOA_ACCEL in raw and len(raw[LOA_ACCEL]):
        td = raw[LOA_ACCEL]
        o = order(td)
        la = Series(td.stamp[o], td.fields["linear"][o, 0])
    if TRUTH in raw and len(raw[TRUTH]):
        td = raw[TRUTH]
        o = order(td)
        want = ("pinion", "gear", "loa")
        cols = [_columns(td, TRUTH, want, k, path)[o] for k in ("position", "velocity",
                                                                 "effort")]
        tr = Series(td.stamp[o], np.column_stack([cols[0], cols[1], cols[2][:, 2]]))
    status = []
    for t in STATUS_TOPICS:
        if t in raw:
            td = raw[t]
            for st, sts in zip(td.stamp, td.fields.get("statuses", ())):
                status.append(StatusMessage(float(st), t, tuple(
                    (s["name"], dict(s["values"])) for s in sts)))
    status.sort(key=lambda m: m.t)
    custom = _custom_data(path)
    nums = [int(x) for x in re.findall(r"\d+", custom.get("gear_twin.teeth", ""))]
    teeth = (nums[0], nums[1]) if len(nums) == 2 else None
    return BagData(path=str(path), counts=counts, gratings=g, drive=d, lte=lte,
                   loa_accel=la, truth=tr, status=tuple(status), teeth=teeth,
                   custom=custom)


# --------------------------------------------------------------------------- LTE (Eq. 36)
def lte_from_angles(pinion: np.ndarray, gear: np.ndarray,
                    teeth: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 36: δ = Δφ2 − Δφ1 / i12 with i12 = z2 / z1.

    Returns ``(theta, delta)``: the pinion rotation since the first sample (rad, ≥ 0 in
    its direction of rotation) and δ (rad of the gear). Each angle is taken positive in
    its own direction of rotation, so the logger's sign convention does not matter.

    Raises
    ------
    DataError : the pinion did not turn, or the measured rotation ratio contradicts
        z1/z2 by more than 2 % (wrong teeth, or the angles in the wrong unit).
    """
    z1, z2 = int(teeth[0]), int(teeth[1])
    d1 = pinion - pinion[0]
    d2 = gear - gear[0]
    s1 = 1.0 if d1[-1] >= 0 else -1.0
    s2 = 1.0 if d2[-1] >= 0 else -1.0
    theta = s1 * d1
    if theta[-1] < 2 * math.pi / z1:
        raise DataError(f"the pinion turned only {math.degrees(theta[-1]):.4g} deg; the "
                        f"LTE needs at least one mesh cycle ({360 / z1:.4g} deg)")
    ratio = s2 * d2[-1] / theta[-1]
    if abs(ratio * z2 / z1 - 1.0) > 0.02:
        raise DataError(f"gear/pinion rotation ratio {ratio:.5g} from the gratings "
                        f"contradicts z1/z2 = {z1}/{z2} = {z1 / z2:.5g} (wrong teeth, or "
                        f"an angle column in the wrong unit?)")
    return theta, _lte.lte_from_angles(theta, s2 * d2, z2 / z1, reference=(0.0, 0.0))


def _ptp_blocks(theta: np.ndarray, x: np.ndarray, period: float) -> np.ndarray:
    """ptp of x in each complete block [k P, (k+1) P) of theta (theta from 0)."""
    n_full = int(math.floor(theta[-1] / period + 1e-9))
    if n_full < 1:
        return np.zeros(0)
    k = np.floor(theta / period + 1e-12).astype(np.int64)
    keep = (k >= 0) & (k < n_full)
    k, xs = k[keep], x[keep]
    mx = np.full(n_full, -np.inf)
    mn = np.full(n_full, np.inf)
    np.maximum.at(mx, k, xs)
    np.minimum.at(mn, k, xs)
    counts = np.bincount(k, minlength=n_full)
    out = mx - mn
    out[counts < 2] = np.nan
    return out


def _stats(v: np.ndarray) -> dict | None:
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()),
            "std": float(v.std()), "n": int(v.size)}


def synchronous_average(theta: np.ndarray, x: np.ndarray, period: float,
                        points: int = 128) -> np.ndarray:
    """The mean of x over the complete periods of theta, on ``points`` uniform phases.

    x(theta) is interpolated by a cubic spline through the samples (linear if scipy is
    missing or theta is not increasing) at ``points`` phases of every complete period,
    and the periods are averaged — every period weighs the same at every phase, so
    content that is not periodic in ``period`` (once-per-revolution, noise) averages
    down alike everywhere. A spline through 40 samples per period of a smooth curve is
    exact to ~1e-6 relative, so the peak-to-peak of the average is not clipped the way
    a linear interpolation between samples would clip it (≈0.2 % at 48 samples).
    Empty array if no complete period.
    """
    n_full = int(math.floor(theta[-1] / period + 1e-9))
    if n_full < 1:
        return np.zeros(0)
    grid = (np.arange(n_full)[:, None] + np.arange(points)[None, :] / points) * period
    inc = np.concatenate(([True], np.diff(theta) > 0))
    try:
        from scipy.interpolate import CubicSpline
        y = CubicSpline(theta[inc], x[inc])(grid.ravel())
    except (ImportError, ValueError):
        y = np.interp(grid.ravel(), theta[inc], x[inc])
    return y.reshape(n_full, points).mean(axis=0)


def order_amplitudes(theta: np.ndarray, x: np.ndarray, orders: Sequence[float],
                     trend: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares amplitudes and phases of ``x`` at the given ``orders``.

    Fits x ≈ c0 (+ c1 θ) + Σ A_k cos(o_k θ − φ_k) on the original (possibly
    non-uniform) samples; θ in rad of the reference shaft, orders per revolution of it.
    Returns (A, φ) with A in the unit of x and φ in rad. An order whose period is longer
    than the record gives NaN (it cannot be separated from the mean and the trend).
    """
    theta = np.asarray(theta, float)
    x = np.asarray(x, float)
    orders = [float(o) for o in orders]
    span = theta[-1] - theta[0]
    ok = [o > 0 and 2 * math.pi / o <= span * (1 + 1e-9) for o in orders]
    cols = [np.ones_like(theta)]
    if trend:
        cols.append((theta - theta.mean()) / max(span, 1e-30))
    used = [o for o, good in zip(orders, ok) if good]
    for o in used:
        cols += [np.cos(o * theta), np.sin(o * theta)]
    A = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    base = 2 if trend else 1
    amp = np.full(len(orders), np.nan)
    ph = np.full(len(orders), np.nan)
    j = 0
    for i, good in enumerate(ok):
        if good:
            c, s = coef[base + 2 * j], coef[base + 2 * j + 1]
            amp[i] = math.hypot(c, s)
            ph[i] = math.atan2(s, c)
            j += 1
    return amp, ph


def order_spectrum(theta: np.ndarray, x: np.ndarray, teeth: Sequence[int]):
    """FFT order spectrum of ``x(theta)`` over orders of the pinion rotation.

    :func:`gear_twin.core.lte.estimator.order_spectrum` (the estimator's: cubic-spline resampling on a
    uniform angle grid, whole periods, no window) over whole pinion revolutions, or
    whole mesh cycles when the record is shorter than one revolution. Integer pinion
    orders (the mesh order z1 and its harmonics) fall on bins; for the gear's orders use
    :func:`order_amplitudes`.
    """

    z1 = int(teeth[0])
    span = float(theta[-1] - theta[0])
    period = 2 * math.pi if span >= 2 * math.pi * (1 - 1e-9) else 2 * math.pi / z1
    sp = _lte.order_spectrum(theta, x, period=period)
    if not sp.order.size:
        raise DataError("the record is shorter than one mesh cycle")
    return sp


def named_orders(teeth: Sequence[int], mesh_harmonics: int = 5) -> list[tuple[str, float]]:
    """The orders reported by name, in orders of the pinion rotation."""
    z1, z2 = int(teeth[0]), int(teeth[1])
    out = [(f"mesh x{k}", float(k * z1)) for k in range(1, mesh_harmonics + 1)]
    out += [("pinion 1/rev", 1.0), ("pinion 2/rev", 2.0),
            ("gear 1/rev", z1 / z2), ("gear 2/rev", 2 * z1 / z2)]
    return out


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
    t = np.asarray(t, float)
    theta, delta = lte_from_angles(np.asarray(pinion, float), np.asarray(gear, float),
                                   (z1, z2))
    x = delta * ARCSEC_PER_RAD
    summ = _lte.summarize(t, theta, delta, (z1, z2), gear_base_radius=base_radius_gear or 0.0,
                          mesh_harmonics=mesh_harmonics)
    mesh = 2 * math.pi / z1
    density = theta.size / (theta[-1] / mesh)
    sync = synchronous_average(theta, x, mesh)
    names = named_orders((z1, z2), mesh_harmonics)
    amp, ph = order_amplitudes(theta, x, [o for _n, o in names])

    def fin(v):
        return float(v) if v is not None and math.isfinite(v) else None

    per_mesh = _ptp_blocks(theta, x, mesh)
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
        "ptp_pinion_rev_arcsec": _stats(_ptp_blocks(theta, x, 2 * math.pi)),
        "ptp_gear_rev_arcsec": _stats(_ptp_blocks(theta, x, 2 * math.pi * z2 / z1)),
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
    if density < 6:
        out["warning"] = (f"only {density:.1f} samples per mesh cycle: per-cycle "
                          f"peak-to-peak values are unreliable")
    if base_radius_gear:
        f = to_um(base_radius_gear / ARCSEC_PER_RAD)
        out["ptp_um"] = fin(summ.ptp_per_mesh_um)
        out["ptp_sync_average_um"] = (out["ptp_sync_average_arcsec"] * f
                                      if out["ptp_sync_average_arcsec"] is not None else None)
    if spectrum:
        sp = order_spectrum(theta, x, (z1, z2))
        keep = sp.order <= 6 * z1 + 1e-9
        out["spectrum"] = {"orders_pinion": sp.order[keep].tolist(),
                           "amplitude_arcsec": sp.amplitude[keep].tolist(),
                           "periods": int(sp.periods), "period_rad": float(sp.period)}
    return out


# --------------------------------------------------------------------------- segments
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
        return self.speed_rad_s * 60.0 / (2 * math.pi)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


def _label_timeline(status: Sequence[StatusMessage],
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
    labels = _label_timeline(status)

    def label_at(t: float) -> str | None:
        cur = None
        for tl, name in labels:
            if tl <= t + 1e-12:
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


# --------------------------------------------------------------------------- RMS
def rms_over_mesh_periods(t: np.ndarray, a: np.ndarray, speed_rad_s: float,
                          z1: int) -> dict | None:
    """Eq. 35: RMS of ``a`` over the last whole number of mesh periods in the window."""
    if t.size < 4 or not (speed_rad_s > 0) or not math.isfinite(speed_rad_s):
        return None
    period = 2 * math.pi / (z1 * speed_rad_s)
    span = t[-1] - t[0]
    n = math.floor(span / period + 1e-9)
    if n >= 1:
        # half-open window of exactly n periods: (t_end - n P, t_end], so that uniform
        # samples of a periodic signal are counted once per period
        dt = float(np.median(np.diff(t)))
        keep = t > t[-1] - n * period + 0.5 * dt
        t, a = t[keep], a[keep]
    with np.errstate(over="ignore", invalid="ignore"):
        return {"rms": float(np.sqrt(np.mean(a * a))), "mean": float(np.mean(a)),
                "ptp": float(np.ptp(a)), "samples": int(a.size), "mesh_periods": int(n)}


# --------------------------------------------------------------------------- whole bag
def _twin_windows(status: Sequence[StatusMessage]) -> list[dict]:
    """The optimizer's per-row windows (``window_start_s`` / ``window_end_s`` of the RMS
    collection, ``lte_t_start`` / ``lte_t_end`` of the LTE) with its numbers, as floats."""
    out = []
    for m in status:
        if m.topic != "/optimizer/status":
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
        return _window(t, row["lte_window_s"][0], row["lte_window_s"][1], True)
    return _window(t, row["analysed_from_s"], row["t_end_s"], bool(row.get("end_inclusive")))


def _window(t: np.ndarray, t0: float, t1: float, closed: bool = False) -> slice:
    """Samples with t0 <= t < t1 (t <= t1 if ``closed``: the last segment)."""
    i0 = int(np.searchsorted(t, t0, side="left"))
    i1 = int(np.searchsorted(t, t1, side="right" if closed else "left"))
    return slice(i0, i1)


def _status_in(status: Sequence[StatusMessage], t0: float, t1: float) -> dict:
    """The last key/values of each (topic, status name) published in [t0, t1)."""
    out: dict[str, dict] = {}
    for m in status:
        if t0 <= m.t < t1:
            for name, kv in m.statuses:
                out[f"{m.topic}:{name}"] = dict(kv)
    return out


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
                min_mesh_cycles: float = 5.0, recover: bool = False) -> dict:
    """Analyse a bag per drive segment (see the module docstring).

    ``teeth`` (z1, z2) default to the bag's ``gear_twin.teeth`` metadata, else the
    embedded default config; ``settle`` is the leading fraction of each segment skipped
    (transient after a load or speed step; the twin's own windows from
    ``/optimizer/status`` are used instead where the bag has them); ``recover`` reads a
    truncated bag's complete chunks (see :func:`read_bag`). Samples with a non-finite
    stamp or value are dropped with a warning.

    Raises
    ------
    DataError : unreadable bag, no analysable topic, inconsistent data.
    """
    if not (0.0 <= settle < 1.0):
        raise GearTwinError(f"settle fraction {settle!r}: must be in [0, 1)")
    data = path if isinstance(path, BagData) else read_bag(path, recover=recover)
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
    results = []
    windows = _twin_windows(data.status)
    for seg in segs:
        last = seg is segs[-1]
        a0 = seg.t_start + settle * seg.duration
        win = next((w for w in windows if seg.t_start - 1e-9 <= w["window_start_s"]
                    and w["window_end_s"] <= seg.t_end + 1e-9), None)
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
                sl = _window(data.gratings.t, win["lte_t_start"], win["lte_t_end"], True)
                row["analysed_from_s"], row["lte_window_s"] = \
                    win["lte_t_start"], [win["lte_t_start"], win["lte_t_end"]]
            else:
                sl = _window(data.gratings.t, a0, seg.t_end, last)
            g = data.gratings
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
            sl = _window(data.lte.t, a0, seg.t_end, last)
            if sl.stop - sl.start >= 2:
                y = data.lte.values[sl, 1]
                row["estimator_lte_ptp_total_arcsec"] = float(np.ptp(y))
        if data.loa_accel is not None:
            if win is not None:
                # the twin's collection window: whole mesh periods after settling
                sl = _window(data.loa_accel.t, win["window_start_s"], win["window_end_s"])
                row["accel_window_s"] = [win["window_start_s"], win["window_end_s"]]
            else:
                sl = _window(data.loa_accel.t, a0, seg.t_end, last)
            speed = seg.speed_rad_s
            if not math.isfinite(speed) and row["lte"] is not None:
                speed = 2 * math.pi * row["lte"]["pinion_revolutions"] / row["lte"]["duration_s"]
            r = rms_over_mesh_periods(data.loa_accel.t[sl], data.loa_accel.values[sl],
                                      speed, z1)
            if r is not None:
                row["rms_accel_m_s2"] = r["rms"]
                row["accel"] = r
        st = _status_in(data.status, seg.t_start, math.inf if last else seg.t_end)
        if st:
            row["status"] = st
        results.append(row)
    return {"bag": data.path, "topics": dict(data.counts), "teeth": [z1, z2],
            "gear_ratio": z2 / z1, "t_start_s": t_range[0], "t_end_s": t_range[1],
            "settle_fraction": settle, "segments": results, "warnings": warnings}
