"""What the publishers say they sent, against what a bag holds: a loss is never silent.

A publishing node announces its counts in the key-values of a status it publishes on a
recorded ``diagnostic_msgs/DiagnosticArray`` topic: ``published_<short>`` = messages of
a topic published so far, ``<short>`` being the contract topic without its ``/rig/``
prefix, ``/`` as ``_`` (``published_lte`` = ``/rig/lte``, ``published_lte_block`` =
``/rig/lte/block``, ``published_gratings``, ``published_truth``, ``published_loa_accel``,
``published_clock``); ``published_status`` counts the status topic it came on. The
lte_estimator's summary and gear_dynamics' status carry them. A status is named
``<node>: <what>``: per node the largest announcement counts (two statuses of one node
count the same messages), summed over the nodes of a topic.

The recorder collects the announcements of the status messages it records and, when it
closes, compares them with its per-topic counts (:func:`missing`): a topic with fewer
messages in the bag than its publishers announced is named in one warning line
(:func:`missing_line`) and in the bag's metadata as :data:`MISSING_KEY` (JSON), the
announcements as :data:`SENT_KEY`; ``gear-twin analyze`` repeats the line.

>>> ann = Announcements()
>>> ann.add('/rig/lte/summary', 'lte_estimator: LTE summary',
...         [('published_lte', '200000'), ('samples', '200000')])
>>> ann.sent()
{'/rig/lte': 200000}
>>> lost = missing({'/rig/lte': 199821}, ann.sent(), ann.by_topic())
>>> lost['/rig/lte']['missing']
179
>>> missing_line(lost)
'fewer messages in the bag than their publishers sent: /rig/lte 199821 of 200000 (179 missing; sent by lte_estimator)'
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

#: bag metadata (custom_data) key: {topic: {recorded, sent, missing, by}} (JSON)
MISSING_KEY = 'gear_twin.missing'
#: bag metadata key: {topic: messages its publishers announced} (JSON)
SENT_KEY = 'gear_twin.sent'
#: the key prefix of an announcement
PREFIX = 'published_'


def status_name_from_cdr(data: bytes) -> str:
    """The name of the first status of a serialized ``diagnostic_msgs/DiagnosticArray``
    (little-endian CDR: header stamp, frame_id, the status count, the first status's level
    byte and name), without decoding the rest; '' when the bytes do not hold one. The
    recorder keeps the newest message per (topic, name), so that two statuses that take
    turns on one topic each keep their newest counts.

    >>> status_name_from_cdr(bytes([0, 1, 0, 0]) + bytes(8) + (4).to_bytes(4, 'little')
    ...     + b'rig\\0' + (1).to_bytes(4, 'little') + bytes(4) + (5).to_bytes(4, 'little')
    ...     + b'abcd\\0')
    'abcd'
    """
    def u32(p: int) -> int:
        return int.from_bytes(data[4 + p:8 + p], 'little')

    try:
        if len(data) < 16 or data[1] != 1:
            return ''
        p = 8
        p += 4 + u32(p)                 # frame_id
        p = (p + 3) & ~3
        if u32(p) < 1:                  # no status
            return ''
        p += 4 + 1                      # the count, the first status's level
        p = (p + 3) & ~3
        n = u32(p)
        if not 1 <= n <= 4096 or 8 + p + n > len(data):
            return ''
        return bytes(data[8 + p:8 + p + n - 1]).decode('utf-8', 'replace')
    except (IndexError, ValueError):
        return ''


def short_name(topic: str) -> str:
    """``/rig/lte/block`` -> ``lte_block``, ``/clock`` -> ``clock``."""
    t = topic.strip('/')
    if t.startswith('rig/'):
        t = t[4:]
    return t.replace('/', '_')


class Announcements:
    """The largest ``published_*`` count per (node, topic) seen so far."""

    def __init__(self) -> None:
        self._best: dict[tuple[str, str], int] = {}

    def add(self, status_topic: str, status_name: str,
            values: Iterable[tuple[str, str]], topics: Iterable[str] | None = None) -> None:
        """One status (its name and key-values) received on ``status_topic``;
        ``topics``: the topics its keys may name (default: any ``/rig/<short>``)."""
        node = str(status_name).split(':', 1)[0].strip() or str(status_name)
        names = {short_name(t): t for t in topics} if topics is not None else None
        for key, value in values:
            if not str(key).startswith(PREFIX):
                continue
            short = str(key)[len(PREFIX):]
            if short == 'status':
                topic = status_topic
            elif names is not None:
                topic = names.get(short)
                if topic is None:
                    continue
            else:
                topic = '/clock' if short == 'clock' else '/rig/' + short
            try:
                n = int(float(value))
            except (TypeError, ValueError, OverflowError):
                continue
            if n >= 0 and n > self._best.get((node, topic), -1):
                self._best[(node, topic)] = n

    def sent(self) -> dict[str, int]:
        """Messages announced per topic (summed over the announcing nodes)."""
        out: dict[str, int] = {}
        for (_node, topic), n in self._best.items():
            out[topic] = out.get(topic, 0) + n
        return dict(sorted(out.items()))

    def by_topic(self) -> dict[str, list[str]]:
        """The announcing nodes per topic."""
        out: dict[str, list[str]] = {}
        for node, topic in self._best:
            out.setdefault(topic, []).append(node)
        return {t: sorted(v) for t, v in sorted(out.items())}


def missing(recorded: Mapping[str, int], sent: Mapping[str, int],
            by: Mapping[str, list[str]] | None = None,
            topics: Iterable[str] | None = None) -> dict[str, dict]:
    """Topics whose recorded count is below the announced one; with ``topics`` (what the
    recorder records) only those: a topic the recorder was not asked to record is not lost.

    >>> missing({'/rig/lte': 5}, {'/rig/lte': 5, '/rig/truth': 9}, topics=['/rig/lte'])
    {}
    """
    out = {}
    wanted = None if topics is None else set(topics)
    for topic, n in sorted(sent.items()):
        if wanted is not None and topic not in wanted:
            continue
        got = int(recorded.get(topic, 0))
        if got < n:
            out[topic] = {'recorded': got, 'sent': int(n), 'missing': int(n) - got,
                          'by': list((by or {}).get(topic, []))}
    return out


def missing_line(lost: Mapping[str, Mapping]) -> str:
    """The one warning line naming every short topic with its numbers ('' if none)."""
    if not lost:
        return ''
    parts = [f"{t} {v['recorded']} of {v['sent']} ({v['missing']} missing"
             + (f"; sent by {', '.join(v['by'])})" if v.get('by') else ')')
             for t, v in lost.items()]
    return 'fewer messages in the bag than their publishers sent: ' + ', '.join(parts)
