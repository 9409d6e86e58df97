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

Nothing lost at start, nothing out of order: before any publisher is known the
subscription is **best effort, volatile** (:func:`probe_profile`, the ``default``'s
depth and history), which matches every offer, so the first samples of a publisher
discovered by the messages themselves arrive (and no "incompatible QoS" event is raised).
The probe *holds* what it receives until the offers are known (its first message looks
at the graph at once): if the adapted profile is the probe's own (best-effort
publishers) it delivers what it held and goes on; otherwise the adapted subscription is
created *before* the probe is retired, so the two overlap, and the probe keeps holding
until its successor's first message. That message decides, in publication order, which
of the held ones come first: those older than it (by ``order_key`` — the header stamp of
a stamped type — when given, else by its position among the held ones; a transient-local
successor replays the publisher's history, so with neither everything held is taken to
be replayed, a volatile successor starts after everything held) are delivered, the rest
are dropped because the successor delivers them. A best-effort probe drops under load:
delivering its messages as they came, the holes it left were filled by the successor's
replay *after* newer samples — out of order (the estimator refused them as
``out_of_order``: 179 of 200 000 ``/rig/lte`` missing from a bag at machine load 4.8;
25-513 of 5000 with the consumers stopped for 0.5 s during the first flow window). A
probe that still holds after :data:`HOLD_S` (no publisher in the graph, a successor that
never delivers) delivers what it held (never dropped silently).

After the handover every message is delivered once — per subscription the contents of
the last :data:`SEEN_CAP` messages are counted (hash of the serialized bytes), and a copy
the other subscription already delivered is skipped (counted in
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
from typing import Any
from collections.abc import Callable, Mapping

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

from gear_twin.io import adapt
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
#: wall seconds the probe holds its messages at most (no publisher in the graph yet, or a
#: successor that never delivers) before it delivers them as they came (logged); a
#: successor's first message may take a second or more on a loaded machine
HOLD_S = 5.0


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
    ``raw``); ``on_change(self)`` is called after every re-adaptation; ``order_key(bytes)``
    (optional) gives a message's place in its publisher's order (e.g. the header stamp)."""

    def __init__(self, node: Node, msg_cls, topic: str, callback: Callable, *,
                 default: QoSProfile, override: QoSProfile | None = None,
                 raw: bool = False, poll_s: float = 0.25,
                 on_change: Callable[[AdaptiveSubscription], None] | None = None,
                 order_key: Callable[[bytes], Any] | None = None) -> None:
        self.node = node
        self.msg_cls = msg_cls
        self.topic = topic
        self.resolved = node.resolve_topic_name(topic)
        self.callback = callback
        self.default = default
        self.override = override
        self.raw = raw
        self.on_change = on_change
        self.order_key = order_key
        self.offered: list[dict[str, Any]] = []
        self.sources: list[str] = []
        self.publisher_gids: set[bytes] = set()
        self.adaptations = 0
        self.duplicates = 0
        #: messages the probe held: delivered before the successor's first, dropped
        #: (the successor delivered them), delivered when the hold timed out
        self.held = {'delivered': 0, 'replaced': 0, 'timed_out': 0}
        self._gids: frozenset = frozenset()
        self.qos = override or probe_profile(default)
        self.sub = None
        self._seen: OrderedDict[int, int] = OrderedDict()     # content -> delivered
        self._retired: list[tuple[float, Any, list[bool]]] = []
        self._muted: list[bool] = [False]
        # the probe's hold: its messages (bytes) and counts-per-content, while the
        # adaptation is undecided or its successor has not delivered yet
        self._hold: list[bytes] | None = None
        self._hold_since: float | None = None
        self._probe_sub = None
        self._probe_mine: OrderedDict[int, int] | None = None
        self._successor_durable = False
        self._poll(first=True)
        self.timer = node.create_timer(poll_s, self._poll, clock=steady_clock())

    # ------------------------------------------------------------------ delivery
    def _emit(self, mine: OrderedDict, data: bytes) -> None:
        """Deliver ``data`` unless the other subscription already delivered this copy
        (counts per content, module docstring)."""
        delivered = self._seen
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
        self.callback(data if self.raw else deserialize_message(data, self.msg_cls))

    def _release(self, keep: int | None, why: str) -> None:
        """End the probe's hold: deliver its first ``keep`` held messages (all: None)."""
        held, self._hold, self._hold_since = self._hold or [], None, None
        keep = len(held) if keep is None else keep
        if why == 'timed_out' and held:
            self.node.get_logger().warning(
                f'{self.resolved}: {len(held)} messages held by the best-effort probe '
                f'delivered as they came (no adapted subscription delivered within '
                f'{HOLD_S:g} s): an order break or a gap may follow')
        self.held[why] += keep
        self.held['replaced'] += len(held) - keep
        for data in held[:keep]:
            self._emit(self._probe_mine, data)

    def _older_than(self, first: bytes) -> int:
        """How many held messages precede the successor's first message ``first``."""
        held = self._hold or []
        if self.order_key is not None:
            try:
                k = self.order_key(first)
                return sum(1 for d in held if self.order_key(d) < k)
            except Exception:
                pass
        if first in held:
            return held.index(first)
        return 0 if self._successor_durable else len(held)

    def _forward(self, probe: bool = False,
                 muted: list[bool] | None = None) -> Callable[[bytes], None]:
        """The callback of one subscription of the topic. The probe holds while
        :attr:`_hold` is a list (module docstring); its first message makes the
        subscription look at the graph at once, so the adapted subscription — and a
        transient-local publisher's replay of its history — starts within a message or
        two instead of up to a poll period later. A retired subscription is muted
        (``muted[0]``) at its successor's first message, which also ends the hold."""
        mine: OrderedDict[int, int] = OrderedDict()
        if probe:
            self._probe_mine = mine
        polled = [False]
        muted = muted if muted is not None else [False]
        first = [True]

        def forward(data: bytes) -> None:
            if muted[0]:            # retired, and its successor delivers: drop
                return
            if probe and self._hold is not None:
                self._hold.append(data)
                if self._hold_since is None:
                    self._hold_since = time.monotonic()
                if not polled[0]:
                    polled[0] = True
                    self._poll()
                elif len(self._hold) > self.default.depth:
                    self._release(None, 'timed_out')
                return
            if first[0]:            # the successor's first message mutes the retired ones
                first[0] = False
                if not probe and self._hold is not None:
                    self._release(self._older_than(data), 'delivered')
                for entry in self._retired:
                    entry[2][0] = True
            self._emit(mine, data)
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
        if self._hold_since is not None and now - self._hold_since >= HOLD_S:
            self._release(None, 'timed_out')
        while self._retired and now - self._retired[0][0] >= RETIRE_S:
            if self._hold is not None and self._retired[0][1] is self._probe_sub:
                break                   # still holding: its messages are not lost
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
                self._subscribe(self.qos, hold=self.override is None)
            return                      # publishers gone: keep what matched them
        if self.override is not None:
            qos = self.override
        else:
            d = qos_metadata(self.default)
            rel, dur = adapt(offers, (d['reliability'], d['durability']))
            qos = QoSProfile(depth=self.default.depth, history=self.default.history,
                             reliability=RELIABILITY[rel], durability=DURABILITY[dur])
        if self.sub is not None and qos_metadata(qos) == qos_metadata(self.qos):
            if self._hold is not None and not self._retired:
                self._release(None, 'delivered')    # the probe is the adapted profile
            return
        old, old_muted = self.sub, self._muted
        self._subscribe(qos)            # the new one first: the two overlap, no gap
        if old is not None:
            self._successor_durable = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            self._retired.append((now, old, old_muted))
            self.adaptations += 1
            self.node.get_logger().info(
                f'{self.resolved}: subscription adapted to {qos_metadata(qos)["reliability"]}'
                f', {qos_metadata(qos)["durability"]} for {len(infos)} publisher(s)')
        if self.on_change is not None:
            self.on_change(self)

    def _subscribe(self, qos: QoSProfile, hold: bool = False) -> None:
        self.qos = qos
        self._muted = [False]
        probe = self.sub is None and self.override is None
        if hold:
            self._hold = []             # the probe proper: hold until the offers decide
        self.sub = self.node.create_subscription(
            self.msg_cls, self.topic, self._forward(probe, self._muted),
            qos, raw=True)
        if probe:
            self._probe_sub = self.sub
