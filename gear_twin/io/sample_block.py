"""The block convention for high-rate grating streams (``/rig/gratings/block``).

One ``sensor_msgs/msg/JointState`` carries *n* consecutive samples of *C* joints, so a
10–50 kHz stream costs one message (and one callback, one bag record) per block instead of
one per sample. The layout, on a standard message type so that any ROS tool can record and
replay it (``/rig/runup`` follows the same idea):

=================  ===========================================================================
field              meaning
=================  ===========================================================================
``header.stamp``   time of the block's **first** sample (the session's time base, s)
``name``           the *C* joint names, in column order (e.g. ``['pinion', 'gear']``)
``position``       the *n* × *C* angles, row-major (sample 0 joint 0, sample 0 joint 1, …), rad
``velocity``       the *n* sample times relative to ``header.stamp`` (s; ``velocity[0]`` is 0),
                   so irregular sampling and gaps inside a block are exact
``effort``         the *n* DAQ sequence numbers (integers carried as float64, exact below 2⁵³),
                   or empty when the sender gives none
=================  ===========================================================================

A block never spans a detected gap or a restart of the stream: the sender closes the block
first, so every block is one gap-free stretch of one segment (a consumer still checks the
sequence numbers across blocks).

This module is pure numpy (no rclpy): :func:`pack` gives the field values, :func:`unpack`
checks and decodes them. The nodes copy the fields into / out of the message.

>>> import numpy as np
>>> t = np.array([10.0, 10.0001, 10.0002]); q = np.arange(6.0).reshape(3, 2)
>>> stamp, pos, vel, eff = pack(t, q, np.array([7, 8, 9]))
>>> stamp, pos.tolist(), np.round(vel, 6).tolist(), eff.tolist()
(10.0, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0], [0.0, 0.0001, 0.0002], [7.0, 8.0, 9.0])
>>> b = unpack(stamp, ('pinion', 'gear'), pos, vel, eff)
>>> b.n, b.angles.shape, b.sequence.tolist()
(3, (3, 2), [7, 8, 9])
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence

import numpy as np

from gear_twin.errors import DataError

#: the contract name of the block topic (relative form ``rig/gratings/block``)
GRATINGS_BLOCK = '/rig/gratings/block'
#: its ROS 2 type
GRATINGS_BLOCK_TYPE = 'sensor_msgs/msg/JointState'
#: largest block a consumer accepts (samples); a sender at 50 kHz with 20 ms blocks sends 1000
MAX_BLOCK_SAMPLES = 65536


@dataclass(frozen=True)
class SampleBlock:
    """A decoded block: ``times_s`` (n,) absolute sample times in s, ``angles`` (n, C) rad,
    ``sequence`` (n,) int64 DAQ sequence numbers or ``None``, ``names`` the C joint names."""

    names: tuple[str, ...]
    times_s: np.ndarray
    angles: np.ndarray
    sequence: np.ndarray | None

    @property
    def n(self) -> int:
        """Number of samples in the block."""
        return int(self.times_s.shape[0])


def pack(times_s: np.ndarray, angles: np.ndarray, sequence: np.ndarray | None = None
         ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(stamp_s, position, velocity, effort)`` of a block of samples.

    ``times_s`` (n,) absolute times (s), ``angles`` (n, C) rad, ``sequence`` (n,) integers
    or ``None``. The stamp is ``times_s[0]``; ``velocity`` the offsets from it (s).
    """
    t = np.asarray(times_s, dtype=float)
    q = np.asarray(angles, dtype=float)
    if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.shape[0] or t.shape[0] == 0:
        raise DataError(f'sample block: {t.shape[0] if t.ndim == 1 else t.shape} times '
                        f'and angles of shape {q.shape}: need n >= 1 times and (n, C) angles')
    stamp = float(t[0])
    eff = np.empty(0) if sequence is None else np.asarray(sequence, dtype=float)
    return stamp, q.reshape(-1), t - stamp, eff


def unpack(stamp_s: float, names: Sequence[str], position: Sequence[float],
           velocity: Sequence[float], effort: Sequence[float]) -> SampleBlock:
    """Check and decode a block's fields (see the module table); a malformed block raises
    :class:`~gear_twin.errors.DataError` naming the field."""
    names = tuple(names)
    c = len(names)
    rel = np.asarray(velocity, dtype=float)
    n = rel.shape[0]
    if c == 0:
        raise DataError('sample block: name is empty (need the joint names)')
    if not 1 <= n <= MAX_BLOCK_SAMPLES:
        raise DataError(f'sample block: velocity has {n} sample times '
                        f'(need 1..{MAX_BLOCK_SAMPLES})')
    pos = np.asarray(position, dtype=float)
    if pos.shape[0] != n * c:
        raise DataError(f'sample block: position has {pos.shape[0]} values, '
                        f'need {n} samples x {c} joints = {n * c}')
    if not (np.all(np.isfinite(rel)) and np.all(np.isfinite(pos)) and np.isfinite(stamp_s)):
        raise DataError('sample block: non-finite stamp, time offset or angle')
    if n > 1 and np.any(np.diff(rel) <= 0.0):
        raise DataError('sample block: velocity (sample time offsets) not increasing')
    eff = np.asarray(effort, dtype=float)
    seq = None
    if eff.shape[0]:
        if eff.shape[0] != n:
            raise DataError(f'sample block: effort has {eff.shape[0]} sequence numbers, '
                            f'need 0 or {n}')
        if not np.all(np.isfinite(eff)) or np.any(eff != np.round(eff)) or \
                np.any(np.abs(eff) >= 2.0 ** 53):
            raise DataError('sample block: effort (sequence numbers) not integers below 2^53')
        seq = eff.astype(np.int64)
    return SampleBlock(names, float(stamp_s) + rel, pos.reshape(n, c), seq)
