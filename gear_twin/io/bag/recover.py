"""Recovery of an unfinished or damaged bag (writer killed, no metadata.yaml, a cut copy).

An MCAP file is read record by record up to the first unreadable one; since the writer
flushes whole chunks, everything flushed before a crash is complete, and the readable
messages are written again as a finished bag (:func:`recover`).
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from gear_twin.errors import DataError
from gear_twin.io.bag.messages import typestore
from gear_twin.io.bag.ownership import check_regular_files, lock_holder
from gear_twin.io.bag.scan import indexed_messages, is_truncated, mcap_files
from gear_twin.io.bag.writer import BagWriter


# --------------------------------------------------------------------------- diagnosis
def unfinished_state(path: str | Path) -> str:
    """'' for a bag that is not unfinished; else one line saying so, and what to do: still
    being written (its lock is held), nothing complete yet, or analyse / recover the N
    complete messages. The one wording of every 'unfinished' hint."""
    path = Path(path)
    files = [f for f in mcap_files(path) if f.is_file()]   # (is_file: no FIFO)
    if files and all(f.stat().st_size == 0 for f in files) and not lock_holder(
            path if path.is_dir() else path.parent):
        return (f'bag {str(path)!r} is unfinished and holds no complete chunk (its MCAP file '
                f'is empty: the writer stopped before writing anything): nothing to analyse '
                f'or recover')
    if not files or not any(is_truncated(f) for f in files):
        return ''
    holder = lock_holder(path if path.is_dir() else path.parent)
    if holder:
        return (f'bag {str(path)!r} is still being written by {holder}: its MCAP file has '
                f'no end yet; analyse it once that writer has closed it')
    n = sum(indexed_messages(f) for f in files)
    if n == 0:
        return (f'bag {str(path)!r} is unfinished and holds no complete chunk (its writer '
                f'stopped before its first flush): nothing to analyse or recover')
    return (f'bag {str(path)!r} is unfinished (its MCAP file has no end: the writer was '
            f'stopped or the copy cut short); its complete chunks hold {n} messages: '
            f"analyse them with 'gear-twin analyze --recover'")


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

    Recovery command: ``python -c "from gear_twin.io.bag.recover import recover;
    print(recover('bags/run1'))"`` (writes ``bags/run1-recovered``).
    """

    src = Path(path)
    if not src.exists():
        raise DataError(f'bag {str(src)!r} does not exist')
    check_regular_files(src)
    files = mcap_files(src)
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
    if not channels or not messages:
        raise DataError(f'bag {str(src)!r} holds no complete chunk (its writer stopped '
                        f'before its first flush): nothing to analyse or recover')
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
