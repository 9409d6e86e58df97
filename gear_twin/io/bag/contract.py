"""The bag contract: what a twin recording or an imported measured log carries, read into
arrays (SI) by :func:`read_bag_data`.

A twin bag (recorded by the ``recorder`` node) and a measured grating log (``gear-twin
import-csv``) carry the same topics (``docs/measured-data.md``, :mod:`gear_twin.io.topics`):

===================  ===============================  ====================================
topic                type                             read as
===================  ===============================  ====================================
``/rig/gratings``    sensor_msgs/msg/JointState       :class:`Gratings` (joints pinion, gear)
``/rig/drive``       sensor_msgs/msg/JointState       :class:`Drive` (joints input, output)
``/rig/lte``         geometry_msgs/msg/PointStamped   :class:`Series` (rad, arcsec, µm)
``/rig/loa_accel``   geometry_msgs/msg/AccelStamped   :class:`Series` (linear.x, m/s²)
``/rig/truth``       sensor_msgs/msg/JointState       :class:`Series` (pinion, gear, loa)
status topics        diagnostic_msgs/DiagnosticArray  :class:`StatusMessage`
``/clock``           rosgraph_msgs/msg/Clock          (counted)
===================  ===============================  ====================================

Only the gratings are required for an LTE; a measured log has no truth, LTE or status. The
time of a sample is its header stamp (simulated time in a twin bag); every series is sorted
by it. The ``gear_twin.teeth`` custom data of ``metadata.yaml`` gives (z1, z2). The
high-rate topics are decoded in bulk (:mod:`gear_twin.io.bag.cdr_fast`), the rest by
:func:`gear_twin.io.bag.reader.read_bag`.
"""
from __future__ import annotations

import json
import re
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import yaml

from gear_twin.errors import DataError
from gear_twin.io.bag.blocks import read_grating_blocks
from gear_twin.io.bag.cdr_fast import FastTopicData, read_fast
from gear_twin.io.bag.ownership import check_regular_files
from gear_twin.io.bag.reader import bag_counts, read_bag
from gear_twin.io.bag.scan import is_complete, mcap_files
from gear_twin.io.bag.sent_counts import MISSING_KEY, missing_line
from gear_twin.io.bag.recover import unfinished_state
from gear_twin.io.bag.recover import recover as recover_bag
from gear_twin.io.bag.writer import PARTIAL_KEY
from gear_twin.io.topics import (
    CLOCK,
    DRIVE,
    DRIVE_NAMES,
    DYNAMICS_STATUS,
    GRATING_NAMES,
    GRATINGS,
    GRATINGS_BLOCK,
    LOA_ACCEL,
    LTE,
    LTE_SUMMARY,
    OPTIMIZER_STATUS,
    TOPIC_TYPES,
    TRUTH,
    TRUTH_NAMES,
)

#: custom-data key of the tooth numbers ('z1 z2')
TEETH_KEY = "gear_twin.teeth"
#: the diagnostic topics whose key/values name schemes and the twin's windows
STATUS_TOPICS = (LTE_SUMMARY, OPTIMIZER_STATUS, DYNAMICS_STATUS)
#: the one-message-per-step streams, decoded in bulk
HIGH_RATE_TOPICS = (GRATINGS, DRIVE, LTE, LOA_ACCEL, TRUTH)
#: every topic of the contract (what :func:`read_bag_data` reads by default)
CONTRACT_TOPICS = HIGH_RATE_TOPICS + (CLOCK,) + STATUS_TOPICS


@dataclass(frozen=True)
class Gratings:
    t: np.ndarray        # s
    pinion: np.ndarray   # rad, as measured (unwrapped)
    gear: np.ndarray     # rad
    seq: np.ndarray | None = None   # DAQ sequence numbers (from blocks), if any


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


def custom_data(path: str | Path) -> dict:
    """The ``custom_data`` of a bag folder's ``metadata.yaml`` as strings ({} if none)."""
    path = Path(path)
    meta = path / "metadata.yaml" if path.is_dir() else None
    if meta is None or not meta.is_file():
        return {}
    try:
        doc = yaml.safe_load(meta.read_text(encoding="utf-8")) or {}
        info = doc.get("rosbag2_bagfile_information", {}) or {}
        return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    except Exception:  # a metadata file we cannot parse: no custom data
        return {}


def _grating_names(path: Path, joints: Sequence[str] | None = None) -> Sequence[str]:
    """The (pinion, gear) joint names of the gratings: ``joints`` if given (``gear-twin
    analyze --joints``), else the recorder's ``gear_twin.joint_names`` metadata (a real
    rig's names, JSON), else the twin's."""
    if joints is not None:
        return tuple(joints)
    try:
        names = json.loads(custom_data(path).get("gear_twin.joint_names", "null"))
    except (TypeError, ValueError):
        names = None
    if isinstance(names, list) and len(names) == 2 and all(isinstance(n, str) for n in names):
        return tuple(names)
    return GRATING_NAMES


def _columns(td, topic: str, want: Sequence[str], key: str, path: Path) -> np.ndarray:
    """Columns of a JointState field ordered by joint ``want`` names (NaN if absent)."""
    names = list(td.fields.get("names", ()))
    missing = [n for n in want if n not in names]
    if missing:
        hint = (" (a rig's own names: gear-twin analyze --joints PINION,GEAR)"
                if topic == GRATINGS else "")
        raise DataError(f"bag {str(path)!r}: {topic} joint names {names} lack {missing}"
                        f"{hint}")
    arr = td.fields[key]
    out = np.full((len(td), len(want)), np.nan)
    for j, n in enumerate(want):
        i = names.index(n)
        if arr.ndim == 2 and arr.shape[1] > i:
            out[:, j] = arr[:, i]
    return out


def read_bag_data(path: str | Path, topics: Iterable[str] | None = None, *,
                  recover: bool = False, joints: Sequence[str] | None = None) -> BagData:
    """:func:`read_bag_data_strict`, with the cases of an incomplete bag made consistent:

    * a folder without ``metadata.yaml`` whose one MCAP file is *finished* is read from
      that file (with a warning), as the file's own path would be;
    * an *unfinished* MCAP file (writer killed, copy cut short: no end magic) is refused
      with the one line of :func:`gear_twin.io.bag.recover.unfinished_state` — still being
      written (lock held), nothing complete (stopped before the first flush), or N
      messages in complete chunks to analyse with ``recover`` — and with ``recover``
      those complete chunks are read (:func:`gear_twin.io.bag.recover.recover`) with a
      warning in ``BagData.warnings`` (``gear-twin analyze --recover`` opts in).

    Only regular files are opened (a FIFO in a bag folder is refused). ``joints``: the
    (pinion, gear) joint names of the gratings (default: the bag's metadata, else the
    twin's)."""

    path = Path(path)
    check_regular_files(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        files = mcap_files(path)
        if files and all(is_complete(f) for f in files):
            # a finished MCAP file without its metadata.yaml: read the file itself
            if len(files) > 1:
                raise DataError(f"bag {str(path)!r} has no metadata.yaml and "
                                f"{len(files)} MCAP files; analyse one file at a time")
            try:
                data = read_bag_data_strict(files[0], topics, joints=joints)
            except DataError as exc:      # name the folder the user gave
                raise DataError(str(exc).replace(repr(str(files[0])), repr(str(path)))
                                ) from None
            note = (f"bag {str(path)!r} has no metadata.yaml: read its MCAP file "
                    f"{files[0].name} directly (no custom data: tooth numbers from "
                    f"--teeth or the config)")
            return replace(data, path=str(path), warnings=data.warnings + (note,))
    if not recover:
        return read_bag_data_strict(path, topics, joints=joints)
    state = unfinished_state(path)
    if not state or "--recover" not in state:
        if state:                    # still being written, or nothing complete
            raise DataError(state)
        return read_bag_data_strict(path, topics, joints=joints)
    tmp = Path(tempfile.mkdtemp(prefix="gear_twin_recover_"))
    try:
        rec = recover_bag(path, tmp / "bag")
        data = read_bag_data_strict(tmp / "bag", topics, joints=joints)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    note = (f"bag {str(path)!r} is unfinished; analysed the "
            f"{sum(rec['messages'].values())} messages of its complete chunks "
            f"(gear_twin.io.bag.recover.recover)")
    return replace(data, path=str(path), warnings=data.warnings + (note,),
                   custom=custom_data(path) or data.custom)


def read_bag_data_strict(path: str | Path, topics: Iterable[str] | None = None, *,
                         joints: Sequence[str] | None = None) -> BagData:
    """Read the contract topics of a rosbag2 bag (MCAP or sqlite3) into arrays (SI).

    Decoding is :func:`gear_twin.io.bag.reader.read_bag`; this adds the contract's layout
    (joint names, fields) and sorts every series by its stamp (simulated time). The time
    of a sample is the message's header stamp. ``topics`` limits what is decoded
    (default: all contract topics present).

    Raises
    ------
    DataError : the bag is missing, unreadable, or a contract topic has the wrong type
        or layout (named in the message).
    """

    path = Path(path)
    check_regular_files(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file() and \
            not any(path.glob("*.mcap")):
        raise DataError(f"{str(path)!r} is not a rosbag2 directory (no metadata.yaml)")
    wanted = list(topics if topics is not None else CONTRACT_TOPICS)
    high = [t for t in wanted if t in HIGH_RATE_TOPICS]
    fast, slow = read_fast(path, high) if high else ({}, set())
    present = bag_counts(path)
    rest = [t for t in wanted if t not in fast and t in present]
    # (an empty list would mean "every topic" to the reader underneath)
    raw: dict = read_bag(path, topics=rest) if rest else {}
    for t, dec in fast.items():
        mt = TOPIC_TYPES[t]
        if mt == "sensor_msgs/msg/JointState":
            f = {"names": dec["names"], "position": dec["position"],
                 "velocity": dec["velocity"], "effort": dec["effort"]}
        elif mt == "geometry_msgs/msg/AccelStamped":
            f = {"linear": dec["values"][:, :3], "angular": dec["values"][:, 3:]}
        else:
            f = {k: dec["values"][:, i] for i, k in enumerate("xyz")}
        raw[t] = FastTopicData(dec["stamp"], f, mt)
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
        pos = _columns(td, GRATINGS, _grating_names(path, joints), "position", path)[o]
        g = Gratings(td.stamp[o], pos[:, 0], pos[:, 1])
    elif GRATINGS in wanted and present.get(GRATINGS_BLOCK):   # the rig's blocks
        bt, bp, bg, bs = read_grating_blocks(path, _grating_names(path, joints))
        if bt.size:
            g = Gratings(bt, bp, bg, bs)
    if DRIVE in raw and len(raw[DRIVE]):
        td = raw[DRIVE]
        o = order(td)
        v = _columns(td, DRIVE, DRIVE_NAMES, "velocity", path)[o]
        e = _columns(td, DRIVE, DRIVE_NAMES, "effort", path)[o]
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
        want = TRUTH_NAMES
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
    custom = custom_data(path)
    teeth, warnings = bag_teeth(custom)
    if custom.get(PARTIAL_KEY):
        warnings.append(f"bag {str(path)!r} is partial: {custom[PARTIAL_KEY]} "
                        f"({PARTIAL_KEY} in its metadata); the results cover only what "
                        f"was written")
    lost = _missing(custom)
    if lost:
        warnings.append(f"bag {str(path)!r}: {lost} ({MISSING_KEY} in its metadata)")
    return BagData(path=str(path), counts=counts, gratings=g, drive=d, lte=lte,
                   loa_accel=la, truth=tr, status=tuple(status), teeth=teeth,
                   custom=custom, warnings=tuple(warnings))


def _missing(custom: Mapping[str, str]) -> str:
    """The recorder's line on topics short of what their publishers sent ('' if none)."""
    try:
        lost = json.loads(custom.get(MISSING_KEY) or '{}')
        return missing_line(lost) if isinstance(lost, dict) else ''
    except (ValueError, KeyError, TypeError, AttributeError):
        return f"{MISSING_KEY} = {custom.get(MISSING_KEY)!r} is not readable"


def bag_teeth(custom: Mapping[str, str]) -> tuple[tuple[int, int] | None, list[str]]:
    """(z1, z2) from the ``gear_twin.teeth`` custom data ('22 59'), or None with a warning
    when the value is not two positive integers ('0 0', 'x')."""
    text = custom.get(TEETH_KEY)
    if text is None:
        return None, []
    nums = re.findall(r"-?\d+", text)
    if len(nums) == 2 and min(int(x) for x in nums) >= 1 and \
            re.fullmatch(r"\s*\d+[\s,;/]+\d+\s*", text):
        return (int(nums[0]), int(nums[1])), []
    return None, [f"metadata {TEETH_KEY} = {text!r} is not two positive tooth numbers: "
                  f"ignored"]
