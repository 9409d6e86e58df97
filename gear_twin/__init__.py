"""gear_twin — digital twin of a helical gear test rig (ROS 2 Jazzy, ament_python).

Importing the package is cheap (no numpy, no rclpy). It applies the one process-wide
default this project needs on every machine: DDS discovery stays on the local host
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user has set the variable.
See :mod:`gear_twin.rosenv` and DESIGN.md section 8.
"""
from gear_twin.rosenv import ensure_localhost_discovery as _ensure_localhost_discovery

__version__ = '0.1.0'

_ensure_localhost_discovery()
