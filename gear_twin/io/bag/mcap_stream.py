"""gear_twin's lean MCAP (v0) stream writer (:class:`McapStream`), for bulk writing.

An MCAP file is the magic ``\x89MCAP0\r\n``, a sequence of records
``opcode (u8) | content length (u64) | content`` and the magic again. Schema and channel
records go into the data section as they are registered, messages into chunks of
``chunk_size`` uncompressed bytes (zstd, lz4 or none) each followed by its message index;
:meth:`McapStream.finish` writes data end, the summary (schemas, channels, statistics,
chunk indexes, metadata index), the summary offsets and the footer.

CRCs are those of the specification, all CRC-32 (``zlib.crc32``): each chunk's
``uncompressed_crc`` over its uncompressed records; the data end's ``data_section_crc``
over every byte from the leading magic to the data end record; the footer's
``summary_crc`` over the summary section and the footer's first 1 + 8 + 8 + 8 bytes.
Every chunk closed before a crash is complete and readable
(:mod:`gear_twin.io.bag.recover`).

The API is the subset of the ``mcap`` library's ``Writer`` that
:class:`gear_twin.io.bag.writer.BagWriter` uses (``start``, ``register_schema``,
``register_channel``, ``add_message``, ``flush``, ``add_metadata``, ``finish``); it costs
about a fifth per message (one ``struct.pack`` and a bytearray append), which is why the
bulk import (``gear-twin import-csv``) writes with it (``engine='lean'``) and the recorder
with the library (``docs/measured-data.md``, the benchmark ``bag_io``).
"""
from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence

import lz4.frame
import numpy as np
import zstandard

# --------------------------------------------------------------------------- MCAP records
MCAP_MAGIC = b'\x89MCAP0\r\n'
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_REC = struct.Struct('<BQ')                 # opcode, content length
_MSG = struct.Struct('<BQHIQQ')             # a Message record's opcode .. publish_time
_FOOTER_HEAD = struct.Struct('<BQQQ')       # footer opcode, length, summary offsets
_MSG_DTYPE = np.dtype([('op', 'u1'), ('len', '<u8'), ('cid', '<u2'), ('seq', '<u4'),
                       ('log', '<u8'), ('pub', '<u8')])   # packed: 31 bytes


def _string(text: str) -> bytes:
    b = text.encode()
    return _U32.pack(len(b)) + b


def _record(op: int, content: bytes) -> bytes:
    return _REC.pack(op, len(content)) + content


def _str_map(m: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in m.items())
    return _U32.pack(len(body)) + body


class McapStream:
    """A minimal MCAP (v0) writer for ROS 2 with the ``mcap`` ``Writer``'s method names.

    Layout: header; schema and channel records in the data section as they are
    registered (so a file cut after a flush is readable up to its last complete chunk);
    chunks (``zstd`` / ``lz4`` / uncompressed) each followed by its message indexes;
    metadata; data end (with the data-section CRC); summary (schemas, channels,
    statistics, chunk indexes, metadata index, summary offsets); footer (summary CRC).
    """

    def __init__(self, stream, *, chunk_size: int, compression: str) -> None:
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
        self.crc = 0
        self.schemas: list[bytes] = []
        self.channels: list[bytes] = []
        self.chunk_indexes: list[bytes] = []
        self.meta_records: list[tuple[int, int, str]] = []
        self.channel_counts: dict[int, int] = {}
        self.count = 0
        self.start_time = None
        self.end_time = None
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}
        self._bulk_index: dict[int, list[np.ndarray]] = {}
        self._c_start = None
        self._c_end = None

    def _write(self, data: bytes) -> None:
        self.f.write(data)
        self.crc = zlib.crc32(data, self.crc)
        self.pos += len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(MCAP_MAGIC)
        self._write(_record(0x01, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        rec = _record(0x03, _U16.pack(sid) + _string(name) + _string(encoding) +
                      _U32.pack(len(data)) + data)
        self.schemas.append(rec)
        self._write(rec)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str]) -> int:
        cid = len(self.channels) + 1
        rec = _record(0x04, _U16.pack(cid) + _U16.pack(schema_id) + _string(topic) +
                      _string(message_encoding) + _str_map(metadata))
        self.channels.append(rec)
        self.channel_counts.setdefault(cid, 0)
        self._write(rec)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        chunk = self._chunk
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx.append(log_time)
        idx.append(len(chunk))
        chunk += _MSG.pack(0x05, 22 + len(data), channel_id, sequence & 0xFFFFFFFF,
                           log_time, publish_time)
        chunk += data
        self.channel_counts[channel_id] += 1
        self.count += 1
        if self._c_start is None or log_time < self._c_start:
            self._c_start = log_time
        if self._c_end is None or log_time > self._c_end:
            self._c_end = log_time
        if len(chunk) >= self.chunk_size:
            self.close_chunk()

    def add_messages(self, channel_ids: np.ndarray, log_times: np.ndarray,
                     datas: Sequence[bytes], sequences: np.ndarray) -> None:
        """:meth:`add_message` for many messages at once (publish time = log time): the
        records, chunk boundaries and message indexes are built with numpy."""
        n = len(datas)
        if n == 0:
            return
        cids = np.asarray(channel_ids, dtype=np.uint16)
        times = np.asarray(log_times, dtype=np.uint64)
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        head = np.empty(n, dtype=_MSG_DTYPE)
        head['op'] = 0x05
        head['len'] = 22 + lens
        head['cid'] = cids
        head['seq'] = np.asarray(sequences, dtype=np.int64) & 0xFFFFFFFF
        head['log'] = times
        head['pub'] = times
        blob = head.tobytes()
        heads = [blob[i:i + 31] for i in range(0, 31 * n, 31)]
        cum = np.cumsum(31 + lens)
        a = 0
        while a < n:
            base = int(cum[a - 1]) if a else 0
            room = self.chunk_size - len(self._chunk)
            b = min(n, max(a + 1, int(np.searchsorted(cum, base + room, side='left')) + 1))
            offs = len(self._chunk) + np.concatenate(([0], cum[a:b - 1] - base))
            parts = [b''] * (2 * (b - a))
            parts[0::2] = heads[a:b]
            parts[1::2] = datas[a:b]
            self._chunk += b''.join(parts)
            cc, tt = cids[a:b], times[a:b]
            for cid in np.unique(cc).tolist():
                sel = cc == cid
                pairs = np.empty((int(sel.sum()), 2), dtype='<u8')
                pairs[:, 0] = tt[sel]
                pairs[:, 1] = offs[sel]
                self._bulk_index.setdefault(cid, []).append(pairs)
                self.channel_counts[cid] += int(sel.sum())
            t0, t1 = int(tt.min()), int(tt.max())
            self._c_start = t0 if self._c_start is None else min(self._c_start, t0)
            self._c_end = t1 if self._c_end is None else max(self._c_end, t1)
            self.count += b - a
            if len(self._chunk) >= self.chunk_size:
                self.close_chunk()
            a = b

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
                            _U32.pack(zlib.crc32(raw)) + _string(comp) +
                            _U64.pack(len(data)) + data))
        chunk_len = self.pos - start
        offsets = []
        idx_start = self.pos
        for cid in dict.fromkeys([*self._index, *self._bulk_index]):
            offsets.append((cid, self.pos))
            body = self._index_entries(cid)
            self._write(_record(0x07, _U16.pack(cid) + _U32.pack(len(body)) + body))
        idx_len = self.pos - idx_start
        omap = b''.join(_U16.pack(c) + _U64.pack(o) for c, o in offsets)
        self.chunk_indexes.append(_record(
            0x08, _U64.pack(c0) + _U64.pack(c1) + _U64.pack(start) + _U64.pack(chunk_len) +
            _U32.pack(len(omap)) + omap + _U64.pack(idx_len) + _string(comp) +
            _U64.pack(len(data)) + _U64.pack(len(raw))))
        self.start_time = c0 if self.start_time is None else min(self.start_time, c0)
        self.end_time = c1 if self.end_time is None else max(self.end_time, c1)
        self._chunk = bytearray()
        self._index = {}
        self._bulk_index = {}
        self._c_start = self._c_end = None

    def _index_entries(self, cid: int) -> bytes:
        """The (log time, offset) pairs of a channel in the open chunk, in offset order."""
        single = self._index.get(cid, [])
        bulk = self._bulk_index.get(cid, [])
        if not bulk:
            return struct.pack(f'<{len(single)}Q', *single)
        pairs = np.concatenate([np.asarray(single, dtype='<u8').reshape(-1, 2)] + bulk)
        if single:
            pairs = pairs[np.argsort(pairs[:, 1], kind='stable')]
        return pairs.astype('<u8').tobytes()

    def flush(self) -> None:
        """Close the open chunk and flush the stream (no fsync)."""
        self.close_chunk()
        self.f.flush()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self.close_chunk()
        start = self.pos
        self._write(_record(0x0C, _string(name) + _str_map(data)))
        self.meta_records.append((start, self.pos - start, name))

    def finish(self) -> None:
        """Close the chunk, write data end, the summary and the footer."""
        self.close_chunk()
        self.f.write(_record(0x0F, _U32.pack(self.crc)))   # (not part of its own CRC)
        self.pos += 13
        summary_start = self.pos
        self.crc = 0                                      # from here: the summary CRC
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
                        _U64.pack(self.start_time or 0) + _U64.pack(self.end_time or 0) +
                        _U32.pack(len(cc)) + cc)
        group(0x0B, [stats])
        group(0x08, self.chunk_indexes)
        group(0x0D, [_record(0x0D, _U64.pack(o) + _U64.pack(n) + _string(name))
                     for o, n, name in self.meta_records])
        offsets_start = self.pos
        for op, g0, glen in groups:
            self._write(_record(0x0E, bytes([op]) + _U64.pack(g0) + _U64.pack(glen)))
        head = _FOOTER_HEAD.pack(0x02, 20, summary_start, offsets_start)
        crc = zlib.crc32(head, self.crc)
        self.f.write(head + _U32.pack(crc) + MCAP_MAGIC)
        self.pos += len(head) + 4 + len(MCAP_MAGIC)
