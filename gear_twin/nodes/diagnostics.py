"""diagnostic_msgs helpers: one DiagnosticArray status from (key, value) pairs, and back.
"""
from __future__ import annotations

from typing import Any, Iterable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from gear_twin.io import topics as T
from gear_twin.nodes.qos import to_stamp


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
