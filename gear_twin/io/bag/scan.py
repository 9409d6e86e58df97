"""Cheap looks at MCAP files without decoding them: finished or cut, and how many messages
their complete chunks hold.

An MCAP file is the magic, records ``opcode (u8) | length (u64) | content`` and the magic
again; a writer that stops early leaves a file without the end magic (:func:`is_truncated`).
Every chunk is followed by one message-index record per channel whose content is
``channel_id (u16) | records_length (u32) | (log_time u64, offset u64) × n``, so the
messages of the complete chunks are counted by walking the record headers and adding
``records_length / 16`` of each complete index (:func:`indexed_messages`) — no chunk is
decompressed, whatever the file's size.
"""
from __future__ import annotations

import struct
from pathlib import Path

from gear_twin.io.bag.ownership import MCAP_MAGIC

_HEAD = struct.Struct('<BQ')
_INDEX = struct.Struct('<HI')


def mcap_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag folder (or the file itself)."""
    path = Path(path)
    return sorted(path.glob('*.mcap')) if path.is_dir() else [path]


def _magics(f: Path) -> tuple[bool, bool]:
    try:
        with open(f, 'rb') as fh:
            head = fh.read(8)
            fh.seek(max(0, f.stat().st_size - 8))
            return head == MCAP_MAGIC, fh.read(8) == MCAP_MAGIC
    except OSError:
        return False, False


def is_truncated(f: Path) -> bool:
    """An MCAP file that starts with the magic but lacks the end magic (writer stopped,
    copy cut short)."""
    head, tail = _magics(f)
    return head and not tail


def is_complete(f: Path) -> bool:
    """An MCAP file with both magics (finished by its writer)."""
    head, tail = _magics(f)
    return head and tail


def indexed_messages(f: Path) -> int:
    """Messages listed by the complete message-index records of an MCAP file (the
    messages of its complete chunks); 0 for a file that is not MCAP or unreadable."""
    return sum(indexed_per_channel(f).values())


def indexed_per_channel(f: Path) -> dict[int, int]:
    """:func:`indexed_messages` per channel id ({} for a file that is not MCAP)."""
    n: dict[int, int] = {}
    try:
        with open(f, 'rb') as fh:
            if fh.read(8) != MCAP_MAGIC:
                return {}
            size = f.stat().st_size
            pos = 8
            while pos + 9 <= size:
                fh.seek(pos)
                op, length = _HEAD.unpack(fh.read(9))
                end = pos + 9 + length
                if end > size:
                    break
                if op == 0x07 and length >= 6:
                    cid, rlen = _INDEX.unpack(fh.read(6))
                    n[cid] = n.get(cid, 0) + rlen // 16
                elif op in (0x0F, 0x02):        # data end / footer: the rest is summary
                    break
                pos = end
    except (OSError, struct.error):
        return n
    return n
