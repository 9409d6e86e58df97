"""ROS environment defaults shared by every gear_twin process that starts rclpy.

DDS discovery must stay on the local host on these machines (DESIGN.md section 8):
without ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, Fast DDS announces itself to the
multicast group 239.255.0.1 on every interface. The variable is read by ``rcl`` when the
context is initialised, so it must be in ``os.environ`` *before* ``rclpy.init()``.

Every node's ``main`` calls :func:`ensure_localhost_discovery` first::

    from gear_twin.runtime.rosenv import ensure_localhost_discovery

    def main(args=None):
        ensure_localhost_discovery()
        rclpy.init(args=args)
        ...

A value the user has set (e.g. ``SUBNET`` on a real rig network) is left alone.
Importing :mod:`gear_twin` already applies the same default; the explicit call keeps the
rule visible at the place where it matters and survives a ``main`` imported in an
unusual way. This module does not import rclpy.
"""
from __future__ import annotations

import os

#: environment variable read by rcl (ROS 2 Iron and later) and its project default
DISCOVERY_RANGE_VAR = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'


def ensure_localhost_discovery() -> str:
    """Default ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to ``LOCALHOST``; return the value in force.

    Call before ``rclpy.init()``. An existing non-empty user setting wins; an empty one
    (which rcl would read as its default, ``SUBNET``) is replaced.
    """
    if not os.environ.get(DISCOVERY_RANGE_VAR):
        os.environ[DISCOVERY_RANGE_VAR] = DEFAULT_DISCOVERY_RANGE
    return os.environ[DISCOVERY_RANGE_VAR]
