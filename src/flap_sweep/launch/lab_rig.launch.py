"""The lab's rig (Gissler & Breuer's tunnel) on a full ROS 2 install.

    ros2 launch flap_sweep lab_rig.launch.py out:=/data/tunnel/night1 [params_file:=my_rig.yaml]
    flap-sweep src/flap_sweep/plans/paper.yaml           # from another shell

Every node takes its parameters from ``params_file`` (default: the installed
``config/lab_rig.yaml`` with the lab's device addresses, calibration and limits). The bag and
the sweep journal go to ``out``. Check the "confirm on the rig" lists in docs/rig.md first.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node

# (package, executable, extra parameters beside the params file)
LAB_NODES = [
    ('flap_sweep', 'recorder_node', {'bag_path': 'BAG'}),
    ('flap_daq', 'daq_node', {}),
    ('flap_motor', 'motor_node', {}),
    ('flap_motor', 'tunnel_node', {}),
    ('flap_analysis', 'analysis_node', {}),
    ('flap_sweep', 'sweep_node', {'journal_dir': 'OUT', 'rig_mode': 'operator'}),
]
PARAMS_FILE = os.path.join('config', 'lab_rig.yaml')


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('flap_sweep')
    out = LaunchConfiguration('out')
    params_file = LaunchConfiguration('params_file')
    nodes = []
    for package, executable, extra in LAB_NODES:
        params = {k: (out if v == 'OUT' else PathJoinSubstitution([out, 'bag']) if v == 'BAG' else v)
                  for k, v in extra.items()}
        nodes.append(Node(package=package, executable=executable, name=executable,
                          namespace=LaunchConfiguration('namespace'),
                          parameters=[params_file, params], output='screen',
                          sigterm_timeout='30'))
    return LaunchDescription([
        DeclareLaunchArgument('out', description='results folder of the night (bag, journal)'),
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, PARAMS_FILE),
                              description='ROS 2 parameter file of the rig'),
        DeclareLaunchArgument('namespace', default_value=''),
        *nodes,
    ])
