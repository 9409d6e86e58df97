"""The grating blocks of a bag (``/rig/gratings/block``, :mod:`gear_twin.io.sample_block`)
as one record of samples, for the analysis of a bag the rig recorded in blocks.

Each block is decoded with ``rosbags`` and checked by :func:`~gear_twin.io.sample_block.unpack`
(a malformed block is refused with its index); the joints are taken by name, so blocks
may name them in any order. The samples are returned sorted by time, with their DAQ
sequence numbers when every block carries them (the analysis then also cuts the record at
a sequence gap).
"""
from __future__ import annotations

from pathlib import Path
from collections.abc import Sequence

import numpy as np

from gear_twin.errors import DataError
from gear_twin.io.bag.reader import open_reader
from gear_twin.io.sample_block import GRATINGS_BLOCK, unpack


def read_grating_blocks(path: str | Path, joints: Sequence[str]
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """``(t, pinion, gear, seq)`` of every sample in the bag's grating blocks (s, rad,
    rad, int64 or None), sorted by time; ``joints`` = (pinion, gear) names."""
    t, p, g, s = [], [], [], []
    reader = open_reader(path)
    try:
        conns = [c for c in reader.connections if c.topic == GRATINGS_BLOCK]
        for k, (conn, _, raw) in enumerate(reader.messages(connections=conns)):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            try:
                b = unpack(stamp, msg.name, msg.position, msg.velocity, msg.effort)
            except DataError as exc:
                raise DataError(f'bag {str(path)!r}: {GRATINGS_BLOCK} block {k}: {exc}'
                                ) from None
            missing = [n for n in joints if n not in b.names]
            if missing:
                raise DataError(f'bag {str(path)!r}: {GRATINGS_BLOCK} joint names '
                                f'{list(b.names)} lack {missing} (a rig\'s own names: '
                                f'gear-twin analyze --joints PINION,GEAR)')
            t.append(b.times_s)
            p.append(b.angles[:, b.names.index(joints[0])])
            g.append(b.angles[:, b.names.index(joints[1])])
            s.append(b.sequence)
    finally:
        reader.close()
    if not t:
        empty = np.zeros(0)
        return empty, empty, empty, None
    tt = np.concatenate(t)
    order = np.argsort(tt, kind='stable')
    seq = None if any(x is None for x in s) else np.concatenate(s)[order]
    return tt[order], np.concatenate(p)[order], np.concatenate(g)[order], seq
