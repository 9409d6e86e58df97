"""QoS profiles of the gear_twin topics and stamp conversions.

Per-sample streams are reliable + transient-local with a deep history (``SAMPLE_DEPTH``,
which must exceed every producer's flow-control window), status topics reliable with
depth 1000, ``/clock`` as rosgraph expects. Stamps are integer nanoseconds in the core;
:func:`to_stamp` / :func:`from_stamp` convert at the node boundary.
"""
from __future__ import annotations

from typing import Any

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from gear_twin.io.bag import qos_profile

#: history depth of the per-sample streams (must exceed every producer's max_lag_steps)
SAMPLE_DEPTH = 20000


def sample_qos(depth: int = SAMPLE_DEPTH) -> QoSProfile:
    """Per-sample streams: reliable, keep-last ``depth``, transient-local (a subscriber that
    matches a little late still gets what was published before)."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def status_qos(depth: int = 1000) -> QoSProfile:
    """Diagnostics, drive state, flow reports: reliable, transient-local."""
    return sample_qos(depth)


def clock_qos(depth: int = 1000) -> QoSProfile:
    """/clock: reliable (the recorder keeps every tick); best-effort subscribers such as
    rclpy's time source are compatible."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_metadata(qos: QoSProfile) -> dict[str, Any]:
    """A QoS profile in the rosbag2 metadata layout (for the recorder)."""
    return qos_profile(reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
                       depth=qos.depth,
                       transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                       keep_all=qos.history == HistoryPolicy.KEEP_ALL)


# --------------------------------------------------------------------------- stamps
def to_stamp(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_stamp(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def steady_clock() -> Clock:
    """A clock for wall-time timers that must run whatever the simulated time does."""
    return Clock(clock_type=ClockType.STEADY_TIME)
