"""Reading rosbag2 bags (MCAP or sqlite3) into numpy arrays, without rclpy.

:func:`open_reader` opens a bag with ``rosbags`` ``AnyReader`` (one-line
:class:`~gear_twin.errors.DataError` for a missing, unfinished or corrupt bag);
:func:`read_bag` decodes every message, the result per topic a :class:`TopicData` of numpy
arrays (stamps, positions, …) for the twin's types and the decoded messages for any other
type. :func:`bag_counts` and :func:`bag_info` read the index only;
:func:`mcap_ros2_counts` decodes a bag with the independent ``mcap-ros2-support`` decoder
(what Foxglove-style tools use). Bag times are int nanoseconds, stamps seconds.

Example
-------
>>> import tempfile, pathlib
>>> from gear_twin.io.bag.messages import joint_state
>>> from gear_twin.io.bag.writer import BagWriter
>>> bag = pathlib.Path(tempfile.mkdtemp()) / 'demo'
>>> with BagWriter(bag) as w:
...     _ = w.add_topic('/rig/gratings', 'sensor_msgs/msg/JointState')
...     for i in range(3):
...         w.write_message('/rig/gratings', i * 1000,
...                         joint_state(i * 1000, ('pinion', 'gear'), position=(i, 2 * i)))
>>> read_bag(bag)['/rig/gratings'].field('position')[:, 1].tolist()
[0.0, 2.0, 4.0]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Iterable

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from gear_twin.errors import DataError
from gear_twin.io.bag.messages import typestore
from gear_twin.io.bag.ownership import check_regular_files
from gear_twin.io.bag.recover import unfinished_state


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class TopicData:
    """Every message of one topic, as arrays.

    ``log_time_ns`` — bag time (int64 ns); ``stamp`` — header / clock stamp in s (the bag
    time where the type has none); ``fields`` — per-type arrays:

    * JointState: ``names`` (of the first message), ``position``, ``velocity``,
      ``effort`` (N×J in the order of ``names``, resolved per message by joint name;
      NaN where a message lacks a joint or had fewer entries);
    * PointStamped: ``x``, ``y``, ``z``; AccelStamped: ``linear``, ``angular`` (N×3);
    * DiagnosticArray: ``statuses`` (per message a list of dicts with ``name``,
      ``level``, ``message``, ``hardware_id``, ``values`` dict); Header: ``frame_id``;
    * anything else: ``messages`` (the decoded rosbags objects).
    """

    topic: str
    msgtype: str
    log_time_ns: np.ndarray
    stamp: np.ndarray
    fields: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.log_time_ns.size)

    def field(self, name: str) -> Any:
        try:
            return self.fields[name]
        except KeyError:
            raise DataError(f'topic {self.topic} ({self.msgtype}) has no field {name!r}; '
                            f'has: {", ".join(self.fields)}') from None

    def statuses(self, name: str | None = None) -> list[dict[str, Any]]:
        """DiagnosticArray topics: one flat dict per status (``stamp`` added), optionally
        only the statuses called ``name``."""
        out = []
        for st, sts in zip(self.stamp, self.fields.get('statuses', ())):
            for s in sts:
                if name is None or s['name'] == name:
                    out.append(dict(s, stamp=float(st)))
        return out


def _stamp_of(msg: Any) -> int | None:
    hdr = getattr(msg, 'header', None)
    t = hdr.stamp if hdr is not None else getattr(msg, 'clock', None)
    if t is None:
        t = getattr(msg, 'stamp', None)
    return None if t is None else int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _ragged(rows: list[np.ndarray]) -> np.ndarray:
    width = max((r.size for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def _by_name(msg: Any, key: str, names: tuple) -> np.ndarray:
    """``msg.<key>`` in the order of ``names`` (NaN for a joint the message lacks or a
    message whose names do not match its values)."""
    vals = np.asarray(getattr(msg, key), dtype=float)
    own = tuple(msg.name)
    if own == names or not vals.size:
        return vals
    if len(own) != vals.size or len(set(own)) != len(own):
        return np.full(len(names), np.nan)
    pos = {n: i for i, n in enumerate(own)}
    return np.array([vals[pos[n]] if n in pos else np.nan for n in names])


def _collect(topic: str, msgtype: str, log: list[int], msgs: list[Any]) -> TopicData:
    stamps = [_stamp_of(m) for m in msgs]
    stamp = np.array([(s if s is not None else lt) for s, lt in zip(stamps, log)],
                     dtype=np.float64) * 1e-9
    f: dict[str, Any] = {}
    if msgtype == 'sensor_msgs/msg/JointState':
        # columns follow the first message's names; a message naming its joints in
        # another order is reordered by name, one lacking a name gets NaN there
        names = tuple(msgs[0].name) if msgs else ()
        f['names'] = names
        for key in ('position', 'velocity', 'effort'):
            f[key] = _ragged([_by_name(m, key, names) for m in msgs])
    elif msgtype == 'geometry_msgs/msg/PointStamped':
        for key in 'xyz':
            f[key] = np.array([getattr(m.point, key) for m in msgs], dtype=float)
    elif msgtype == 'geometry_msgs/msg/AccelStamped':
        f['linear'] = np.array([(m.accel.linear.x, m.accel.linear.y, m.accel.linear.z)
                                for m in msgs], dtype=float).reshape(-1, 3)
        f['angular'] = np.array([(m.accel.angular.x, m.accel.angular.y, m.accel.angular.z)
                                 for m in msgs], dtype=float).reshape(-1, 3)
    elif msgtype == 'diagnostic_msgs/msg/DiagnosticArray':
        f['statuses'] = [[{'name': s.name, 'level': int(s.level), 'message': s.message,
                           'hardware_id': s.hardware_id,
                           'values': {kv.key: kv.value for kv in s.values}}
                          for s in m.status] for m in msgs]
    elif msgtype == 'std_msgs/msg/Header':
        f['frame_id'] = [m.frame_id for m in msgs]
    elif msgtype != 'rosgraph_msgs/msg/Clock':
        f['messages'] = msgs
    return TopicData(topic, msgtype, np.asarray(log, dtype=np.int64), stamp, f)


#: schema encodings of ROS 2 messages (the ones the rosbags reader decodes)
ROS2_SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')


def foreign_encodings(path: str | Path) -> str:
    """'' or one line naming the first channel of the bag's MCAP file(s) whose encoding is
    not ROS 2 (CDR messages, ros2msg / ros2idl schemas), e.g. a protobuf bag."""
    path = Path(path)
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    for f in files:
        try:
            with open(f, 'rb') as fh:
                summary = make_reader(fh).get_summary()
        except Exception:
            continue
        if summary is None:
            continue
        for ch in summary.channels.values():
            sch = summary.schemas.get(ch.schema_id)
            enc = sch.encoding if sch is not None else ''
            if ch.message_encoding != 'cdr' or (sch is not None and
                                                enc not in ROS2_SCHEMA_ENCODINGS):
                return (f'not ros2 data: topic {ch.topic!r} has schema encoding '
                        f'{enc or "(none)"!r} and message encoding '
                        f'{ch.message_encoding!r} (gear_twin reads ROS 2 bags: cdr messages, '
                        f'ros2msg / ros2idl schemas)')
    return ''


def open_reader(path: str | Path):
    """The opened ``rosbags`` ``AnyReader`` of the bag at ``path`` (Jazzy type store):
    ``.connections``, ``.messages(connections=...)``, ``.deserialize(raw, type)``; the
    caller closes it. Raises :class:`~gear_twin.errors.DataError` (one line) when the bag
    is missing, not made of regular files, of a foreign encoding, or cannot be opened;
    the unfinished-bag hint is :func:`gear_twin.io.bag.contract.read_bag_data`'s."""
    path = Path(path)
    if not path.exists():
        raise DataError(f'bag {str(path)!r} does not exist')
    check_regular_files(path)
    try:
        reader = AnyReader([path], default_typestore=typestore())
        reader.open()
    except Exception as exc:  # rosbags raises AnyReaderError / ReaderError / OSError
        foreign = foreign_encodings(path)
        if foreign:
            raise DataError(f'cannot open bag {str(path)!r}: {foreign}') from None
        state = unfinished_state(path)
        if state:
            raise DataError(state) from None
        text = str(exc).split('\n')[0] or type(exc).__name__
        raise DataError(f'cannot open bag {str(path)!r}: {text}') from None
    return reader


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, TopicData]:
    """Decode the bag at ``path`` (rosbags ``AnyReader``); ``topics``: only these.

    Returns ``{topic: TopicData}`` in bag-time order per topic (only the topics the bag
    has: none of ``topics`` present gives ``{}``). Raises
    :class:`~gear_twin.errors.DataError` for a missing, unfinished or corrupt bag.
    """
    path = Path(path)
    reader = open_reader(path)
    wanted = set(topics) if topics is not None else None
    try:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        per: dict[str, tuple[str, list[int], list[Any]]] = {
            c.topic: (c.msgtype, [], []) for c in conns}
        # (rosbags reads an empty connection list as "every connection")
        for conn, t, raw in (reader.messages(connections=conns) if conns else ()):
            entry = per[conn.topic]
            entry[1].append(t)
            entry[2].append(reader.deserialize(raw, conn.msgtype))
    except DataError:
        raise
    except Exception as exc:
        raise DataError(f'bag {str(path)!r} is corrupt: {exc}') from None
    finally:
        reader.close()
    return {topic: _collect(topic, mt, log, msgs) for topic, (mt, log, msgs) in per.items()}


def bag_counts(path: str | Path) -> dict[str, int]:
    """Per-topic message counts of a bag, from its index (no decoding)."""
    reader = open_reader(Path(path))
    try:
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
        return counts
    finally:
        reader.close()


def mcap_ros2_counts(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, int]:
    """Decode every message (of ``topics``, default all) of the bag's MCAP file(s) with
    ``mcap-ros2-support``; returns the per-topic counts of decoded messages."""

    path = Path(path)
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    if not files:
        raise DataError(f'{str(path)!r}: no .mcap file')
    counts: dict[str, int] = {}
    for f in files:
        with open(f, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, _decoded in reader.iter_decoded_messages(
                    topics=list(topics) if topics is not None else None):
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def bag_info(path: str | Path) -> dict[str, Any]:
    """Topics, types, counts, start and duration (s) of a bag, and its custom data."""
    path = Path(path)
    reader = open_reader(path)
    try:
        topics = {}
        for c in reader.connections:
            topics.setdefault(c.topic, {'type': c.msgtype, 'count': 0})
            topics[c.topic]['count'] += int(c.msgcount)
        start, end = reader.start_time, reader.end_time - 1   # end_time is exclusive
    finally:
        reader.close()
    custom = None
    meta = path / 'metadata.yaml'
    if meta.is_file():
        info = yaml.safe_load(meta.read_text()).get('rosbag2_bagfile_information', {})
        custom = info.get('custom_data')
    ok = start is not None and end is not None and end >= start
    return {'bag': str(path), 'topics': topics,
            'start_s': start * 1e-9 if ok else math.nan,
            'duration_s': (end - start) * 1e-9 if ok else 0.0,
            'custom_data': custom or {}}
