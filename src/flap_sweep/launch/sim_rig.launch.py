"""The simulated rig (the `make demo` graph) on a full ROS 2 install.

    ros2 launch flap_sweep sim_rig.launch.py out:=results/sim [namespace:=rig1]
    flap-sweep src/flap_sweep/plans/demo.yaml          # from another shell

The nodes and their parameters come from ``flap_sweep.sim_graph`` (the same table flap-demo
supervises). Stop with Ctrl+C: each node brings its device to its safe state on SIGINT.
Discovery stays on this host (``discovery_range:=LOCALHOST``, as flap-demo does).
"""
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from flap_sweep.sim_graph import sim_rig


def _nodes(context):
    out = Path(LaunchConfiguration('out').perform(context)).expanduser()
    namespace = LaunchConfiguration('namespace').perform(context)
    return [Node(package=n.package, executable=n.executable, name=n.executable,
                 namespace=n.namespace, parameters=[n.params], output='screen',
                 sigterm_timeout=str(n.stop_timeout_s))
            for n in sim_rig(out, namespace)]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('discovery_range', default_value='LOCALHOST',
                              description='ROS_AUTOMATIC_DISCOVERY_RANGE of every node'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', LaunchConfiguration('discovery_range')),
        DeclareLaunchArgument('out', default_value='results/sim',
                              description='results folder: the bag and the sweep journal go here'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='ROS namespace of the whole graph (two rigs in one domain)'),
        OpaqueFunction(function=_nodes),
    ])
