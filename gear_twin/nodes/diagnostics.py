"""diagnostic_msgs helpers: one DiagnosticArray status from (key, value) pairs, and back;
:class:`DiagnosticsPublisher`, every node's status on ``/diagnostics``.
"""
from __future__ import annotations

from typing import Any
from collections.abc import Iterable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from gear_twin.io import topics as T
from gear_twin.nodes.qos import status_qos, steady_clock, to_stamp


def diagnostic(stamp_ns: int, name: str, values: Iterable[tuple[str, Any]], *,
               level: int = 0, message: str = '', hardware_id: str = 'gear_twin'):
    """A diagnostic_msgs/DiagnosticArray with one status."""

    arr = DiagnosticArray()
    arr.header.stamp = to_stamp(stamp_ns)
    arr.header.frame_id = T.FRAME_ID
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                          hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values]
    arr.status = [st]
    return arr


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float) or type(v).__name__.startswith('float'):
        return repr(float(v))   # shortest string that round-trips exactly
    if type(v).__name__.startswith(('int', 'uint')):
        return str(int(v))
    return str(v)


def values_dict(status: Any) -> dict[str, str]:
    """key -> value of a diagnostic_msgs/DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


# --------------------------------------------------------------------------- /diagnostics
#: DiagnosticStatus levels
OK, WARN, ERROR = 0, 1, 2


class DiagnosticsPublisher:
    """Publishes ``node.diagnostic_status()`` -> ``(what, level, message, values)`` (or
    :func:`default_status`) on
    ``diagnostics`` (``/diagnostics`` in the root namespace: the convention that
    rqt_robot_monitor and Foxglove read) every ``period_s`` wall seconds, as one status
    named ``<node name>: <what>``. A node with ``session_stamp_ns()`` (the estimator: the
    stamp of its newest sample, None before the first) stamps it in that clock, so a rig
    session's diagnostics share the samples' time base."""

    def __init__(self, node, period_s: float = 1.0) -> None:
        self.node = node
        self.pub = node.create_publisher(DiagnosticArray, T.relative(T.DIAGNOSTICS),
                                         status_qos(10))
        self.count = 0
        self.timer = node.create_timer(period_s, self.publish, clock=steady_clock())

    def publish(self) -> None:
        own = getattr(self.node, 'diagnostic_status', None)
        what, level, message, values = own() if own is not None else default_status(self.node)
        session = getattr(self.node, 'session_stamp_ns', None)   # the samples' clock
        stamp = session() if session is not None else None
        if stamp is None:
            stamp = self.node.get_clock().now().nanoseconds
        self.pub.publish(diagnostic(stamp, f'{self.node.get_name()}: {what}', values,
                                    level=level, message=message))
        self.count += 1


def default_status(node) -> tuple[str, int, str, list[tuple[str, Any]]]:
    """A node's messages published per topic and, for a producer, its flow control:
    WARN while a flow consumer is dropped from the wait."""
    vals: list[tuple[str, Any]] = [(f'published {t}', n) for t, n in
                                   sorted(getattr(node, 'published', {}).items())]
    gate = getattr(node, 'gate', None)
    level, message = OK, 'running'
    if gate is not None and gate.consumers:
        vals += [('flow_consumers', ','.join(gate.consumers)),
                 ('flow_dropped', ','.join(sorted(gate.dropped))),
                 ('flow_drop_events', gate.drop_events)]
        if gate.dropped:
            level, message = WARN, f'flow consumers not answering: {sorted(gate.dropped)}'
    return 'status', level, message, vals
