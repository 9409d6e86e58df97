"""Delivering the tail of a producer's per-step topics when it stops (SIGINT / SIGTERM).

A stopped simulation must lose nothing in flight: :func:`deliver_tail` waits until every
active flow consumer has reported on /rig/flow the stamp of the last step published (the
recorder reports the oldest of the newest stamps of all its sample topics, so every
per-step topic must have arrived). The per-step publishers stay alive meanwhile: a sample
lost on the transport is repaired only on the writer's next heartbeat, seconds later on a
loaded machine, with everything behind it held back in order. Then their acknowledgments
(``wait_for_all_acked``) are waited for at most ``ACK_GRACE_S`` more (without flow
consumers they are the criterion).
"""
from __future__ import annotations

import time
from typing import Any
from collections.abc import Iterable, Sequence

from rclpy.duration import Duration

#: on a stop, wall s the per-step publishers are still waited for (acknowledgments of
#: readers that are not flow consumers) after the flow consumers confirmed the tail
ACK_GRACE_S = 1.0


def deliver_tail(node: Any, executor: Any, gate: Any, last_stamp: int | None,
                 per_step: Sequence[tuple[str, Any]], others: Iterable[Any],
                 published: dict, timeout_s: float) -> bool:
    """Spin ``executor`` until the tail up to ``last_stamp`` (ns) of the ``per_step``
    (topic, publisher) pairs is delivered (module docstring), at most ``timeout_s`` wall
    seconds in all; then briefly wait for the acknowledgments of ``others`` (status,
    clock). ``gate``: the node's flow gate; ``published``: counts per topic. Logs on
    ``node``: on giving up a warning names the consumers, how many samples each lacks,
    and the published counts. Returns True when the tail was delivered."""
    t0 = time.monotonic()
    end = t0 + timeout_s
    last = last_stamp
    unacked = {topic: pub for topic, pub in per_step if published[topic]}
    poll = Duration(nanoseconds=1_000_000)

    def behind() -> dict[str, int]:
        """Active consumers that have not confirmed ``last``: samples they lack."""
        return gate.unconfirmed(last)

    t_conf = t_ack = None
    while True:
        for topic in list(unacked):
            if unacked[topic].wait_for_all_acked(poll):
                del unacked[topic]
        lacking = behind()
        now = time.monotonic()
        if not lacking and t_conf is None:
            t_conf = now
        if not unacked and t_ack is None:
            t_ack = now
        if not lacking and (not unacked or (gate.consumers and
                                            now - t_conf >= ACK_GRACE_S)):
            break
        if now >= end:
            break
        executor.spin_once(timeout_sec=0.01)
    for pub in others:   # briefly: not per-step samples
        pub.wait_for_all_acked(Duration(seconds=max(0.01, min(0.2, end - time.monotonic()))))
    waited = time.monotonic() - t0
    counts = ', '.join(f'{t} {published[t]}' for t, _ in per_step)
    tail = f'the tail up to {(last or 0) * 1e-9:.6f} s'
    if lacking:
        parts = [f'{c} lacks {n} samples (confirmed up to '
                 f'{max(gate.progress.get(c, -1), 0) * 1e-9:.6f} s)'
                 for c, n in lacking.items()]
        if unacked:
            parts.append('not acknowledged by every reader: ' + ', '.join(unacked))
        node.get_logger().warning(
            f'stopping: gave up after {waited:.2f} s (flow_timeout_s) waiting for '
            f'{tail} to be delivered: {"; ".join(parts)}; published {counts}')
        return False
    if unacked and not gate.consumers:
        node.get_logger().warning(
            f'stopping: gave up after {waited:.2f} s (flow_timeout_s): {tail} not '
            f'acknowledged by every reader of {", ".join(unacked)}; published {counts}')
        return False
    dropped = f' (not waited for: {", ".join(sorted(gate.dropped))})' if gate.dropped \
        else ''
    acked = f'acknowledged by every reader in {t_ack - t0:.2f} s' if not unacked else (
        f'acknowledgments of {", ".join(unacked)} still pending after {waited:.2f} s '
        f'(a reader acknowledges on the writer\'s next heartbeat)')
    confirmed = f'confirmed by the flow consumers in {t_conf - t0:.2f} s{dropped}' \
        if gate.consumers else 'no flow consumers'
    node.get_logger().info(f'stopped: {tail} delivered: {confirmed}, {acked}; '
                           f'published {counts}')
    return True
