"""Smoke test of the ROS 2 runtime from the PyPI wheels: two real rclpy nodes, one
publisher and one subscriber of std_msgs/String with reliable QoS, in one process.

Runs only in a loopback-only network namespace (``make test``), with DDS discovery
limited to the local host.
"""
from __future__ import annotations

import os
import time

import pytest

N_MESSAGES = 20
#: total budget for discovery + 20 messages; a healthy run needs well under a second
BUDGET_S = 10.0

pytestmark = pytest.mark.ros


def test_discovery_range_is_localhost() -> None:
    """rcl reads this variable at rclpy.init(); anything but LOCALHOST may multicast."""
    assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def test_twenty_reliable_messages_arrive_in_order() -> None:
    """All 20 messages arrive, none lost or reordered (reliable QoS, depth > 20, the
    publisher waits until the subscription is matched), within 10 s in total."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from gear_twin.runtime.rosenv import ensure_localhost_discovery

    assert ensure_localhost_discovery() == 'LOCALHOST'
    qos = QoSProfile(depth=N_MESSAGES + 10, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    context = Context()
    rclpy.init(context=context)
    start = time.monotonic()
    deadline = start + BUDGET_S
    try:
        talker = Node('smoke_talker', context=context)
        listener = Node('smoke_listener', context=context)
        received: list[str] = []
        pub = talker.create_publisher(String, 'gear_twin_smoke', qos)
        listener.create_subscription(String, 'gear_twin_smoke',
                                     lambda msg: received.append(msg.data), qos)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(talker)
        executor.add_node(listener)

        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() >= 1, 'subscriber never matched'

        sent = [f'mesh {i}' for i in range(N_MESSAGES)]
        for data in sent:
            pub.publish(String(data=data))
        while len(received) < N_MESSAGES and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        elapsed = time.monotonic() - start

        assert received == sent
        assert elapsed <= BUDGET_S
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
