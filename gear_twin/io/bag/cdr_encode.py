"""Bulk encoding of equally laid-out CDR messages (numpy, no per-message objects).

The inverse of :mod:`gear_twin.io.bag.cdr_fast`: a stream of ``sensor_msgs/JointState``
(fixed joint names, fixed lengths of position / velocity / effort) or
``rosgraph_msgs/Clock`` messages differs from message to message only in the stamp
(bytes 4..12 after the encapsulation header: int32 sec, uint32 nanosec with
``t_ns = 10⁹ sec + nanosec``, ``0 <= nanosec < 10⁹``) and in the float64 arrays at fixed
offsets. One template is serialized by ``rosbags`` (the reference encoder), its layout found
by :func:`gear_twin.io.bag.cdr_fast._layout`, and the N messages are written into an
N × L byte array at once; :func:`joint_state_payloads` and :func:`clock_payloads` return
them as a list of ``bytes`` (what :meth:`gear_twin.io.bag.writer.BagWriter.write_many`
takes), byte-identical to ``rosbags``' serialization of each message.

>>> import numpy as np
>>> from gear_twin.io.bag.messages import joint_state, serialize
>>> p = joint_state_payloads(np.array([5, 1_000_000_007]), ('pinion', 'gear'),
...                          position=np.array([[0.5, 1.5], [2.0, 3.0]]))
>>> p[1] == serialize(joint_state(1_000_000_007, ('pinion', 'gear'), position=(2.0, 3.0)))
True
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gear_twin.errors import DataError
from gear_twin.io.bag.cdr_fast import _layout
from gear_twin.io.bag.messages import clock, joint_state, serialize

_NS = 1_000_000_000
_JS = 'sensor_msgs/msg/JointState'


def _stamps(buf: np.ndarray, stamps_ns: np.ndarray) -> None:
    ns = np.asarray(stamps_ns, dtype=np.int64)
    if ns.size and (ns.min() < 0 or ns.max() // _NS > 2**31 - 1):
        raise DataError('message stamp outside builtin_interfaces/Time (0 .. 2^31-1 s)')
    buf[:, 4:8] = (ns // _NS).astype('<i4').view(np.uint8).reshape(-1, 4)
    buf[:, 8:12] = (ns % _NS).astype('<u4').view(np.uint8).reshape(-1, 4)


def _rows(template: bytes, n: int) -> np.ndarray:
    buf = np.empty((n, len(template)), dtype=np.uint8)
    buf[:] = np.frombuffer(template, dtype=np.uint8)
    return buf


def _split(buf: np.ndarray) -> list[bytes]:
    n, width = buf.shape
    blob = buf.tobytes()
    return [blob[i:i + width] for i in range(0, n * width, width)]


def _columns(values: np.ndarray | None, n: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros((n, 0))
    arr = np.asarray(values, dtype='<f8')
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != n:
        raise DataError(f'{name}: {arr.shape} values for {n} messages')
    return arr


def joint_state_payloads(stamps_ns: np.ndarray, names: Sequence[str], *,
                         position: np.ndarray | None = None,
                         velocity: np.ndarray | None = None,
                         effort: np.ndarray | None = None,
                         frame_id: str = 'rig') -> list[bytes]:
    """CDR bytes of N ``JointState`` messages: header stamp ``stamps_ns[i]`` (int ns),
    joints ``names``, and row i of each (N × J) array (``None``: an empty sequence)."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64).ravel()
    n = stamps_ns.size
    cols = {'position': _columns(position, n, 'position'),
            'velocity': _columns(velocity, n, 'velocity'),
            'effort': _columns(effort, n, 'effort')}
    template = serialize(joint_state(0, names, frame_id=frame_id,
                                     **{k: np.zeros(v.shape[1]) for k, v in cols.items()}))
    lay = _layout(template, _JS)
    if lay is None:      # not reachable for a JointState the type store serializes
        raise DataError('JointState template has no fixed layout')
    buf = _rows(template, n)
    _stamps(buf, stamps_ns)
    for key, arr in cols.items():
        off, cnt = lay[key]
        if cnt:
            buf[:, off:off + 8 * cnt] = np.ascontiguousarray(arr).view(np.uint8).reshape(
                n, 8 * cnt)
    return _split(buf)


def clock_payloads(stamps_ns: np.ndarray) -> list[bytes]:
    """CDR bytes of N ``rosgraph_msgs/Clock`` messages at ``stamps_ns`` (int ns)."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64).ravel()
    template = serialize(clock(0))
    buf = _rows(template, stamps_ns.size)
    _stamps(buf, stamps_ns)
    return _split(buf)
