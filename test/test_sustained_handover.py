"""The adaptive subscription's handover from the best-effort probe to the adapted
subscription, driven message by message (no DDS: a stand-in node records the
subscriptions and the test calls their callbacks in the order a loaded machine can
produce).

The case that lost data: the probe, best effort, drops under load (holes), then the
reliable transient-local successor replays the publisher's history. Delivered as they
came, the replay filled the holes *after* newer samples: the estimator refused them as
out of order (179 of 200 000 /rig/lte missing from a bag). Now every message is
delivered once and in publication order, by header stamp or, without one, by the
position of the successor's first message among the held ones. Exact comparisons: the
messages are bytes.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import pytest

pytest.importorskip("rclpy")


def msg(i: int) -> bytes:
    """A stamped CDR-like message: encapsulation header, stamp (i s), payload."""
    return bytes([0, 1, 0, 0]) + struct.pack("<iI", i, 0) + b"payload-%d" % i


@dataclass
class Info:
    qos_profile: object
    node_name: str = "source"
    node_namespace: str = "/"
    endpoint_gid: bytes = b"gid-1"


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(text)

    def warning(self, text):
        self.lines.append("WARN " + text)


class FakeNode:
    """What AdaptiveSubscription uses of a node; ``infos`` is the graph."""

    def __init__(self):
        self.infos: list[Info] = []
        self.subs: list[tuple[object, object]] = []     # (qos, callback)
        self.destroyed = []
        self.log = Log()

    def resolve_topic_name(self, topic):
        return "/" + topic.lstrip("/")

    def get_publishers_info_by_topic(self, topic):
        return list(self.infos)

    def get_fully_qualified_name(self):
        return "/consumer"

    def create_timer(self, period, callback, clock=None):
        return object()

    def create_subscription(self, msg_cls, topic, callback, qos, raw=False):
        handle = (qos, callback)
        self.subs.append(handle)
        return handle

    def destroy_subscription(self, handle):
        self.destroyed.append(handle)

    def get_logger(self):
        return self.log


def offer(reliable: bool, durable: bool):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                      else DurabilityPolicy.VOLATILE)


def make(keyed: bool):
    from gear_twin.io.bag.messages import stamp_ns_from_cdr
    from gear_twin.nodes.adaptive import AdaptiveSubscription
    from gear_twin.nodes.qos import sample_qos

    node, got = FakeNode(), []
    sub = AdaptiveSubscription(node, object, "rig/gratings", got.append,
                               default=sample_qos(100), raw=True,
                               order_key=stamp_ns_from_cdr if keyed else None)
    return node, sub, got


@pytest.mark.parametrize("keyed", [True, False], ids=["by-stamp", "by-position"])
def test_probe_holes_then_durable_replay_every_message_once_in_order(keyed):
    """The probe gets 3, 5, 6 (1, 2, 4 dropped by best effort) before the graph shows
    the reliable transient-local publisher; its first message polls the graph, which
    now shows it; the successor replays 1..6 and goes on live to 9. Delivered: 1..9,
    each once, in order (before: 3, 5, 6, then 1, 2, 4 after them - out of order)."""
    node, sub, got = make(keyed)
    probe = node.subs[0][1]
    node.infos = [Info(offer(True, True))]
    for i in (3, 5, 6):
        probe(msg(i))
    assert got == [] and len(node.subs) == 2          # held; the successor exists
    assert sub.policy == ("reliable", "transient_local")
    successor = node.subs[1][1]
    probe(msg(7))                                      # still holding: not delivered
    for i in range(1, 10):
        successor(msg(i))
        probe(msg(i + 7))                              # muted after the first
    assert got == [msg(i) for i in range(1, 10)]
    assert sub.held == {"delivered": 0, "replaced": 4, "timed_out": 0}


def test_probe_holes_then_shallow_replay_keeps_what_only_the_probe_has():
    """A transient-local publisher whose history no longer holds the oldest: the probe
    held 1, 2, 4, the successor's replay starts at 3. By stamp, 1 and 2 come first (the
    successor cannot give them), then 3, 4, 5 from the successor."""
    node, sub, got = make(True)
    probe = node.subs[0][1]
    node.infos = [Info(offer(True, True))]
    for i in (1, 2, 4):
        probe(msg(i))
    successor = node.subs[1][1]
    for i in (3, 4, 5):
        successor(msg(i))
    assert got == [msg(i) for i in (1, 2, 3, 4, 5)]
    assert sub.held == {"delivered": 2, "replaced": 1, "timed_out": 0}


@pytest.mark.parametrize("keyed", [True, False], ids=["by-stamp", "by-position"])
def test_volatile_successor_starts_after_what_the_probe_held(keyed):
    """A driver with the default QoS (reliable, volatile): the probe held 1, 2, 3, the
    successor matched at 3 (no replay). Delivered 1, 2, 3, 4, 5 once each."""
    node, sub, got = make(keyed)
    probe = node.subs[0][1]
    node.infos = [Info(offer(True, False))]
    for i in (1, 2, 3):
        probe(msg(i))
    successor = node.subs[1][1]
    for i in (3, 4, 5):
        successor(msg(i))
        probe(msg(i + 1))
    assert got == [msg(i) for i in (1, 2, 3, 4, 5)]
    assert sub.policy == ("reliable", "volatile")


def test_best_effort_publisher_the_probe_delivers_what_it_held_and_goes_on():
    """A SensorDataQoS driver: the adapted profile is the probe's own; what it held (the
    messages before the graph showed the publisher) is delivered in order, then the
    rest as it comes; no second subscription."""
    node, sub, got = make(True)
    probe = node.subs[0][1]
    for i in (1, 2):
        probe(msg(i))            # the graph does not show the publisher yet
    assert got == []
    node.infos = [Info(offer(False, False))]
    sub.poll_now()
    for i in (3, 4):
        probe(msg(i))
    assert got == [msg(i) for i in (1, 2, 3, 4)] and len(node.subs) == 1


def test_a_hold_that_never_resolves_is_delivered_and_logged(monkeypatch):
    """No publisher ever shows in the graph: after HOLD_S the held messages are
    delivered as they came, with one warning line - never dropped silently."""
    import gear_twin.nodes.adaptive as A

    node, sub, got = make(True)
    probe = node.subs[0][1]
    for i in (1, 2):
        probe(msg(i))
    clock = [A.time.monotonic() + A.HOLD_S + 0.1]
    monkeypatch.setattr(A.time, "monotonic", lambda: clock[0])
    sub.poll_now()
    assert got == [msg(1), msg(2)]
    assert sub.held["timed_out"] == 2
    assert sum("WARN" in ln and "2 messages held" in ln for ln in node.log.lines) == 1
