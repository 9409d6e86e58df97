"""rosbag2 directories with MCAP storage: a streaming writer and numpy readers (no rclpy).

Writing (:class:`BagWriter`)
    Serialized CDR messages (as a ``raw=True`` subscription delivers them, or serialized
    here from ``rosbags`` message objects) go into ``<bag>/<name>_0.mcap`` through
    :class:`McapStream` (a lean MCAP writer, ~5x cheaper per message than the ``mcap``
    package's): ros2 profile, ``ros2msg`` schemas with their dependencies (from the
    ``rosbags`` Jazzy type store), one channel per topic with its offered QoS, zstd chunks
    of ``chunk_size`` bytes. :meth:`BagWriter.flush` closes the open chunk and hands
    everything to the operating system — what was flushed survives a SIGKILL of the
    writing process (see :func:`recover`). :meth:`BagWriter.close` writes the MCAP summary
    and the rosbag2 ``metadata.yaml`` (version 9, per-topic message counts); only a bag
    closed this way is complete.

Reading (:func:`read_bag`)
    ``rosbags`` ``AnyReader`` decodes every message; the result per topic is a
    :class:`TopicData` of numpy arrays (stamps, positions, …) for the twin's types, and the
    decoded messages for any other type. :func:`mcap_ros2_counts` decodes a bag with the
    independent ``mcap-ros2-support`` decoder (what Foxglove-style tools use).

Times are int nanoseconds. The twin records *simulated* time: the log time of a stamped
message is its header stamp (see :func:`stamp_ns_from_cdr`).

Example
-------
>>> import tempfile, pathlib
>>> from gear_twin.io.bag.bagio import BagWriter, read_bag, joint_state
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

import io
import math
import os
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import lz4.frame
import numpy as np
import yaml
import zstandard
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from gear_twin.errors import DataError

#: chunk size (bytes, uncompressed) of the MCAP writer
DEFAULT_CHUNK_SIZE = 1 << 20
_TIME = struct.Struct('<iI')


# --------------------------------------------------------------------------- type store
_TYPESTORE = None


def typestore():
    """The ``rosbags`` type store of ROS 2 Jazzy (cached)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def stamp_ns_from_cdr(data: bytes | memoryview) -> int:
    """The stamp (ns) of a serialized message whose first field is a
    ``builtin_interfaces/Time`` (any type in :data:`gear_twin.io.topics.STAMP_FIRST_TYPES`):
    bytes 4..12 after the CDR encapsulation header. Little-endian payloads only."""
    if len(data) < 12 or data[1] != 1:
        raise DataError('serialized message too short or not little-endian CDR')
    sec, nsec = _TIME.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def ns_to_stamp(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a time in ns (floor division, nanosec in [0, 1e9))."""
    ns = int(ns)
    return ns // 1_000_000_000, ns % 1_000_000_000


def seconds_to_ns(t: float) -> int:
    """Round a time in s to int ns."""
    return int(round(float(t) * 1e9))


# --------------------------------------------------------------------------- messages
def _time(ns: int):
    Time = typestore().types['builtin_interfaces/msg/Time']
    sec, nsec = ns_to_stamp(ns)
    return Time(sec=sec, nanosec=nsec)


def _header(ns: int, frame_id: str = 'rig'):
    return typestore().types['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame_id)


def joint_state(stamp_ns: int, names: Sequence[str], position: Sequence[float] = (),
                velocity: Sequence[float] = (), effort: Sequence[float] = (),
                frame_id: str = 'rig'):
    """A ``sensor_msgs/msg/JointState`` (rosbags object) for :meth:`BagWriter.write_message`."""
    JS = typestore().types['sensor_msgs/msg/JointState']
    return JS(header=_header(stamp_ns, frame_id), name=list(names),
              position=np.asarray(position, dtype=np.float64),
              velocity=np.asarray(velocity, dtype=np.float64),
              effort=np.asarray(effort, dtype=np.float64))


def clock(stamp_ns: int):
    """A ``rosgraph_msgs/msg/Clock`` (rosbags object)."""
    return typestore().types['rosgraph_msgs/msg/Clock'](clock=_time(stamp_ns))


def point_stamped(stamp_ns: int, x: float, y: float, z: float, frame_id: str = 'rig'):
    t = typestore().types
    return t['geometry_msgs/msg/PointStamped'](
        header=_header(stamp_ns, frame_id), point=t['geometry_msgs/msg/Point'](x=x, y=y, z=z))


def diagnostic_array(stamp_ns: int, statuses: Iterable[Mapping[str, Any]],
                     frame_id: str = 'rig'):
    """A ``diagnostic_msgs/msg/DiagnosticArray``; each status a mapping with ``name``,
    ``values`` (mapping or (key, value) pairs) and optional ``level`` (0 OK, 1 WARN,
    2 ERROR), ``message``, ``hardware_id``."""
    t = typestore().types
    KV = t['diagnostic_msgs/msg/KeyValue']
    out = []
    for s in statuses:
        vals = s.get('values', ())
        items = vals.items() if isinstance(vals, Mapping) else vals
        out.append(t['diagnostic_msgs/msg/DiagnosticStatus'](
            level=int(s.get('level', 0)),
            name=str(s['name']), message=str(s.get('message', '')),
            hardware_id=str(s.get('hardware_id', '')),
            values=[KV(key=str(k), value=str(v)) for k, v in items]))
    return t['diagnostic_msgs/msg/DiagnosticArray'](header=_header(stamp_ns, frame_id),
                                                     status=out)


def serialize(msg: Any, msgtype: str | None = None) -> bytes:
    """CDR bytes (little endian, with the encapsulation header) of a rosbags message."""
    msgtype = msgtype or msg.__msgtype__
    return bytes(typestore().serialize_cdr(msg, msgtype))


# --------------------------------------------------------------------------- QoS
def qos_profile(*, reliable: bool = True, depth: int = 1000,
                transient_local: bool = False, keep_all: bool = False) -> dict[str, Any]:
    """An offered-QoS entry in the rosbag2 metadata version-9 layout."""
    infinite = {'sec': 2147483647, 'nsec': 4294967295}
    return {
        'history': 'keep_all' if keep_all else 'keep_last',
        'depth': int(depth),
        'reliability': 'reliable' if reliable else 'best_effort',
        'durability': 'transient_local' if transient_local else 'volatile',
        'deadline': dict(infinite), 'lifespan': dict(infinite),
        'liveliness': 'automatic', 'liveliness_lease_duration': dict(infinite),
        'avoid_ros_namespace_conventions': False,
    }


# --------------------------------------------------------------------------- MCAP records
MCAP_MAGIC = b'\x89MCAP0\r\n'
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_REC = struct.Struct('<BQ')                 # opcode, content length
_MSG = struct.Struct('<BQHIQQ')             # a Message record's opcode .. publish_time


def _string(text: str) -> bytes:
    b = text.encode()
    return _U32.pack(len(b)) + b


def _record(op: int, content: bytes) -> bytes:
    return _REC.pack(op, len(content)) + content


def _str_map(m: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in m.items())
    return _U32.pack(len(body)) + body


class McapStream:
    """A minimal MCAP (v0) writer for ROS 2: what :class:`BagWriter` needs, about five
    times cheaper per message than the ``mcap`` package's writer (one ``struct.pack``
    and a bytearray append per message).

    Layout: header; schema and channel records in the data section as they are
    registered (so a file cut after a flush is readable up to its last complete chunk);
    chunks (``zstd`` / ``lz4`` / uncompressed) each followed by its message indexes;
    metadata; data end; summary (schemas, channels, statistics, chunk indexes, metadata
    index, summary offsets); footer. CRCs are not computed (0 = "not present", allowed by
    the specification).
    """

    def __init__(self, stream, *, chunk_size: int, compression: str, library: str) -> None:
        self.f = stream
        self.chunk_size = int(chunk_size)
        self.compression = compression
        if compression == 'zstd':
            self._compress = zstandard.ZstdCompressor(level=1).compress
        elif compression == 'lz4':
            self._compress = lz4.frame.compress
        else:
            self._compress = None
        self.pos = 0
        self.schemas: list[bytes] = []
        self.channels: list[bytes] = []
        self.chunk_indexes: list[bytes] = []
        self.meta_records: list[tuple[int, int, str]] = []
        self.channel_counts: dict[int, int] = {}
        self.count = 0
        self.start = None
        self.end = None
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}
        self._c_start = None
        self._c_end = None
        self._write(MCAP_MAGIC)
        self._write(_record(0x01, _string('ros2') + _string(library)))

    def _write(self, data: bytes) -> None:
        self.f.write(data)
        self.pos += len(data)

    def schema(self, sid: int, name: str, encoding: str, data: bytes) -> None:
        rec = _record(0x03, _U16.pack(sid) + _string(name) + _string(encoding) +
                      _U32.pack(len(data)) + data)
        self.schemas.append(rec)
        self._write(rec)

    def channel(self, cid: int, sid: int, topic: str, encoding: str,
                metadata: Mapping[str, str]) -> None:
        rec = _record(0x04, _U16.pack(cid) + _U16.pack(sid) + _string(topic) +
                      _string(encoding) + _str_map(metadata))
        self.channels.append(rec)
        self.channel_counts.setdefault(cid, 0)
        self._write(rec)

    def message(self, cid: int, seq: int, log_time: int, publish_time: int,
                data: bytes) -> None:
        chunk = self._chunk
        idx = self._index.get(cid)
        if idx is None:
            idx = self._index[cid] = []
        idx.append(log_time)
        idx.append(len(chunk))
        chunk += _MSG.pack(0x05, 22 + len(data), cid, seq & 0xFFFFFFFF, log_time,
                           publish_time)
        chunk += data
        self.channel_counts[cid] += 1
        self.count += 1
        if self._c_start is None or log_time < self._c_start:
            self._c_start = log_time
        if self._c_end is None or log_time > self._c_end:
            self._c_end = log_time
        if len(chunk) >= self.chunk_size:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk (if it has messages) and its message indexes."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        data = self._compress(raw) if self._compress else raw
        comp = self.compression if self._compress else ''
        c0, c1 = self._c_start, self._c_end
        start = self.pos
        self._write(_record(0x06, _U64.pack(c0) + _U64.pack(c1) + _U64.pack(len(raw)) +
                            _U32.pack(0) + _string(comp) + _U64.pack(len(data)) + data))
        chunk_len = self.pos - start
        offsets = []
        idx_start = self.pos
        for cid, entries in self._index.items():
            offsets.append((cid, self.pos))
            body = struct.pack(f'<{len(entries)}Q', *entries)
            self._write(_record(0x07, _U16.pack(cid) + _U32.pack(len(body)) + body))
        idx_len = self.pos - idx_start
        omap = b''.join(_U16.pack(c) + _U64.pack(o) for c, o in offsets)
        self.chunk_indexes.append(_record(
            0x08, _U64.pack(c0) + _U64.pack(c1) + _U64.pack(start) + _U64.pack(chunk_len) +
            _U32.pack(len(omap)) + omap + _U64.pack(idx_len) + _string(comp) +
            _U64.pack(len(data)) + _U64.pack(len(raw))))
        self.start = c0 if self.start is None else min(self.start, c0)
        self.end = c1 if self.end is None else max(self.end, c1)
        self._chunk = bytearray()
        self._index = {}
        self._c_start = self._c_end = None

    def metadata(self, name: str, values: Mapping[str, str]) -> None:
        self.close_chunk()
        start = self.pos
        self._write(_record(0x0C, _string(name) + _str_map(values)))
        self.meta_records.append((start, self.pos - start, name))

    def finish(self) -> None:
        """Close the chunk, write data end, the summary and the footer."""
        self.close_chunk()
        self._write(_record(0x0F, _U32.pack(0)))
        summary_start = self.pos
        groups = []

        def group(op: int, records: list[bytes]) -> None:
            if records:
                g0 = self.pos
                for r in records:
                    self._write(r)
                groups.append((op, g0, self.pos - g0))

        group(0x03, self.schemas)
        group(0x04, self.channels)
        cc = b''.join(_U16.pack(c) + _U64.pack(n) for c, n in sorted(self.channel_counts.items()))
        stats = _record(0x0B, _U64.pack(self.count) + _U16.pack(len(self.schemas)) +
                        _U32.pack(len(self.channels)) + _U32.pack(0) +
                        _U32.pack(len(self.meta_records)) + _U32.pack(len(self.chunk_indexes)) +
                        _U64.pack(self.start or 0) + _U64.pack(self.end or 0) +
                        _U32.pack(len(cc)) + cc)
        group(0x0B, [stats])
        group(0x08, self.chunk_indexes)
        group(0x0D, [_record(0x0D, _U64.pack(o) + _U64.pack(n) + _string(name))
                     for o, n, name in self.meta_records])
        offsets_start = self.pos
        for op, g0, glen in groups:
            self._write(_record(0x0E, bytes([op]) + _U64.pack(g0) + _U64.pack(glen)))
        self._write(_record(0x02, _U64.pack(summary_start) + _U64.pack(offsets_start) +
                            _U32.pack(0)))
        self._write(MCAP_MAGIC)


# --------------------------------------------------------------------------- writer
@dataclass
class _Topic:
    name: str
    msgtype: str
    channel_id: int
    qos: list[dict[str, Any]]
    digest: str
    count: int = 0


class BagWriter:
    """Streaming writer of a rosbag2 directory with one MCAP file.

    Parameters
    ----------
    path : the bag directory to create (must not exist unless ``overwrite``).
    compression : ``'zstd'`` (default), ``'lz4'`` or ``'none'`` (per chunk).
    chunk_size : uncompressed bytes per chunk (a chunk is also closed by :meth:`flush`).
    overwrite : replace an existing *bag* directory (never a folder that is not a bag).
    """

    def __init__(self, path: str | Path, *, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, overwrite: bool = False) -> None:
        self.path = Path(path)
        if compression not in ('zstd', 'lz4', 'none', ''):
            raise DataError(f'compression {compression!r}: must be zstd, lz4 or none')
        if self.path.exists():
            is_bag = (self.path / 'metadata.yaml').is_file() or \
                any(self.path.glob('*.mcap'))
            if not overwrite:
                raise DataError(f'output bag {str(self.path)!r} already exists')
            if not is_bag and any(self.path.iterdir()):
                raise DataError(f'output {str(self.path)!r} exists and is not a bag; '
                                f'not overwriting')
            shutil.rmtree(self.path)
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise DataError(f'cannot create bag folder {str(self.path)!r}: '
                            f'{exc.strerror}') from None
        self.compression = compression if compression != '' else 'none'
        self.file = self.path / f'{self.path.name}_0.mcap'
        self._stream = open(self.file, 'wb')
        self._mcap = McapStream(self._stream, chunk_size=int(chunk_size),
                                compression=self.compression,
                                library='gear_twin bagio')
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self.closed = False
        self.flushes = 0

    # ------------------------------------------------------------------ topics
    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence[Mapping] | None = None,
                  msgdef: str | None = None) -> int:
        """Register ``topic`` of ``msgtype`` (``pkg/msg/Type``); returns the channel id.
        The schema text comes from the Jazzy type store unless ``msgdef`` is given."""
        if topic in self._topics:
            t = self._topics[topic]
            if t.msgtype != msgtype:
                raise DataError(f'topic {topic!r} already registered as {t.msgtype}')
            return t.channel_id
        ts = typestore()
        if msgdef is None:
            try:
                msgdef, _ = ts.generate_msgdef(msgtype, ros_version=2)
            except Exception as exc:  # rosbags raises TypesysError for unknown types
                raise DataError(f'message type {msgtype!r} is unknown to the Jazzy type '
                                f'store: {exc}') from None
        try:
            digest = ts.hash_rihs01(msgtype)
        except Exception:
            digest = ''
        if msgtype not in self._schemas:
            sid = len(self._schemas) + 1
            self._mcap.schema(sid, msgtype, 'ros2msg', msgdef.encode())
            self._schemas[msgtype] = sid
        qos_list = [dict(q) for q in (qos if qos is not None else [qos_profile()])]
        cid = len(self._topics) + 1
        self._mcap.channel(cid, self._schemas[msgtype], topic, 'cdr',
                           {'offered_qos_profiles': yaml.safe_dump(qos_list, sort_keys=False)})
        self._topics[topic] = _Topic(topic, msgtype, cid, qos_list, digest)
        return cid

    @property
    def topics(self) -> dict[str, str]:
        """topic -> type of the registered topics."""
        return {k: v.msgtype for k, v in self._topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {k: v.count for k, v in self._topics.items()}

    # ------------------------------------------------------------------ write
    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of a registered topic."""
        t = self._topics.get(topic)
        if t is None:
            raise DataError(f'topic {topic!r} is not registered in bag {str(self.path)!r}')
        if self.closed:
            raise DataError(f'bag {str(self.path)!r} is closed')
        self._mcap.message(t.channel_id, t.count, log_time_ns,
                           log_time_ns if publish_time_ns is None else publish_time_ns,
                           data if isinstance(data, bytes) else bytes(data))
        t.count += 1

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Serialize a rosbags message object and append it."""
        self.write(topic, log_time_ns, serialize(msg, self._topics[topic].msgtype
                                                 if topic in self._topics else None))

    def flush(self, fsync: bool = False) -> None:
        """Close the open chunk and pass all buffered bytes to the OS (``fsync``: also to
        the disk). Everything written before survives a crash of this process."""
        if self.closed:
            return
        self._mcap.close_chunk()
        self._stream.flush()
        if fsync:
            os.fsync(self._stream.fileno())
        self.flushes += 1

    # ------------------------------------------------------------------ close
    @property
    def start_ns(self) -> int | None:
        """Earliest bag time written so far (ns; the open chunk included)."""
        m = self._mcap
        vals = [v for v in (m.start, m._c_start) if v is not None]
        return min(vals) if vals else None

    @property
    def end_ns(self) -> int | None:
        m = self._mcap
        vals = [v for v in (m.end, m._c_end) if v is not None]
        return max(vals) if vals else None

    def metadata(self, custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
        """The rosbag2 ``metadata.yaml`` content (version 9) for what was written."""
        start = self.start_ns or 0
        duration = (self.end_ns - start) if self.end_ns is not None else 0
        total = sum(t.count for t in self._topics.values())
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'relative_file_paths': [self.file.name],
            'duration': {'nanoseconds': int(duration)},
            'starting_time': {'nanoseconds_since_epoch': int(start)},
            'message_count': int(total),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.digest},
                 'message_count': int(t.count)}
                for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',      # chunk compression is inside the MCAP file
            'files': [{'path': self.file.name,
                       'starting_time': {'nanoseconds_since_epoch': int(start)},
                       'duration': {'nanoseconds': int(duration)},
                       'message_count': int(total)}],
            'custom_data': dict(custom_data) if custom_data else None,
            'ros_distro': 'jazzy',
        }}

    def close(self, custom_data: Mapping[str, str] | None = None) -> dict[str, int]:
        """Finish the MCAP file (summary, footer), write ``metadata.yaml``; returns the
        per-topic counts. Safe to call twice."""
        if self.closed:
            return self.counts
        meta = self.metadata(custom_data)
        text = yaml.safe_dump(meta, sort_keys=False)
        self._mcap.metadata('rosbag2', {'serialized_metadata': text})
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text)
        os.replace(tmp, self.path / 'metadata.yaml')
        self.closed = True
        return self.counts

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# --------------------------------------------------------------------------- recovery
def recover(path: str | Path, out: str | Path | None = None) -> dict[str, Any]:
    """Rebuild a complete bag from an unfinished or damaged one (writer killed, no
    metadata.yaml, a cut copy).

    Reads the MCAP file(s) of ``path`` record by record up to the first unreadable record
    (every chunk flushed before a crash is complete) and writes the readable messages to
    ``out`` (default: ``<path>-recovered``) as a finished bag. The first copy of each
    schema / channel wins (the summary at the end of a finished file repeats them); a
    schema whose text is damaged is replaced by the Jazzy type store's definition of the
    same type, or its topic is skipped (listed in ``skipped_topics``); types of the
    Jazzy type store always get its definition. Returns the bag,
    the per-topic counts, ``stopped_at`` (why reading ended, '' for a clean end) and the
    skipped topics. Raises :class:`~gear_twin.errors.DataError` (one line) when nothing
    can be read.

    Recovery command: ``python -c "from gear_twin.io.bag.bagio import recover;
    print(recover('bags/run1'))"`` (writes ``bags/run1-recovered``).
    """

    src = Path(path)
    if not src.exists():
        raise DataError(f'bag {str(src)!r} does not exist')
    files = sorted(src.glob('*.mcap')) if src.is_dir() else [src]
    if not files:
        raise DataError(f'{str(src)!r}: no .mcap file to recover')
    dst = Path(out) if out is not None else src.with_name(src.name + '-recovered')
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    stopped = ''
    for f in files:
        try:
            data = f.read_bytes()
        except OSError as exc:
            raise DataError(f'cannot read {str(f)!r}: {exc.strerror}') from None
        try:
            for rec in StreamReader(io.BytesIO(data), skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas.setdefault(rec.id, rec)
                elif isinstance(rec, Channel):
                    channels.setdefault(rec.id, rec)
                elif isinstance(rec, Message):
                    messages.append(rec)
        except Exception as exc:  # truncated / corrupt tail: keep what was complete
            stopped = f'{f.name}: {type(exc).__name__}: {exc}'.split('\n')[0]
    if not channels:
        raise DataError(f'bag {str(src)!r}: nothing recoverable ({stopped or "no channels"})')
    ts = typestore()
    topics: dict[int, tuple[str, str, str | None, list | None]] = {}
    skipped: dict[str, str] = {}
    for cid, ch in channels.items():
        sch = schemas.get(ch.schema_id)
        msgtype = sch.name if sch is not None else ''
        msgdef: str | None = None
        if msgtype not in ts.types:         # a foreign type: keep its recorded text
            try:
                msgdef = sch.data.decode() if sch is not None else None
            except UnicodeDecodeError:
                msgdef = None
            if not msgdef:
                skipped[ch.topic] = f'schema of {msgtype or "?"} unreadable'
                continue
        try:
            qos = yaml.safe_load(ch.metadata.get('offered_qos_profiles', '') or '[]') or None
        except yaml.YAMLError:
            qos = None
        topics[cid] = (ch.topic, msgtype, msgdef, qos if isinstance(qos, list) else None)
    writer = BagWriter(dst)
    counts: dict[str, int] = {}
    try:
        for cid, (topic, msgtype, msgdef, qos) in topics.items():
            try:
                writer.add_topic(topic, msgtype, qos=qos, msgdef=msgdef)
            except DataError as exc:
                skipped[topic] = str(exc)
        for m in messages:
            t = topics.get(m.channel_id)
            if t is None or t[0] in skipped:
                continue
            writer.write(t[0], m.log_time, m.data, m.publish_time)
    finally:
        counts = writer.close({'gear_twin.recovered_from': str(src),
                               'gear_twin.recovery_stopped_at': stopped})
    return {'bag': str(dst), 'messages': {k: v for k, v in counts.items() if v},
            'stopped_at': stopped, 'skipped_topics': skipped}


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class TopicData:
    """Every message of one topic, as arrays.

    ``log_time_ns`` — bag time (int64 ns); ``stamp`` — header / clock stamp in s (the bag
    time where the type has none); ``fields`` — per-type arrays:

    * JointState: ``names`` (of the first message), ``position``, ``velocity``,
      ``effort`` (N×J, NaN where a message had fewer entries);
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


def _collect(topic: str, msgtype: str, log: list[int], msgs: list[Any]) -> TopicData:
    stamps = [_stamp_of(m) for m in msgs]
    stamp = np.array([(s if s is not None else lt) for s, lt in zip(stamps, log)],
                     dtype=np.float64) * 1e-9
    f: dict[str, Any] = {}
    if msgtype == 'sensor_msgs/msg/JointState':
        f['names'] = tuple(msgs[0].name) if msgs else ()
        for key in ('position', 'velocity', 'effort'):
            f[key] = _ragged([np.asarray(getattr(m, key), dtype=float) for m in msgs])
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


def _open_reader(path: Path):
    if not path.exists():
        raise DataError(f'bag {str(path)!r} does not exist')
    try:
        reader = AnyReader([path], default_typestore=typestore())
        reader.open()
    except Exception as exc:  # rosbags raises AnyReaderError / ReaderError / OSError
        hint = '' if (path / 'metadata.yaml').exists() or not path.is_dir() else \
            ' (no metadata.yaml: an unfinished recording? try gear_twin.io.bag.bagio.recover)'
        raise DataError(f'cannot open bag {str(path)!r}: {exc}{hint}') from None
    return reader


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, TopicData]:
    """Decode the bag at ``path`` (rosbags ``AnyReader``); ``topics``: only these.

    Returns ``{topic: TopicData}`` in bag-time order per topic (only the topics the bag
    has: none of ``topics`` present gives ``{}``). Raises
    :class:`~gear_twin.errors.DataError` for a missing, unfinished or corrupt bag.
    """
    path = Path(path)
    reader = _open_reader(path)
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
    reader = _open_reader(Path(path))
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
    reader = _open_reader(path)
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
