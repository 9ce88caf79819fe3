"""The simulated rig (the `make demo` graph) on a full ROS 2 install.

    ros2 launch flap_sweep sim_rig.launch.py out:=results/sim [namespace:=rig1]
    flap-sweep src/flap_sweep/plans/demo.yaml          # from another shell

The nodes and their parameters come from ``flap_sweep.sim_graph`` (the same table flap-demo
supervises). Stop with Ctrl+C: each node brings its device to its safe state on SIGINT.
Discovery stays on this host (``discovery_range:=LOCALHOST``, as flap-demo does).

daq_node, motor_node and tunnel_node are lifecycle nodes: ``autostart:=false`` leaves the
bring-up to the launch file's lifecycle events, in order (DAQ, motor, tunnel;
flap_sweep.ros.lifecycle_launch), or to ``ros2 lifecycle set`` (docs/crash-safety.md). On
shutdown the motor and the tunnel are deactivated first, and the recorder records on until
they are at rest (``shutdown_drain_s``).
"""
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node

from flap_sweep.ros.lifecycle_launch import MANAGED, ordered_bringup, shutdown_order, sigterm_timeout
from flap_sweep.sim_graph import sim_rig


def _nodes(context):
    out = Path(LaunchConfiguration('out').perform(context)).expanduser()
    namespace = LaunchConfiguration('namespace').perform(context)
    autostart = LaunchConfiguration('autostart').perform(context).lower() in ('true', '1', 'yes')
    actions, managed = [], {}
    for n in sim_rig(out, namespace):
        common = dict(package=n.package, executable=n.executable, name=n.executable,
                      namespace=n.namespace, output='screen', sigterm_timeout=sigterm_timeout(n.executable, n.stop_timeout_s))
        if n.executable in MANAGED:
            managed[n.executable] = LifecycleNode(**common, parameters=[{**n.params, 'autostart': autostart}])
            actions.append(managed[n.executable])
        else:
            actions.append(Node(**common, parameters=[n.params]))
    if not autostart:
        actions += ordered_bringup([managed[name] for name in MANAGED if name in managed])
    return actions + shutdown_order(managed)


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument('discovery_range', default_value='LOCALHOST',
                              description='ROS_AUTOMATIC_DISCOVERY_RANGE of every node'),
        SetEnvironmentVariable('ROS_AUTOMATIC_DISCOVERY_RANGE', LaunchConfiguration('discovery_range')),
        DeclareLaunchArgument('out', default_value='results/sim',
                              description='results folder: the bag and the sweep journal go here'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='ROS namespace of the whole graph (two rigs in one domain)'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='the hardware nodes configure and activate themselves '
                                          '(false: this launch file brings them up in order '
                                          'with lifecycle events)'),
        OpaqueFunction(function=_nodes),
    ])
