"""``bag_player``: replay a rosbag2 bag (recorded or measured) with its own ``/clock``.

Messages are published unchanged (serialized CDR) on their recorded topics, in bag-time
order, paced by the wall clock at ``rate`` × recorded speed (``rate`` 0: as fast as the
flow control lets it). With ``publish_clock`` the player owns ``/clock``: before a message
whose bag time is newer than the last clock it publishes the bag time (at most every
``clock_period_s`` of bag time), so nodes with ``use_sim_time`` run on the recorded
time. The recorded ``/clock`` topic is then not replayed.

With ``flow_consumers`` (e.g. ``['lte_estimator', 'recorder']``) the player waits for
them like gear_dynamics does, so a replay into the estimator and a new recording loses
nothing at any rate. When the bag is exhausted (and the consumers have caught up) the
node logs it and completes ``finished``; with ``exit_when_done`` the process ends.

Each topic is published with its *recorded* offered QoS (the least strict reliability and
durability of the profiles in the bag's metadata, like rosbag2's player; the depth at least
the twin's own), by its relative name (``rig/gratings``: in the node's namespace). A topic
whose message type is not installed (e.g. ``/tf`` without tf2_msgs) is skipped with one
warning naming it; the rest is played. At the end the player waits — up to
``flow_timeout_s`` in all — until its flow consumers have confirmed every sample and every
reliable subscriber has acknowledged every message, and warns only if that time ran out.

Run: ``ros2 run gear_twin bag_player --ros-args -p bag:=bags/lte -p rate:=10.0``.
"""
from __future__ import annotations

import sys
import time
from collections import Counter
from pathlib import Path

from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from gear_twin.errors import GearTwinError
from gear_twin.io import adapt, topics as T
from gear_twin.io.bag import open_reader
from gear_twin.nodes.adaptive import DURABILITY, RELIABILITY
from gear_twin.nodes.diagnostics import DiagnosticsPublisher
from gear_twin.nodes.flow import declare_flow_params, make_gate
from gear_twin.nodes.names import node_kwargs
from gear_twin.nodes.params import (
    array_param,
    bool_param,
    float_param,
    int_param,
    str_param,
)
from gear_twin.nodes.qos import clock_qos, qos_metadata, steady_clock, to_stamp
from gear_twin.nodes.recorder import message_class, qos_for
from gear_twin.nodes.spin import spin_main


class BagPlayer(Node):
    """Replays a bag at a chosen rate."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_player', **node_kwargs(kwargs))
        bag = str_param(self, 'bag', '', 'bag directory (or .mcap file) to replay',
                          read_only=True)
        float_param(self, 'rate', 1.0, 0.0, 1e5,
                      'replay speed relative to the recording (0: as fast as possible, '
                      'flow-controlled)')
        array_param(self, 'topics', [], 'string',
                      'topics to replay (empty: every topic except /clock)', read_only=True)
        bool_param(self, 'publish_clock', True, 'publish /clock from the bag time')
        float_param(self, 'clock_period_s', 0.0, 0.0, 10.0,
                      'least bag time between /clock messages (0: before every newer '
                      'message)')
        float_param(self, 'start_delay_s', 0.5, 0.0, 600.0,
                      'wall seconds to wait before the first message (subscribers match)')
        bool_param(self, 'loop', False, 'start again at the end (stamps then repeat)')
        int_param(self, 'batch', 500, 1, 1000000, 'most messages per timer tick')
        bool_param(self, 'exit_when_done', True, 'main() returns when the bag is done')
        declare_flow_params(self, [])
        if not bag:
            raise GearTwinError('bag_player: parameter bag is empty; give -p bag:=PATH')
        self.bag = Path(bag)
        self._reader = open_reader(self.bag)
        wanted = set(self.get_parameter('topics').value or [])
        publish_clock = self.get_parameter('publish_clock').value

        def keep(c) -> bool:
            if c.topic == T.CLOCK and publish_clock:
                return False          # the player makes its own /clock
            return c.topic in wanted if wanted else True

        conns = [c for c in self._reader.connections if keep(c)]
        if wanted and not conns:
            raise GearTwinError(f'bag {bag!r} has none of the topics {sorted(wanted)}')
        self.pubs = {}
        self.skipped: dict[str, str] = {}
        self.replay_qos: dict[str, tuple[str, str]] = {}
        for c in conns:
            if c.topic in self.pubs or c.topic in self.skipped:
                continue
            try:
                cls = message_class(c.msgtype)
            except GearTwinError:
                self.skipped[c.topic] = c.msgtype
                continue
            qos = replay_qos(c, qos_for(c.topic))
            self.replay_qos[c.topic] = (qos_metadata(qos)['reliability'],
                                        qos_metadata(qos)['durability'])
            name = T.relative(c.topic) if c.topic in T.TOPIC_TYPES else c.topic
            self.pubs[c.topic] = self.create_publisher(cls, name, qos)
        if self.skipped:
            self.get_logger().warning(
                'skipping topics whose message type is not installed: ' +
                ', '.join(f'{t} ({m})' for t, m in sorted(self.skipped.items())))
        conns = [c for c in conns if c.topic in self.pubs]
        if not conns:
            raise GearTwinError(f'bag {bag!r}: no topic to replay (types not installed: '
                                f'{sorted(set(self.skipped.values()))})')
        self._conns = conns
        self.clock_pub = self.create_publisher(Clock, T.CLOCK, clock_qos())
        self.gate = make_gate(self)
        self.published: Counter[str] = Counter()
        self.done = False
        self.finished = Future()   # done and every flow consumer has caught up
        self._iter = None
        self._pending = None
        self._t0_bag: int | None = None
        self._t0_wall: float | None = None
        self._last_clock = -1
        self._start = time.monotonic()
        self.tail_warnings = 0
        self.timer = self.create_timer(0.001, self._tick, clock=steady_clock())
        self.diagnostics = DiagnosticsPublisher(self)
        self.get_logger().info(f'replaying {len(conns)} topics of {self.bag}')

    def _messages(self):
        while True:
            yield from self._reader.messages(connections=self._conns)
            if not self.get_parameter('loop').value:
                return

    def _tick(self) -> None:
        if self.done:
            if not self.finished.done() and self.gate.drained():
                self.finished.set_result(True)
            return
        if time.monotonic() - self._start < self.get_parameter('start_delay_s').value:
            return
        if self._iter is None:
            if not self._matched():
                return
            self._iter = self._messages()
        rate = self.get_parameter('rate').value
        batch = self.get_parameter('batch').value
        allowance = self.gate.allowance()
        if allowance <= 0:
            return
        sent_samples = 0
        stamps = []
        for _ in range(batch):
            if self._pending is None:
                try:
                    self._pending = next(self._iter)
                except StopIteration:
                    self._finish()
                    break
            conn, t_ns, raw = self._pending
            if self._t0_bag is None:
                self._t0_bag, self._t0_wall = t_ns, time.monotonic()
            if rate > 0:
                due = self._t0_wall + (t_ns - self._t0_bag) * 1e-9 / rate
                if time.monotonic() < due:
                    break
            sample = conn.topic in T.SAMPLE_TOPICS
            if sample and sent_samples >= allowance:
                break
            self._publish_clock(t_ns)
            self.pubs[conn.topic].publish(raw)
            self.published[conn.topic] += 1
            if sample:
                sent_samples += 1
                stamps.append(t_ns)
            self._pending = None
        self.gate.published(stamps)

    def _matched(self) -> bool:
        """Before the first message: every subscription in the graph on a replayed topic
        is matched (a subscriber that adapts its QoS to ours has done so: a volatile
        replay would lose what it missed) and, with flow consumers, each sample topic has
        a matched subscriber (discovery may not have shown them yet), at most
        ``flow_timeout_s`` (then one warning)."""
        need = 1 if self.gate.consumers else 0      # a flow consumer must be subscribed
        unmatched = [p.topic_name for t, p in self.pubs.items()
                     if p.get_subscription_count() < max(
                         len(self.get_subscriptions_info_by_topic(p.topic_name)),
                         need if t in T.SAMPLE_TOPICS else 0)]
        if not unmatched:
            return True
        if time.monotonic() - self._start > float(self.get_parameter('flow_timeout_s').value):
            self.get_logger().warning(f'starting although subscribers of {unmatched} do not '
                                      f'match the replayed QoS {self.replay_qos}')
            return True
        return False

    def _publish_clock(self, t_ns: int, force: bool = False) -> None:
        if not self.get_parameter('publish_clock').value:
            return
        period = int(self.get_parameter('clock_period_s').value * 1e9)
        if force or (t_ns > self._last_clock and (self._last_clock < 0 or
                                                  t_ns - self._last_clock >= period)):
            self.clock_pub.publish(Clock(clock=to_stamp(t_ns)))
            self.published[T.CLOCK] += 1
            self._last_clock = t_ns

    def drain(self, executor, timeout_s: float | None = None) -> bool:
        """Stop replaying; wait (at most ``flow_timeout_s``) until the consumers have what
        was published, and say so if they do not."""
        self.done = True
        if timeout_s is None:
            timeout_s = float(self.get_parameter('flow_timeout_s').value)
        ok = self.gate.wait_drained(executor, list(self.pubs.values()) + [self.clock_pub],
                                    timeout_s)
        if not ok:
            self.tail_warnings += 1
            self.get_logger().warning(
                f'stopping: the flow consumers had not confirmed every replayed sample '
                f'after {timeout_s:g} s (flow_timeout_s); the tail may be missing downstream')
        return ok

    @property
    def exit_now(self) -> bool:
        """spin_main ends when this is true: replay finished and exit_when_done."""
        return self.finished.done() and bool(self.get_parameter('exit_when_done').value)

    def _finish(self) -> None:
        self.done = True
        self.get_logger().info(f'bag done: {sum(self.published.values())} messages')

    def diagnostic_status(self):
        """/diagnostics: progress of the replay, skipped topics."""
        vals = [('bag', str(self.bag)), ('done', self.done),
                ('published', sum(self.published.values()))]
        vals += [(f'skipped {t}', m) for t, m in self.skipped.items()]
        vals += [(f'qos {t}', ','.join(q)) for t, q in self.replay_qos.items()]
        level = 1 if self.skipped or self.tail_warnings else 0
        return 'replay', level, ('skipped ' + ', '.join(self.skipped)) if self.skipped \
            else ('done' if self.done else 'playing'), vals

    def destroy_node(self):
        try:
            self._reader.close()
        except Exception:
            pass
        return super().destroy_node()


def recorded_offers(conn) -> list[dict]:
    """The offered QoS profiles a bag recorded for a connection (rosbag2 metadata)."""
    ext = getattr(conn, 'ext', None)
    out = []
    for q in getattr(ext, 'offered_qos_profiles', None) or ():
        if isinstance(q, dict):
            out.append(q)
        else:                       # rosbags' Qos named tuple
            out.append({'reliability': q.reliability.name.lower(),
                        'durability': q.durability.name.lower(), 'depth': int(q.depth)})
    return [o for o in out if o.get('reliability') in ('reliable', 'best_effort')]


def replay_qos(conn, default):
    """The publisher profile replaying ``conn``: the recorded offers' least strict
    reliability / durability (the default's without a record), depth >= the default's."""
    offers = recorded_offers(conn)
    d = qos_metadata(default)
    rel, dur = adapt(offers, (d['reliability'], d['durability']))
    depth = max([default.depth] + [int(o.get('depth') or 0) for o in offers])
    return type(default)(depth=depth, history=default.history, reliability=RELIABILITY[rel],
                         durability=DURABILITY.get(dur, default.durability))


def main(args=None) -> None:
    sys.exit(spin_main(BagPlayer, args, prog='bag_player'))


if __name__ == '__main__':
    main()
