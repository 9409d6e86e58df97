"""Flow control of the sample streams (``/rig/flow``): the producer's :class:`FlowGate`
and the consumer's :class:`FlowReporter`.

A producer of a sample stream (gear_dynamics, bag_player) is told, by its
``flow_consumers`` parameter, which nodes must see every sample (by default the recorder
and the LTE estimator). Each such consumer publishes on ``/rig/flow`` a
``std_msgs/Header`` with ``frame_id`` = its node name and ``stamp`` = the newest sample
it has processed (:class:`FlowReporter`: every ``report_every`` samples and at least every
20 ms of wall time while it progresses). The producer (:class:`FlowGate`) publishes a new
sample only while fewer than ``max_lag_steps`` of its samples are newer than the slowest
consumer's report, and starts only when every consumer has reported once (they report
when their subscriptions exist). With reliable QoS and queue depths above
``max_lag_steps`` no sample can be dropped by a full queue. A consumer that stays silent
for ``flow_timeout_s`` while the producer waits is dropped from the wait (logged, counted)
and re-admitted when it reports again.
"""
from __future__ import annotations

import bisect
import time
from collections.abc import Iterable, Sequence

from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Header

from gear_twin.io import topics as T
from gear_twin.nodes.params import array_param, float_param, int_param
from gear_twin.nodes.qos import (
    SAMPLE_DEPTH,
    from_stamp,
    status_qos,
    steady_clock,
    to_stamp,
)

#: default flow-control window (samples a producer may be ahead of its slowest consumer)
DEFAULT_MAX_LAG = 1024


# --------------------------------------------------------------------------- flow control
class FlowReporter:
    """Consumer side of the flow control: call :meth:`note` with each processed stamp."""

    def __init__(self, node: Node, *, report_every: int = 256, period_s: float = 0.02,
                 name: str | None = None) -> None:
        self.node = node
        self.name = name or node.get_name()
        self.report_every = max(1, int(report_every))
        self.pub = node.create_publisher(Header, T.relative(T.FLOW), status_qos(100))
        self.last_ns = -1
        self._reported_ns = -2
        self._since = 0
        self.reports = 0
        self.timer = node.create_timer(period_s, self._tick, clock=steady_clock())
        self.report()  # "ready": the consumer's subscriptions exist

    def note(self, stamp_ns: int) -> None:
        if stamp_ns > self.last_ns:
            self.last_ns = stamp_ns
        self._since += 1
        if self._since >= self.report_every:
            self.report()

    def report(self) -> None:
        msg = Header(frame_id=self.name, stamp=to_stamp(max(self.last_ns, 0)))
        self.pub.publish(msg)
        self._reported_ns = self.last_ns
        self._since = 0
        self.reports += 1

    def _tick(self) -> None:
        if self.last_ns != self._reported_ns:
            self.report()


class FlowGate:
    """Producer side of the flow control (see the module docstring)."""

    def __init__(self, node: Node, consumers: Sequence[str], *,
                 max_lag: int = DEFAULT_MAX_LAG, timeout_s: float = 10.0) -> None:
        self.node = node
        self.consumers = [c for c in consumers if c]
        self.max_lag = int(max_lag)
        self.timeout_s = float(timeout_s)
        self.progress: dict[str, int] = {}
        self.heard: dict[str, float] = {}
        self.dropped: set[str] = set()
        self.drop_events = 0
        self._stamps: list[int] = []   # published stamps newer than the slowest report
        self._waiting_since: float | None = None
        self.sub = node.create_subscription(Header, T.relative(T.FLOW), self._on_flow, status_qos(100))

    def _on_flow(self, msg: Header) -> None:
        name = msg.frame_id
        if name not in self.consumers:
            return
        ns = from_stamp(msg.stamp)
        self.progress[name] = max(ns, self.progress.get(name, -1))
        self.heard[name] = time.monotonic()
        if name in self.dropped:
            self.dropped.discard(name)
            self.node.get_logger().info(f'flow consumer {name} is back')

    @property
    def active(self) -> list[str]:
        return [c for c in self.consumers if c not in self.dropped]

    def ready(self) -> bool:
        """Every consumer has reported at least once (or was dropped after the timeout)."""
        missing = [c for c in self.active if c not in self.progress]
        if missing:
            self._check_timeout(missing)
            return False
        return True

    def slowest(self) -> int | None:
        act = [self.progress[c] for c in self.active if c in self.progress]
        return min(act) if act else None

    def lag(self) -> int:
        """Published samples newer than the slowest consumer's report."""
        low = self.slowest()
        if low is None:
            if self.consumers and not self.active:     # every consumer dropped: nobody
                self._stamps.clear()                    # to wait for (was: stuck)
            return len(self._stamps)
        cut = bisect.bisect_right(self._stamps, low)
        if cut:
            del self._stamps[:cut]
        return len(self._stamps)

    def allowance(self) -> int:
        """How many more samples may be published now (0: wait)."""
        if not self.consumers:
            return self.max_lag
        if not self.ready():
            return 0
        room = self.max_lag - self.lag()
        if room <= 0:
            low = self.slowest()
            slow = [c for c in self.active if self.progress.get(c, -1) == low]
            self._check_timeout(slow)
            return 0
        self._waiting_since = None
        return room

    def published(self, stamps_ns: Iterable[int]) -> None:
        if self.consumers:
            self._stamps.extend(int(s) for s in stamps_ns)

    def _check_timeout(self, suspects: list[str]) -> None:
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = now
            return
        if now - self._waiting_since < self.timeout_s:
            return
        for c in suspects:
            if now - self.heard.get(c, self._waiting_since) >= self.timeout_s:
                self.dropped.add(c)
                self.drop_events += 1
                self.node.get_logger().warning(
                    f'flow consumer {c} silent for {self.timeout_s:g} s: no longer waited for')
        self._waiting_since = None

    def unconfirmed(self, last_ns: int | None) -> dict[str, int]:
        """Active consumers that have not confirmed the sample stamped ``last_ns``, and how
        many of the published samples each still lacks."""
        if last_ns is None or not self.consumers:
            return {}
        self.lag()          # trims the stamps every consumer has confirmed
        out = {}
        for c in self.active:
            got = self.progress.get(c, -1)
            if got < last_ns:
                out[c] = len(self._stamps) - bisect.bisect_right(self._stamps, got)
        return out

    def drained(self) -> bool:
        """True when every active consumer has reported the last published sample."""
        return not self.consumers or self.lag() == 0

    def wait_drained(self, executor, publishers=(), timeout_s: float = 5.0) -> bool:
        """Spin ``executor`` until every consumer has caught up and the ``publishers``
        are acknowledged by every reliable subscriber, at most ``timeout_s`` wall seconds
        in all (no per-publisher cap: a slow subscriber is waited for, not reported)."""

        end = time.monotonic() + timeout_s
        pending = list(publishers)
        while True:
            if self.drained():
                pending = [p for p in pending
                           if not p.wait_for_all_acked(Duration(nanoseconds=1_000_000))]
                if not pending:
                    return True
            if time.monotonic() >= end:
                return False
            executor.spin_once(timeout_sec=0.02)


def declare_flow_params(node: Node, default_consumers: Sequence[str]) -> None:
    """The flow-control parameters shared by producers."""
    array_param(node, 'flow_consumers', list(default_consumers), 'string',
                'nodes that must see every sample (they report on /rig/flow); '
                'empty: no flow control')
    int_param(node, 'max_lag_steps', DEFAULT_MAX_LAG, 1, SAMPLE_DEPTH // 2,
              'samples the producer may be ahead of its slowest flow consumer '
              '(<= half the queue depth)')
    float_param(node, 'flow_timeout_s', 10.0, 0.1, 3600.0,
                'wall seconds a silent consumer is waited for before it is dropped')


def make_gate(node: Node) -> FlowGate:
    return FlowGate(node, node.get_parameter('flow_consumers').value or [],
                    max_lag=node.get_parameter('max_lag_steps').value,
                    timeout_s=node.get_parameter('flow_timeout_s').value)
