"""Bulk decoding of the high-rate topics' CDR messages (numpy, no per-message objects).

A twin stream (gratings, drive, truth: JointState; LOA acceleration: AccelStamped; LTE:
PointStamped) has one message per simulation step, every message laid out alike: the same
length, frame_id, joint names and sequence lengths. Such messages are stacked into one
byte array and the stamp (bytes 4..12: int32 sec, uint32 nanosec, t = sec + 10⁻⁹ nanosec)
and the float64 arrays are read at fixed offsets. XCDR1 aligns each primitive of n bytes to
a multiple of n counted from the end of the 4-byte encapsulation header. Anything else
(another layout, big-endian data, a message that differs) falls back to the general
decoder, :func:`gear_twin.io.bag.reader.read_bag`.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence

import numpy as np

from gear_twin.errors import DataError
from gear_twin.io.bag.reader import open_reader
from gear_twin.io.topics import TOPIC_TYPES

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


def decode_uniform(raws: list, msgtype: str) -> dict | None:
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


def read_fast(path: Path, topics: Sequence[str]) -> tuple[dict, set]:
    """Stamps and arrays of the high-rate topics, decoded in bulk; returns (per-topic
    arrays, topics that need the general decoder). Spot-checked against rosbags'
    decoder (first, middle, last message)."""

    raws: dict[str, list] = {}
    types: dict[str, str] = {}
    reader = open_reader(path)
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
            dec = decode_uniform(lst, types[topic])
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
class FastTopicData:
    """A TopicData look-alike for the bulk-decoded topics."""

    stamp: np.ndarray
    fields: dict
    msgtype: str

    def __len__(self) -> int:
        return int(self.stamp.size)
