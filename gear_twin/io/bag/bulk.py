"""Writing a whole log into a bag at once: the record order and the interrupt / error rules.

:func:`bulk_items` interleaves per-row messages (one per sample) with per-interval ones
(``/clock`` and ``/rig/drive`` at the first row of each interval) in row order, the
interval messages first, as a streaming recorder would have written them.
:func:`write_log` writes them through
:meth:`gear_twin.io.bag.writer.BagWriter.write_many` and closes the bag, with two rules:

* interrupted (Ctrl-C, or SIGTERM turned into :class:`KeyboardInterrupt` by the caller):
  the bag is closed as **partial** — its metadata carries ``gear_twin.partial`` with the
  rows written of the total — and the interrupt goes on;
* a write error (disk full): the bag's own files are **removed** (they are useless and hold
  the space) and one line says so.

Either way no bag is left that looks complete but is not.
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from gear_twin.errors import DataError
from gear_twin.io.bag.writer import BagWriteError, BagWriter
from gear_twin.io.topics import TOPIC_TYPES


def bulk_items(n_rows: int, starts: np.ndarray,
               per_start: Sequence[tuple[str, list[bytes]]],
               per_row: tuple[str, list[bytes]],
               stamps_ns: np.ndarray) -> BulkItems:
    """The messages in row order: at each row in ``starts`` the messages of ``per_start``
    (in that order, one per start), then the row's own message."""
    starts = np.asarray(starts, dtype=np.int64)
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    k = len(per_start)
    # sort key: row * (k + 1) + slot (slot k = the row's own message)
    keys = [starts * (k + 1) + j for j in range(k)] + [np.arange(n_rows) * (k + 1) + k]
    order = np.argsort(np.concatenate(keys), kind='stable')
    groups = list(per_start) + [per_row]
    which = np.concatenate([np.full(len(p), j, dtype=np.int64)
                            for j, (_, p) in enumerate(groups)])[order]
    times = np.concatenate([stamps[starts]] * k + [stamps])[order]
    pooled: list[bytes] = []
    for _, payloads in groups:
        pooled += payloads
    return BulkItems([t for t, _ in groups], which, times,
                     [pooled[i] for i in order.tolist()])


@dataclass(frozen=True)
class BulkItems:
    """Messages to write at once: message i is of topic ``topics[which[i]]`` at
    ``times[i]`` (int ns) with CDR bytes ``datas[i]``."""

    topics: list[str]
    which: np.ndarray
    times: np.ndarray
    datas: list[bytes]

    def __len__(self) -> int:
        return len(self.datas)


def write_log(writer: BagWriter, items: BulkItems, n_rows: int,
              custom: Mapping[str, str],
              progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Register the items' topics, write them, close the bag with ``custom`` data; returns
    the per-topic counts. ``progress(rows_done, n_rows)`` every 2^16 messages. See the
    module docstring for an interrupt (partial bag) and a write error (no bag)."""
    scale = n_rows / max(1, len(items))
    cb = (lambda n: progress(int(n * scale), n_rows)) if progress else None
    if progress:
        progress(0, n_rows)
    try:
        for topic in items.topics:
            writer.add_topic(topic, TOPIC_TYPES[topic])
        writer.write_many(items.topics, items.which, items.times, items.datas, cb)
    except KeyboardInterrupt:
        done = int(sum(writer.counts.values()) * scale)
        writer.close(custom, partial=f'interrupted after {done} of {n_rows} rows')
        raise
    except BagWriteError as exc:
        writer.abort()
        raise DataError(f'{exc.args[0].split(";")[0]}; removed the incomplete bag '
                        f'{str(writer.path)!r} (free some space and run again)') from None
    except BaseException:
        writer.abort()
        raise
    try:
        return writer.close(custom)
    except BagWriteError as exc:
        writer.abort()
        raise DataError(f'{exc.args[0].split(";")[0]}; removed the incomplete bag '
                        f'{str(writer.path)!r} (free some space and run again)') from None
