"""ROS 2 nodes of gear_twin: the only modules that import rclpy."""
