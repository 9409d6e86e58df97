<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_twin</name>
  <version>0.1.0</version>
  <description>
    Digital twin of a helical gear test rig: tooth-surface modification, loaded tooth
    contact analysis, time-varying mesh stiffness, 12-DOF dynamics, genetic-algorithm
    optimisation, and a ROS 2 shell (motor torque, gear dynamics with simulated circular
    gratings, LTE estimator, optimizer, MCAP recorder, bag player).
  </description>
  <maintainer email="gear_twin@example.com">gear_twin maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 runtime -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/twin.launch.py, for full ROS installs (not used by the venv workflow) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python runtime (rosdep keys) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <!--
    pip-only runtime dependencies: they have no rosdep key on every platform, so they are
    not declared as <exec_depend> (rosdep would fail on an unknown key). They are pinned in
    requirements.txt; install them with `pip install -r requirements.txt`:
      mcap, mcap-ros2-support   MCAP writer/reader and ROS 2 decoding (bagio, recorder)
      rosbags                   rosbag2 reader/writer (bagio, bag_player, analysis)
      pymoo                     genetic algorithm (optimize)
      dask, distributed         Dask cluster evaluator back end (evaluator)
      lazy-loader               the packages' lazy public faces (every __init__.py)
  -->

  <!-- tests -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- pip-only test tools (requirements.txt): colcon-core, colcon-ros (colcon-build test) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
