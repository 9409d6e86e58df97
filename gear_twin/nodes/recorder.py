"""``recorder``: every twin topic into a rosbag2 directory with MCAP storage.

Raw (``raw=True``) subscriptions write the serialized CDR messages unchanged through
:class:`gear_twin.io.bag.writer.BagWriter`. Their QoS adapts to the publishers like
rosbag2's (:class:`gear_twin.nodes.adaptive.AdaptiveSubscription`: the least strict
reliability and durability of the offers, re-adapted when a publisher appears; the twin's
reliable transient-local profile while there is none); ``qos_overrides_path`` is a
rosbag2 ``--qos-profile-overrides-path`` YAML file that fixes a topic's profile. A topic
is added to the bag when its first publishers are seen (or its first message arrives),
with their offered profiles as ``offered_qos_profiles`` (MCAP channel and
``metadata.yaml`` alike); the
publishing nodes per topic as ``gear_twin.sources`` (JSON) — and, when a sample topic had
more than one publisher, ``gear_twin.mixed_sources`` names them, so a bag
never mixes sources silently.

Topics are subscribed by their relative names (``rig/gratings``: in the node's
namespace) and written under the contract names (``/rig/gratings``) with the namespace in
``gear_twin.namespace``; ``/clock`` follows the namespace (``gear_twin.nodes.names``).

One time base per bag: bag time = the message's header stamp for every stamped type —
the session's clock, simulated time in the twin (``use_sim_time``), the rig's own sample
time for a rig — and, for a type without a stamp, the newest stamp written so far (the
node's clock only before the first stamped message). The choice is written to the
metadata as ``gear_twin.time_base`` (``sim`` or ``rig``), so the bag's duration is the
session's and a player at any rate ends. The block topics (``/rig/gratings/block``,
``/rig/lte/block``: :mod:`gear_twin.io.sample_block`) are recorded like any other: one
record per block, the bytes unchanged, no per-sample work. The open chunk is flushed to the operating system every
``flush_period_s`` (wall clock): a recorder killed with SIGKILL loses at most that much,
and :func:`gear_twin.io.bag.recover.recover` rebuilds a bag from the rest. A clean stop (SIGINT,
SIGTERM, shutdown) writes the MCAP summary and ``metadata.yaml`` with per-topic counts.
A loss is never silent: the publishers' own counts (``published_<topic>`` in the statuses
it records: the estimator's summary, gear_dynamics' status;
:mod:`gear_twin.io.bag.sent_counts`) are compared with the bag's at the close; a topic
with fewer messages in the bag than its publishers sent is named, with both numbers, in
one warning line and in the metadata (``gear_twin.missing``; the announced counts in
``gear_twin.sent``).

``topics`` entries are contract topic names (types from :mod:`gear_twin.io.topics`) or
``name:pkg/msg/Type`` for any other topic. The recorder is a flow consumer: it reports the
oldest of the newest stamps of its ``flow_topics`` on ``/rig/flow``.

Run: ``ros2 run gear_twin recorder --ros-args -p output:=bags/run1 -p use_sim_time:=true``.
"""
from __future__ import annotations

import importlib
import json
import sys
import time
from collections import Counter
from pathlib import Path

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from gear_twin.errors import GearTwinError
from gear_twin.io import load_overrides, topics as T
from gear_twin.io.bag import (MISSING_KEY, SENT_KEY, Announcements, BagWriteError, BagWriter,
                              missing, missing_line, stamp_ns_from_cdr, status_name_from_cdr)
from gear_twin.nodes.adaptive import AdaptiveSubscription, profile_from_override
from gear_twin.nodes.diagnostics import OK, WARN, DiagnosticsPublisher
from gear_twin.nodes.flow import FlowReporter
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import (
    array_param,
    bool_param,
    check_choice,
    float_param,
    int_param,
    str_param,
)
from gear_twin.nodes.qos import (
    clock_qos,
    qos_metadata,
    sample_qos,
    status_qos,
    steady_clock,
)
from gear_twin.nodes.spin import spin_main


#: the status type whose key-values may announce a publisher's counts
STATUS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    try:
        pkg, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise GearTwinError(f'message type {msgtype!r} is not available '
                            f'(expected pkg/msg/Type of an installed package)') from None


def qos_for(topic: str):
    if topic == T.CLOCK:
        return clock_qos()
    if topic in T.SAMPLE_TOPICS:
        return sample_qos()
    return status_qos()


def parse_topics(entries) -> dict[str, str]:
    """``['/rig/lte', '/x:std_msgs/msg/String']`` -> {topic: type}."""
    out: dict[str, str] = {}
    for e in entries:
        e = str(e).strip()
        if not e:
            continue
        if ':' in e:
            name, msgtype = e.split(':', 1)
        else:
            name, msgtype = e, T.TOPIC_TYPES.get(e, '')
        if not msgtype:
            raise GearTwinError(f'topic {e!r}: not a contract topic; give it as '
                                f'name:pkg/msg/Type')
        out[name] = msgtype
    return out


class Recorder(Node):
    """Records the twin's topics to MCAP."""

    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', **node_kwargs(kwargs))
        out = str_param(self, 'output', '', 'bag directory to create (empty: '
                          'bags/twin-<date>-<time>)', read_only=True)
        entries = array_param(self, 'topics', list(T.RECORDED_TOPICS), 'string',
                                'topics to record: contract names or name:pkg/msg/Type',
                                read_only=True)
        float_param(self, 'flush_period_s', 1.0, 0.01, 3600.0,
                      'wall seconds between flushes of the open chunk to the OS')
        int_param(self, 'chunk_size', 1 << 20, 4096, 1 << 28,
                    'MCAP chunk size (bytes, uncompressed)', read_only=True)
        str_param(self, 'compression', 'zstd', 'MCAP chunk compression',
                    choices=('zstd', 'lz4', 'none'), read_only=True)
        bool_param(self, 'overwrite', False, 'replace an existing bag at output',
                     read_only=True)
        array_param(self, 'flow_topics', list(T.SAMPLE_TOPICS), 'string',
                      'sample topics whose progress is reported on /rig/flow')
        int_param(self, 'flow_report_every', 256, 1, 100000,
                    'messages between progress reports on /rig/flow')
        qpath = str_param(self, 'qos_overrides_path', '', 'rosbag2 QoS override YAML '
                          '(topic: {reliability, durability, history, depth, ...})',
                          read_only=True)
        gnames = array_param(self, 'joint_names', list(T.GRATING_NAMES), 'string',
                             'the (pinion, gear) joint names of rig/gratings, written to '
                             'the metadata for gear-twin analyze', read_only=True)
        str_param(self, 'run_id', '', 'an identifier of the run written to the metadata '
                  '(gear_twin.run_id)', read_only=True)
        reason = check_choice('compression', self.get_parameter('compression').value,
                                ('zstd', 'lz4', 'none'))
        if reason:
            raise GearTwinError(reason)
        self.add_post_set_parameters_callback(self._applied)

        if not out:
            out = str(Path('bags') / time.strftime('twin-%Y%m%d-%H%M%S'))
        self.topic_types = parse_topics(entries)
        overrides = load_overrides(qpath) if qpath else {}
        self.writer = BagWriter(out, compression=self.get_parameter('compression').value,
                                chunk_size=self.get_parameter('chunk_size').value,
                                overwrite=self.get_parameter('overwrite').value)
        self.bag = self.writer.path
        self.received: Counter[str] = Counter()
        self.flow_topics = set(self.get_parameter('flow_topics').value or [])
        self._last: dict[str, int] = {}
        self.closed = False
        self.fatal_error = ""     # set by a write error: the node ends with this line
        ns = self.get_namespace()
        self.custom_data: dict[str, str] = {'gear_twin.recorder': 'gear_twin recorder node',
                                            'gear_twin.namespace': ns,
                                            'gear_twin.joint_names': json.dumps(list(gnames))}
        self.custom_data['gear_twin.time_base'] = \
            'sim' if self.get_parameter('use_sim_time').value else 'rig'
        self.session_ns: int | None = None      # newest header stamp written
        if self.get_parameter('run_id').value:
            self.custom_data['gear_twin.run_id'] = self.get_parameter('run_id').value
        self.announced = Announcements()     # what the publishers say they sent
        self.lost: dict[str, dict] = {}      # topics short of it at the close
        self._status_raw: dict[tuple[str, str], bytes] = {}     # newest per status
        self._subs: dict[str, AdaptiveSubscription] = {}
        self._defaults: dict[str, object] = {}
        self._registered: set[str] = set()
        for topic, msgtype in self.topic_types.items():
            qos = qos_for(topic)
            name = T.relative(topic) if topic in T.TOPIC_TYPES else topic
            resolved = self.resolve_topic_name(name)
            over = overrides.get(topic) or overrides.get(resolved)
            self._defaults[topic] = qos
            stamped = msgtype in T.STAMP_FIRST_TYPES
            self._subs[topic] = AdaptiveSubscription(
                self, message_class(msgtype), name, self._callback(topic, stamped),
                default=qos, raw=True,
                override=profile_from_override(over, qos) if over is not None else None,
                on_change=self._adapted(topic),
                order_key=stamp_ns_from_cdr if stamped else None)
        self._flush_timer = self.create_timer(self.get_parameter('flush_period_s').value,
                                              self.flush, clock=steady_clock())
        self.flow = FlowReporter(self,
                                   report_every=self.get_parameter('flow_report_every').value)
        self.diagnostics = DiagnosticsPublisher(self)
        self.get_logger().info(f'recording {len(self.topic_types)} topics to {self.bag}')

    def _adapted(self, topic: str):
        def on_change(sub: AdaptiveSubscription) -> None:
            if sub.offered:
                self._register(topic)
        return on_change

    def _register(self, topic: str) -> None:
        """Add ``topic`` to the bag with the offers seen so far (the MCAP channel and
        metadata.yaml carry the same ``offered_qos_profiles``: readers such as rosbags
        match the two), like rosbag2 when it first subscribes to a publisher; a topic
        never published is added at :meth:`close` with the recorder's default profile."""
        if topic in self._registered:
            return
        sub = self._subs.get(topic)
        offered = list(sub.offered) if sub is not None and sub.offered else \
            [qos_metadata(self._defaults[topic])]
        self.writer.add_topic(topic, self.topic_types[topic], qos=offered)
        self._registered.add(topic)

    @property
    def sources(self) -> dict[str, list[str]]:
        """Publishing nodes seen per topic."""
        return {t: list(s.sources) for t, s in self._subs.items() if s.sources}

    def mixed_sources(self) -> dict[str, list[str]]:
        """Sample topics that had more than one publisher (nodes named, with the count of
        publishers: two processes may run nodes of one name)."""
        return {t: [*s.sources, f'{len(s.publisher_gids)} publishers']
                for t, s in self._subs.items()
                if t in T.SAMPLE_TOPICS and len(s.publisher_gids) > 1}

    def diagnostic_status(self):
        """/diagnostics: the bag, messages written, mixed sources."""
        mixed = self.mixed_sources()
        vals = [('bag', str(self.bag)), ('messages', sum(self.counts.values())),
                ('flushes', getattr(self.writer, 'flushes', 0))]
        vals += [(f'count {t}', n) for t, n in self.counts.items()]
        vals += [(f'qos {t}', ','.join(s.policy)) for t, s in self._subs.items()]
        if mixed:
            return ('recording', WARN, 'samples from more than one source: ' +
                    '; '.join(f'{t}: {", ".join(v)}' for t, v in mixed.items()), vals)
        return 'recording', OK, 'closed' if self.closed else 'recording', vals

    def _applied(self, params) -> None:
        names = {p.name for p in params}
        if 'flush_period_s' in names:
            self.destroy_timer(self._flush_timer)
            self._flush_timer = self.create_timer(
                self.get_parameter('flush_period_s').value, self.flush,
                clock=steady_clock())
        if 'flow_topics' in names:
            self.flow_topics = set(self.get_parameter('flow_topics').value or [])
        if 'flow_report_every' in names:
            self.flow.report_every = int(self.get_parameter('flow_report_every').value)

    def _callback(self, topic: str, stamped: bool):
        flow = topic in self.flow_topics
        status = self.topic_types[topic] == STATUS_TYPE
        status_raw = self._status_raw
        writer = self.writer
        received = self.received
        last = self._last

        registered = self._registered

        def on_message(data: bytes) -> None:
            if self.closed or self.fatal_error:
                return
            if topic not in registered:
                sub = self._subs.get(topic)
                if sub is not None and not sub.offered:
                    sub.poll_now()      # the first message came before the offer was seen
                self._register(topic)
            if stamped:
                ns = stamp_ns_from_cdr(data)
                if self.session_ns is None or ns > self.session_ns:
                    self.session_ns = ns
            elif self.session_ns is not None:
                ns = self.session_ns
            else:
                ns = self.get_clock().now().nanoseconds
            try:
                writer.write(topic, ns, data)
            except BagWriteError as exc:
                self._stop_on(exc)
                return
            received[topic] += 1
            if status:      # the newest per (topic, status name): decoded later
                status_raw[(topic, status_name_from_cdr(data))] = data
            if flow and topic in self.flow_topics:
                last[topic] = ns
                self.flow.note(min(last.values()))
        return on_message

    def drain(self, executor, timeout_s: float = 5.0, quiet_s: float = 0.5) -> int:
        """On SIGINT / SIGTERM, before the bag is closed: take what DDS has already
        delivered (acknowledged to the publishers) but the callbacks have not written
        yet — spin until nothing arrives for ``quiet_s``, at most ``timeout_s``. The quiet
        window is long enough for a recorder process that the scheduler sets aside for a
        moment on a loaded machine (0.2 s lost a graph's last status row in one run with
        ten node processes on two cores)."""
        end = time.monotonic() + timeout_s
        last, since = sum(self.received.values()), time.monotonic()
        while time.monotonic() < end and time.monotonic() - since < quiet_s:
            executor.spin_once(timeout_sec=0.02)
            now = sum(self.received.values())
            if now != last:
                last, since = now, time.monotonic()
        return last

    def session_stamp_ns(self) -> int | None:
        """/diagnostics in the bag's time base: the newest stamp written (None before)."""
        return self.session_ns

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (every recorded topic, 0 if none yet)."""
        got = self.writer.counts
        return {t: got.get(t, 0) for t in self.topic_types}

    def flush(self) -> None:
        if not self.closed and not self.fatal_error:
            self._note_statuses()
            try:
                self.writer.flush()
            except BagWriteError as exc:
                self._stop_on(exc)

    def _note_statuses(self) -> None:
        """Read the announcements of the newest message of each status of each status
        topic (decoded here, every flush period and at the close, not per message)."""
        pending = dict(self._status_raw)
        self._status_raw.clear()        # the same dict: the callbacks hold it
        for (topic, _name), data in pending.items():
            try:
                msg = deserialize_message(data, message_class(STATUS_TYPE))
            except Exception:
                continue
            for st in msg.status:
                self.announced.add(topic, st.name, [(kv.key, kv.value) for kv in st.values],
                                   topics=self.topic_types)

    def check_sent(self) -> dict[str, dict]:
        """Topics with fewer messages written than their publishers announced (see the
        module docstring); also kept in :attr:`lost`."""
        self._note_statuses()
        self.lost = missing(self.writer.counts, self.announced.sent(),
                            self.announced.by_topic(), topics=self.topic_types)
        return self.lost

    def _stop_on(self, exc: BagWriteError) -> None:
        """A write error (disk full, I/O error): stop recording and end the node with the
        error's one line (spin_main prints it, exit status 2); the bag keeps its complete
        chunks, which the line says how to recover."""
        self.fatal_error = str(exc)
        self.exit_now, self.exit_status = True, 2

    def close(self) -> dict[str, int]:
        """Finalise the bag (idempotent); returns the per-topic counts."""
        if self.closed:
            return self.counts
        if self.fatal_error:     # the disk refused a write: nothing more goes to the bag
            self.closed = True
            try:
                return self.writer.close(self.custom_data)
            except BagWriteError:
                return self.counts
        for topic in self.topic_types:
            self._register(topic)
        lost = self.check_sent()
        self.closed = True
        sent = self.announced.sent()
        if sent:
            self.custom_data[SENT_KEY] = json.dumps(sent, sort_keys=True)
        if lost:
            self.custom_data[MISSING_KEY] = json.dumps(lost, sort_keys=True)
            line = missing_line(lost)
            if self.context.ok():
                self.get_logger().warning(line)
            else:                   # after a signal: /rosout is gone, say it plainly
                sys.stderr.write(f'[recorder] WARNING: {line}\n')
        self.custom_data['gear_twin.sources'] = json.dumps(self.sources, sort_keys=True)
        mixed = self.mixed_sources()
        if mixed:
            self.custom_data['gear_twin.mixed_sources'] = json.dumps(mixed, sort_keys=True)
            sys.stderr.write(f'[recorder] WARNING: samples from more than one source: '
                             f'{mixed}\n')
        counts = self.writer.close(self.custom_data)
        text = f'bag {self.bag} closed: {sum(counts.values())} messages'
        if self.context.ok():
            self.get_logger().info(text)
        else:                       # after a signal: /rosout is gone, say it plainly
            sys.stderr.write(f'[recorder] {text}\n')
        return counts

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args=None) -> None:
    sys.exit(spin_main(Recorder, args, prog='recorder'))


if __name__ == '__main__':
    main()
