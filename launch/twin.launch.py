"""Launch the gear_twin graph in a ROS 2 (Jazzy) workspace, one process per node.

    colcon build --packages-select gear_twin && source install/setup.bash
    ros2 launch gear_twin twin.launch.py mode:=sweep bag:=bags/sweep-1
    ros2 launch gear_twin twin.launch.py mode:=lte bag:=bags/lte-1
    ros2 launch gear_twin twin.launch.py mode:=idle      # then: ros2 service call
        # /optimizer/start_sweep std_srvs/srv/Trigger

Arguments: ``params_file`` (default: the package's config/twin_params.yaml), ``bag``
(recorder output; empty: bags/twin-<date>-<time>), ``mode`` (optimizer: sweep, lte,
optimize, idle), ``autostart`` (true: the optimizer starts ``mode`` at once),
``config_file`` (gear_twin config YAML for every node; empty: the embedded default).

DDS discovery is kept on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to
LOCALHOST unless already set), as everywhere in gear_twin (DESIGN.md §8).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'gear_twin'
#: (executable, node name) of the graph; bag_player is not part of a live run
NODES = (('recorder', 'recorder'), ('lte_estimator', 'lte_estimator'),
         ('optimizer', 'optimizer'), ('motor_torque', 'motor_torque'),
         ('gear_dynamics', 'gear_dynamics'))


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory(PACKAGE)
    default_params = os.path.join(share, 'config', 'twin_params.yaml')
    params_file = LaunchConfiguration('params_file')
    config_file = LaunchConfiguration('config_file')
    actions = [
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS 2 parameter file of the graph'),
        DeclareLaunchArgument('bag', default_value='',
                              description='recorder output directory (empty: timestamped)'),
        DeclareLaunchArgument('mode', default_value='sweep',
                              description='optimizer mode: sweep, lte, optimize or idle'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='start the optimizer mode at once'),
        DeclareLaunchArgument('config_file', default_value='',
                              description='gear_twin config YAML (empty: embedded default)'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE',
                               os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'LOCALHOST'),
    ]
    extra = {
        'recorder': {'output': LaunchConfiguration('bag')},
        'optimizer': {'mode': LaunchConfiguration('mode'),
                      'autostart': LaunchConfiguration('autostart')},
    }
    for executable, name in NODES:
        overrides = {'use_sim_time': True}
        if name != 'recorder':
            overrides['config_file'] = config_file
        overrides.update(extra.get(name, {}))
        actions.append(Node(package=PACKAGE, executable=executable, name=name,
                            output='screen', emulate_tty=True,
                            parameters=[params_file, overrides]))
    return LaunchDescription(actions)
