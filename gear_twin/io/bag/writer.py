"""A streaming writer of rosbag2 directories with MCAP storage (:class:`BagWriter`).

Serialized CDR messages (as a ``raw=True`` subscription delivers them, or serialized from
``rosbags`` message objects, :mod:`gear_twin.io.bag.messages`) go into
``<bag>/<name>_0.mcap`` through the ``mcap`` library's ``Writer`` (``engine='mcap'``, the
default: the recorder) or gear_twin's :class:`~gear_twin.io.bag.mcap_stream.McapStream`
(``engine='lean'``, five times cheaper per message: the bulk import), both: ros2 profile,
``ros2msg`` schemas with their dependencies (from the ``rosbags`` Jazzy type store), one
channel per topic with its offered QoS and ``topic_type_hash`` (RIHS01, as the Jazzy MCAP
storage plugin writes them), zstd chunks of ``chunk_size`` bytes with CRC-32 of each
chunk's uncompressed data, of the data section and of the summary.
:meth:`BagWriter.flush` closes the open chunk and hands everything to the operating
system — what was flushed survives a SIGKILL of the writing process (see
:func:`gear_twin.io.bag.recover.recover`). :meth:`BagWriter.close` writes the MCAP summary
and the rosbag2 ``metadata.yaml`` (version 9, per-topic message counts); only a bag closed
this way is complete; ``close(partial=...)`` marks an interrupted one
(``gear_twin.partial`` in its custom data). Times are int nanoseconds.

The writer holds the folder's output lock (:mod:`gear_twin.io.bag.ownership`) from its
creation to :meth:`~BagWriter.close` / :meth:`~BagWriter.abort`; ``overwrite`` replaces
only a bag gear_twin wrote. A failed write (disk full, I/O error) raises
:class:`BagWriteError`, whose one line says what of the bag is recoverable.
"""
from __future__ import annotations

import errno
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer

from gear_twin.errors import DataError
from gear_twin.io.bag.mcap_stream import McapStream
from gear_twin.io.bag.messages import qos_profile, rosbag2_metadata, serialize, typestore
from gear_twin.io.bag.ownership import (
    LIBRARY,
    OutputLock,
    refuse_dangerous,
    replaceable_files,
)
from gear_twin.io.bag.scan import indexed_per_channel
from gear_twin.runtime.securefile import atomic_write

#: chunk size (bytes, uncompressed) of the MCAP writer
DEFAULT_CHUNK_SIZE = 1 << 20
#: custom-data key that marks a bag whose writing was interrupted (value: the reason)
PARTIAL_KEY = 'gear_twin.partial'
#: the MCAP writers a BagWriter can use
ENGINES = ('mcap', 'lean')
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


class BagWriteError(DataError):
    """Writing the bag failed (disk full, I/O error). ``recoverable`` messages are in the
    complete chunks already in the file (counted from its message indexes,
    :func:`gear_twin.io.bag.scan.indexed_messages`); the message says how to get them
    back."""

    def __init__(self, path: Path, exc: OSError, recoverable: int) -> None:
        self.path = Path(path)
        self.recoverable = int(recoverable)
        reason = exc.strerror or str(exc)
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            reason = f'disk full ({reason})'
        if recoverable:
            tail = (f'the bag is recoverable: the {recoverable} messages of its complete '
                    f'chunks are read by gear-twin analyze --recover {str(path)!r}')
        else:
            tail = 'nothing had been flushed yet: the bag holds no complete chunk'
        super().__init__(f'cannot write bag {str(path)!r}: {reason}; {tail}')


# --------------------------------------------------------------------------- writer
@dataclass
class _Topic:
    name: str
    msgtype: str
    channel_id: int
    qos: list[dict[str, Any]]
    digest: str
    count: int = 0


def _warn(text: str) -> None:
    sys.stderr.write(f'gear_twin: warning: {text}\n')


class BagWriter:
    """Streaming writer of a rosbag2 directory with one MCAP file.

    Parameters
    ----------
    path : the bag directory to create (must not exist unless ``overwrite``).
    compression : ``'zstd'`` (default), ``'lz4'`` or ``'none'`` (per chunk).
    chunk_size : uncompressed bytes per chunk (a chunk is also closed by :meth:`flush`).
    overwrite : replace an existing bag *gear_twin wrote* (its own files only; a folder
        holding anything else is refused, and so are ``/``, home and the working folder).
    on_warning : called with a one-line text (a stale lock taken over); default stderr.
    engine : ``'mcap'`` (the ``mcap`` library's Writer) or ``'lean'`` (:class:`McapStream`).
    """

    def __init__(self, path: str | Path, *, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, overwrite: bool = False,
                 on_warning: Callable[[str], None] | None = None,
                 engine: str = 'mcap') -> None:
        self.path = Path(path)
        if compression not in ('zstd', 'lz4', 'none', ''):
            raise DataError(f'compression {compression!r}: must be zstd, lz4 or none')
        if engine not in ENGINES:
            raise DataError(f'engine {engine!r}: must be one of {", ".join(ENGINES)}')
        self.compression = compression if compression != '' else 'none'
        warn = on_warning or _warn
        existed = self.path.exists() or self.path.is_symlink()
        if existed and (self.path.is_symlink() or not self.path.is_dir()):
            raise DataError(f'output bag {str(self.path)!r} exists and is not a folder; '
                            f'not overwriting it (choose another output)')
        if existed:
            refuse_dangerous(self.path)
        else:
            try:
                self.path.mkdir(parents=True)
            except FileExistsError:
                raise DataError(f'output bag {str(self.path)!r} already exists') from None
            except OSError as exc:
                raise DataError(f'cannot create bag folder {str(self.path)!r}: '
                                f'{exc.strerror}') from None
        self._created_folder = not existed
        try:
            self.lock = OutputLock(self.path).acquire()
        except BaseException:
            if self._created_folder:
                self.path.rmdir()
            raise
        try:
            if existed:
                if not overwrite:
                    raise DataError(f'output bag {str(self.path)!r} already exists')
                for f in replaceable_files(self.path):
                    if f.name != self.lock.path.name:
                        f.unlink()
            if self.lock.stale:
                warn(f'bag {str(self.path)!r}: took over the stale lock of '
                     f'{self.lock.stale}')
            self.file = self.path / f'{self.path.name}_0.mcap'
            self._stream = open(self.file, 'xb')
        except BaseException as exc:
            self.lock.release(remove=self.lock.created)
            if self._created_folder:
                try:
                    self.path.rmdir()
                except OSError:
                    pass
            if isinstance(exc, OSError):
                raise DataError(f'cannot write bag {str(self.path)!r}: '
                                f'{exc.strerror or exc}') from None
            raise
        if engine == 'mcap':
            self._mcap = Writer(self._stream, chunk_size=int(chunk_size),
                                compression=_COMPRESSION[self.compression],
                                enable_crcs=True, enable_data_crcs=True)
        else:
            self._mcap = McapStream(self._stream, chunk_size=int(chunk_size),
                                    compression=self.compression)
        self.engine = engine
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self.closed = False
        self.flushes = 0
        self._flushed: dict[str, int] = {}      # counts at the last successful flush
        self.failed: BagWriteError | None = None
        self._total = 0
        self._t0: int | None = None
        self._t1: int | None = None
        try:
            self._guard(self._mcap.start, 'ros2', LIBRARY)
        except BagWriteError:
            self.abort()
            raise

    def _write_error(self, exc: OSError) -> BagWriteError:
        """The error of a failed write, with the messages of the complete chunks already
        in the file (what a recovery gets back)."""
        try:
            self._stream.flush()
        except (OSError, ValueError):  # the buffered tail cannot be written (disk full)
            pass
        per = indexed_per_channel(self.file) if getattr(self, 'file', None) else {}
        for topic, t in self._topics.items():  # the complete chunks hold these, even
            kept_t = min(per.get(t.channel_id, 0), t.count)     # before a first flush
            if kept_t > self._flushed.get(topic, 0):
                self._flushed[topic] = kept_t
        return BagWriteError(self.path, exc, sum(per.values()))

    def _guard(self, fn: Callable, *a: Any) -> Any:
        """Call a writing function; an OSError becomes a :class:`BagWriteError`."""
        if self.failed is not None:
            raise self.failed
        try:
            return fn(*a)
        except OSError as exc:
            self.failed = self._write_error(exc)
            raise self.failed from None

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
        except Exception:  # a foreign type (recovered text): no hash known
            digest = ''
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._guard(self._mcap.register_schema, msgtype,
                                                 'ros2msg', msgdef.encode())
        qos_list = [dict(q) for q in (qos if qos is not None else [qos_profile()])]
        meta = {'offered_qos_profiles': yaml.safe_dump(qos_list, sort_keys=False),
                'topic_type_hash': digest}
        cid = self._guard(self._mcap.register_channel, topic, 'cdr',
                          self._schemas[msgtype], meta)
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
        if self.failed is not None:
            raise self.failed
        try:
            self._mcap.add_message(t.channel_id, log_time_ns,
                                   data if isinstance(data, bytes) else bytes(data),
                                   log_time_ns if publish_time_ns is None
                                   else publish_time_ns, t.count)
        except OSError as exc:
            self.failed = self._write_error(exc)
            raise self.failed from None
        t.count += 1
        self._total += 1
        if self._t0 is None or log_time_ns < self._t0:
            self._t0 = log_time_ns
        if self._t1 is None or log_time_ns > self._t1:
            self._t1 = log_time_ns

    def write_many(self, topics: Sequence[str], which: np.ndarray, log_times_ns: np.ndarray,
                   datas: Sequence[bytes], on_progress: Callable[[int], None] | None = None,
                   every: int = 1 << 16) -> int:
        """Append many serialized messages in their order: message i of topic
        ``topics[which[i]]`` at ``log_times_ns[i]`` (publish time = log time);
        ``on_progress(n_written)`` after every ``every`` messages. Returns the number
        written. The bulk path of :meth:`write` (vectorised with ``engine='lean'``)."""
        if self.closed:
            raise DataError(f'bag {str(self.path)!r} is closed')
        if self.failed is not None:
            raise self.failed
        which = np.asarray(which, dtype=np.int64)
        times = np.asarray(log_times_ns, dtype=np.int64)
        n = len(datas)
        if which.size != n or times.size != n:
            raise DataError(f'write_many: {which.size} topic indexes and {times.size} '
                            f'times for {n} messages')
        regs = []
        for topic in topics:
            if topic not in self._topics:
                raise DataError(f'topic {topic!r} is not registered in bag '
                                f'{str(self.path)!r}')
            regs.append(self._topics[topic])
        cids = np.array([t.channel_id for t in regs], dtype=np.int64)[which] if n else which
        seq = np.empty(n, dtype=np.int64)
        for k, t in enumerate(regs):
            sel = np.flatnonzero(which == k)
            seq[sel] = t.count + np.arange(sel.size)
        done = 0
        try:
            for a in range(0, n, max(1, int(every))):
                b = min(n, a + max(1, int(every)))
                if self.engine == 'lean':
                    self._mcap.add_messages(cids[a:b], times[a:b], datas[a:b], seq[a:b])
                else:
                    add = self._mcap.add_message
                    for c, ns, d, q in zip(cids[a:b].tolist(), times[a:b].tolist(),
                                           datas[a:b], seq[a:b].tolist()):
                        add(c, ns, d, ns, q)
                done = b
                if on_progress is not None:
                    on_progress(done)
        except OSError as exc:
            self.failed = self._write_error(exc)
            raise self.failed from None
        finally:
            for k, t in enumerate(regs):
                t.count += int(np.count_nonzero(which[:done] == k))
            self._total += done
            if done:
                t0, t1 = int(times[:done].min()), int(times[:done].max())
                self._t0 = t0 if self._t0 is None else min(self._t0, t0)
                self._t1 = t1 if self._t1 is None else max(self._t1, t1)
        return done

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Serialize a rosbags message object and append it."""
        self.write(topic, log_time_ns, serialize(msg, self._topics[topic].msgtype
                                                 if topic in self._topics else None))

    def flush(self, fsync: bool = False) -> None:
        """Close the open chunk and pass all buffered bytes to the OS (``fsync``: also to
        the disk). Everything written before survives a crash of this process."""
        if self.closed:
            return
        self._guard(self._mcap.flush)
        if fsync:
            self._guard(os.fsync, self._stream.fileno())
        self.flushes += 1
        self._flushed = self.counts

    # ------------------------------------------------------------------ close
    @property
    def start_ns(self) -> int | None:
        """Earliest bag time written so far (ns)."""
        return self._t0

    @property
    def end_ns(self) -> int | None:
        """Latest bag time written so far (ns)."""
        return self._t1

    def metadata(self, custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
        """The rosbag2 ``metadata.yaml`` content (version 9) for what was written."""
        return rosbag2_metadata(self.file.name, [
            (t.name, t.msgtype, t.qos, t.digest, t.count) for t in self._topics.values()],
            self.start_ns, self.end_ns, custom_data)

    def close(self, custom_data: Mapping[str, str] | None = None, *,
              partial: str | None = None) -> dict[str, int]:
        """Finish the MCAP file (summary, footer), write ``metadata.yaml``, release the
        lock; returns the per-topic counts. ``partial``: the reason the writing stopped
        early, recorded as ``gear_twin.partial`` (``gear-twin analyze`` reports it). Safe
        to call twice. After a failed write (already raised as :class:`BagWriteError`) it
        finishes nothing — the bag stays unfinished, its flushed chunks recoverable —
        releases the lock and returns what the complete chunks hold (their message
        indexes at the failure, or the last successful flush: never more than was written;
        a chunk completed by its size before the first flush counts), so a ``finally:
        close()`` adds no second error. ``metadata.yaml`` is written to an exclusive
        temporary and renamed (:func:`gear_twin.runtime.securefile.atomic_write`)."""
        if self.closed:
            return self.counts if self.failed is None else \
                {t: self._flushed.get(t, 0) for t in self._topics}
        if self.failed is not None:
            self._drop_stream()
            self.closed = True
            self.lock.release()
            return {t: self._flushed.get(t, 0) for t in self._topics}
        custom = dict(custom_data or {})
        if partial:
            custom[PARTIAL_KEY] = str(partial)
        meta = self.metadata(custom)
        text = yaml.safe_dump(meta, sort_keys=False)
        try:
            self._guard(self._mcap.add_metadata, 'rosbag2', {'serialized_metadata': text})
            self._guard(self._mcap.finish)
            self._guard(self._stream.flush)
            self._guard(os.fsync, self._stream.fileno())
            self._stream.close()
            self._guard(atomic_write, self.path / 'metadata.yaml', text.encode())
        except BagWriteError:
            self._drop_stream()
            self.closed = True
            self.lock.release()
            raise
        self.closed = True
        self.lock.release()
        return self.counts

    def _drop_stream(self) -> None:
        try:
            self._stream.close()
        except OSError:   # the buffered tail cannot be written either (disk full)
            pass

    def abort(self) -> None:
        """Delete what this writer wrote (its MCAP file, a metadata tmp file, the folder
        if it created it and it is empty) and release the lock: nothing is left."""
        self._drop_stream()
        self.closed = True
        for f in (self.file, self.path / 'metadata.yaml.tmp',
                  *self.path.glob('.metadata.yaml.*.tmp')):
            try:
                f.unlink()
            except OSError:
                pass
        self.lock.release()
        if self._created_folder:
            try:
                self.path.rmdir()
            except OSError:
                pass

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        elif self.failed is not None:
            self._drop_stream()
            self.closed = True
            self.lock.release()
        else:                   # an exception ends the writing early: say so in the bag
            self.close(partial=f'writing stopped by {exc_type.__name__}')
