"""The twin's ROS 2 messages without rclpy: ``rosbags`` message objects, CDR bytes, stamps.

Messages are built from the ``rosbags`` ROS 2 Jazzy type store (:func:`typestore`) and
serialized to little-endian CDR with the encapsulation header (:func:`serialize`), the
bytes a ``raw=True`` subscription delivers. Times are int nanoseconds; a stamp is
(sec, nanosec) with nanosec in [0, 10^9). The twin records *simulated* time: the log time
of a stamped message is its header stamp, read from bytes 4..12 of the CDR payload
(:func:`stamp_ns_from_cdr`) without decoding it. :func:`qos_profile` is an offered-QoS
entry of the rosbag2 metadata (version 9).

>>> ns_to_stamp(1_500_000_000)
(1, 500000000)
>>> stamp_ns_from_cdr(serialize(clock(1_500_000_000)))
1500000000
"""
from __future__ import annotations

import struct
from typing import Any
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from rosbags.typesys import Stores, get_typestore

from gear_twin.errors import DataError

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


def rosbag2_metadata(file_name: str, topics: Sequence[tuple[str, str, list, str, int]],
                     start_ns: int | None, end_ns: int | None,
                     custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The rosbag2 ``metadata.yaml`` content (version 9, MCAP storage) of one file:
    ``topics`` as (name, type, offered QoS list, RIHS01 type hash, message count)."""
    start = start_ns or 0
    duration = (end_ns - start) if end_ns is not None else 0
    total = sum(t[4] for t in topics)
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'relative_file_paths': [file_name],
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(total),
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': msgtype,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': qos,
                                'type_description_hash': digest},
             'message_count': int(count)}
            for name, msgtype, qos, digest, count in topics],
        'compression_format': '',
        'compression_mode': '',      # chunk compression is inside the MCAP file
        'files': [{'path': file_name,
                   'starting_time': {'nanoseconds_since_epoch': int(start)},
                   'duration': {'nanoseconds': int(duration)},
                   'message_count': int(total)}],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': 'jazzy',
    }}
