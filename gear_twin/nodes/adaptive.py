"""A subscription whose QoS follows its publishers' offers (rosbag2's adaptation).

:class:`AdaptiveSubscription` subscribes ``topic`` with the profile of
:func:`gear_twin.io.qos_policy.adapt` over the offers of the publishers currently in the
graph (``node.get_publishers_info_by_topic``), polls the graph every ``poll_s`` wall
seconds and, when a publisher appears (or goes) and the adapted reliability or durability
changes, creates the new subscription and retires the old one. The twin's producer
(reliable, transient-local: its flow control, :mod:`gear_twin.nodes.flow`, makes its
stream lossless) is matched reliably, a rig driver with the default QoS (reliable,
volatile) or SensorDataQoS (best effort) gets a volatile / best-effort subscriber. An
override profile (rosbag2's ``--qos-profile-overrides-path`` entry) disables the
adaptation for its topic.

Nothing lost at start: before any publisher is known the subscription is **best effort,
volatile** (:func:`probe_profile`, the ``default``'s depth and history), which matches
every offer, so the first samples of a publisher discovered by the messages themselves
arrive (and no "incompatible QoS" event is raised); when the offers are known the adapted
subscription is created *before* the old one is retired, so the two overlap. During the
overlap both deliver, and a transient-local subscription replays the publisher's
history: every message is delivered once — per subscription the contents of the last
:data:`SEEN_CAP` messages are counted (hash of the serialized bytes), and a copy the
other subscription already delivered is skipped (counted in
:attr:`AdaptiveSubscription.duplicates`; a publisher sending the same bytes twice still
has both delivered). When the publishers go, the subscription stays as it was.
The subscriptions are raw internally; a non-raw caller gets the deserialized message.

A replaced subscription is retired, not destroyed at once: it is destroyed
:data:`RETIRE_S` later — the events executor crashes (SIGSEGV, reproduced) on a
subscription destroyed with an event still queued. It stops delivering as soon as its
successor delivers its first message (which, transient-local, starts with the publisher's
history): a best-effort reader racing a reliable one could deliver the newest messages
first and drop others, and a consumer's progress report would run ahead of what the
reliable one has delivered.

The offers seen (in the rosbag2 metadata layout) are kept in :attr:`offered`, the
publishing nodes in :attr:`sources` (``/ns/node`` names), every publisher seen in
:attr:`publisher_gids` (two processes may run nodes of one name).
"""
from __future__ import annotations

import time
from collections import OrderedDict
from typing import Any, Callable, Mapping

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from rclpy.serialization import deserialize_message

from gear_twin.io.qos_policy import adapt
from gear_twin.nodes.qos import qos_metadata, steady_clock

RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE, 'best_effort': ReliabilityPolicy.BEST_EFFORT,
        'system_default': ReliabilityPolicy.SYSTEM_DEFAULT}
DURABILITY = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
        'volatile': DurabilityPolicy.VOLATILE,
        'system_default': DurabilityPolicy.SYSTEM_DEFAULT}
HISTORY = {'keep_last': HistoryPolicy.KEEP_LAST, 'keep_all': HistoryPolicy.KEEP_ALL,
         'system_default': HistoryPolicy.SYSTEM_DEFAULT}
LIVELINESS = {'automatic': LivelinessPolicy.AUTOMATIC,
         'manual_by_topic': LivelinessPolicy.MANUAL_BY_TOPIC,
         'system_default': LivelinessPolicy.SYSTEM_DEFAULT}


#: wall seconds a replaced subscription lives on (delivering, deduplicated) before it is
#: destroyed
RETIRE_S = 2.0
#: messages remembered (by hash of their bytes) to deliver each once across subscriptions:
#: more than an overlap holds (a transient-local replay of a publisher's 1000 and what is
#: in flight), small enough that the recorder's memory stays flat under a sustained stream
SEEN_CAP = 1 << 13


def probe_profile(default: QoSProfile) -> QoSProfile:
    """Best effort + volatile with ``default``'s depth and history: compatible with any
    offer (the subscription before the publishers are known)."""
    return QoSProfile(depth=default.depth, history=default.history,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def profile_from_override(entry: Mapping[str, Any], default: QoSProfile) -> QoSProfile:
    """A rosbag2 override entry over ``default`` (unspecified policies kept)."""
    q = QoSProfile(depth=entry.get('depth', default.depth),
                   history=HISTORY[entry['history']] if 'history' in entry else default.history,
                   reliability=RELIABILITY[entry['reliability']] if 'reliability' in entry
                   else default.reliability,
                   durability=DURABILITY[entry['durability']] if 'durability' in entry
                   else default.durability)
    if 'liveliness' in entry:
        q.liveliness = LIVELINESS[entry['liveliness']]
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        if key in entry:
            d = entry[key]
            setattr(q, key, Duration(seconds=d['sec'], nanoseconds=d['nsec']))
    if 'avoid_ros_namespace_conventions' in entry:
        q.avoid_ros_namespace_conventions = bool(entry['avoid_ros_namespace_conventions'])
    return q


def offer_dict(qos: QoSProfile) -> dict[str, Any]:
    """A publisher's offered profile in the rosbag2 metadata layout."""
    return qos_metadata(qos)


class AdaptiveSubscription:
    """See the module docstring. ``callback`` receives the message (or bytes with
    ``raw``); ``on_change(self)`` is called after every re-adaptation."""

    def __init__(self, node: Node, msg_cls, topic: str, callback: Callable, *,
                 default: QoSProfile, override: QoSProfile | None = None,
                 raw: bool = False, poll_s: float = 0.25,
                 on_change: Callable[['AdaptiveSubscription'], None] | None = None) -> None:
        self.node = node
        self.msg_cls = msg_cls
        self.topic = topic
        self.resolved = node.resolve_topic_name(topic)
        self.callback = callback
        self.default = default
        self.override = override
        self.raw = raw
        self.on_change = on_change
        self.offered: list[dict[str, Any]] = []
        self.sources: list[str] = []
        self.publisher_gids: set[bytes] = set()
        self.adaptations = 0
        self.duplicates = 0
        self._gids: frozenset = frozenset()
        self.qos = override or probe_profile(default)
        self.sub = None
        self._seen: OrderedDict[int, int] = OrderedDict()     # content -> delivered
        self._retired: list[tuple[float, Any, list[bool]]] = []
        self._muted: list[bool] = [False]
        self._poll(first=True)
        self.timer = node.create_timer(poll_s, self._poll, clock=steady_clock())

    def _forward(self, probe: bool = False,
                 muted: list[bool] | None = None) -> Callable[[bytes], None]:
        """The callback of one subscription of the topic. Each subscription counts the
        messages it got per content (hash of the bytes); a message is delivered when this
        subscription has now seen that content more often than it was delivered — so
        what two overlapping subscriptions both get is delivered once, and a publisher
        that sends the same bytes k times still has them delivered k times. A retired
        subscription is muted (``muted[0]``) at its successor's first message. The probe's first message makes the
        subscription look at the graph at once: a publisher whose first messages arrive
        is (almost always) known by then, so the adapted subscription — and a
        transient-local publisher's replay of its history — starts within a message or
        two instead of up to a poll period later, while a best-effort reader may drop."""
        callback, delivered, msg_cls, raw = self.callback, self._seen, self.msg_cls, self.raw
        mine: OrderedDict[int, int] = OrderedDict()
        polled = [False]

        muted = muted if muted is not None else [False]
        first = [True]

        def forward(data: bytes) -> None:
            if muted[0]:            # retired, and its successor delivers: drop
                return
            if first[0]:            # the successor's first message mutes the retired ones
                first[0] = False
                for entry in self._retired:
                    entry[2][0] = True
            key = hash(data)
            c = mine.get(key, 0) + 1
            mine[key] = c
            if len(mine) > SEEN_CAP:
                mine.popitem(last=False)
            if c <= delivered.get(key, 0):
                self.duplicates += 1
                return
            delivered[key] = c
            if len(delivered) > SEEN_CAP:
                delivered.popitem(last=False)
            callback(data if raw else deserialize_message(data, msg_cls))
            if probe and not polled[0]:
                polled[0] = True
                self._poll()
        return forward

    @property
    def policy(self) -> tuple[str, str]:
        """(reliability, durability) subscribed now."""
        m = qos_metadata(self.qos)
        return m['reliability'], m['durability']

    def poll_now(self) -> None:
        """Look at the graph now (e.g. when a first message arrives before the poll has
        seen its publisher's offer)."""
        self._poll()

    def _poll(self, first: bool = False) -> None:
        now = time.monotonic()
        while self._retired and now - self._retired[0][0] >= RETIRE_S:
            self.node.destroy_subscription(self._retired.pop(0)[1])
        infos = self.node.get_publishers_info_by_topic(self.resolved)
        own = self.node.get_fully_qualified_name()
        for i in infos:     # names may be unknown until the node's info is discovered
            if '_UNKNOWN_' in i.node_name or '_UNKNOWN_' in i.node_namespace:
                continue
            name = '/' + '/'.join(p for p in (i.node_namespace.strip('/'), i.node_name) if p)
            if name != own and name not in self.sources:
                self.sources.append(name)
        gids = frozenset(bytes(i.endpoint_gid) for i in infos)
        if not first and gids == self._gids:
            return
        self._gids = gids
        self.publisher_gids |= gids
        offers = [offer_dict(i.qos_profile) for i in infos]
        for o in offers:
            if o not in self.offered:
                self.offered.append(o)
        if not infos:
            if self.sub is None:        # nobody yet: subscribe what matches any offer
                self._subscribe(self.qos)
            return                      # publishers gone: keep what matched them
        if self.override is not None:
            qos = self.override
        else:
            d = qos_metadata(self.default)
            rel, dur = adapt(offers, (d['reliability'], d['durability']))
            qos = QoSProfile(depth=self.default.depth, history=self.default.history,
                             reliability=RELIABILITY[rel], durability=DURABILITY[dur])
        if self.sub is not None and qos_metadata(qos) == qos_metadata(self.qos):
            return
        old, old_muted = self.sub, self._muted
        self._subscribe(qos)            # the new one first: the two overlap, no gap
        if old is not None:
            self._retired.append((now, old, old_muted))
            self.adaptations += 1
            self.node.get_logger().info(
                f'{self.resolved}: subscription adapted to {qos_metadata(qos)["reliability"]}'
                f', {qos_metadata(qos)["durability"]} for {len(infos)} publisher(s)')
        if self.on_change is not None:
            self.on_change(self)

    def _subscribe(self, qos: QoSProfile) -> None:
        self.qos = qos
        self._muted = [False]
        probe = self.sub is None and self.override is None
        self.sub = self.node.create_subscription(
            self.msg_cls, self.topic, self._forward(probe, self._muted),
            qos, raw=True)
