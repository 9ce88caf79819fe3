"""The lab's rig (Gissler & Breuer's tunnel) on a full ROS 2 install.

    ros2 launch flap_sweep lab_rig.launch.py out:=/data/tunnel/night1 [params_file:=my_rig.yaml]
    flap-sweep src/flap_sweep/plans/paper.yaml           # from another shell

Every node takes its parameters from ``params_file`` (default: the installed
``config/lab_rig.yaml`` with the lab's device addresses, calibration and limits). The bag and
the sweep journal go to ``out``. Check the "confirm on the rig" lists in docs/rig.md first.

Discovery is limited to this host by default (``discovery_range:=LOCALHOST``): no other
machine on the subnet can see, command or feed the rig. Run ``flap-sweep`` on the same host
with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` too. A second machine (a viewer, a DAQ PC)
joins by name: ``discovery_range:=LOCALHOST static_peers:=192.168.50.2`` on a dedicated
interface; docs/network-security.md has the set-up, and the SROS2 policy for a full install.

daq_node, motor_node and tunnel_node are lifecycle nodes: ``autostart:=false`` leaves the
bring-up to this launch file's lifecycle events, in order (DAQ, motor, tunnel; a device that
fails to configure stays unconfigured with its reason on /diagnostics), or to the operator's
``ros2 lifecycle set`` (docs/crash-safety.md). On shutdown the launch file deactivates the
wingbeat motor and the tunnel fan first (not waited for: launch signals every node at once);
the recorder records on until they are at rest, ``shutdown_drain_s`` at most.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import LifecycleNode, Node

from flap_sweep.ros.lifecycle_launch import MANAGED, ordered_bringup, shutdown_order, sigterm_timeout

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
# launch argument -> (environment variable of every node, default): one host unless told
DISCOVERY = {'discovery_range': ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
             'static_peers': ('ROS_STATIC_PEERS', '')}


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('flap_sweep')
    out = LaunchConfiguration('out')
    params_file = LaunchConfiguration('params_file')
    nodes, managed = [], {False: {}, True: {}}    # enclaves -> executable -> LifecycleNode
    for package, executable, extra in LAB_NODES:
        params = {k: (out if v == 'OUT' else PathJoinSubstitution([out, 'bag']) if v == 'BAG' else v)
                  for k, v in extra.items()}
        kind = Node
        if executable in MANAGED:
            kind, params = LifecycleNode, {**params, 'autostart': LaunchConfiguration('autostart')}
        common = dict(package=package, executable=executable, name=executable,
                      namespace=LaunchConfiguration('namespace'), parameters=[params_file, params],
                      output='screen', sigterm_timeout=sigterm_timeout(executable, 30.0))
        # enclaves:=true: each node in its SROS2 enclave (config/sros2/flap_policy.xml)
        plain = kind(**common, condition=UnlessCondition(LaunchConfiguration('enclaves')))
        enclaved = kind(**common, ros_arguments=['--enclave', f'/flap/{executable}'],
                        condition=IfCondition(LaunchConfiguration('enclaves')))
        nodes += [plain, enclaved]
        if executable in MANAGED:
            managed[False][executable], managed[True][executable] = plain, enclaved
    manual = UnlessCondition(LaunchConfiguration('autostart'))
    for enclaved, variant in managed.items():     # only the variant that runs sees its transitions
        nodes += ordered_bringup([variant[name] for name in MANAGED], manual)
        nodes += shutdown_order(variant, (IfCondition if enclaved else UnlessCondition)(
            LaunchConfiguration('enclaves')))
    discovery = []
    for arg, (variable, default) in DISCOVERY.items():
        discovery += [DeclareLaunchArgument(arg, default_value=default,
                                            description=f'{variable} of every node (docs/network-security.md)'),
                      SetEnvironmentVariable(variable, LaunchConfiguration(arg))]
    return LaunchDescription([
        *discovery,
        DeclareLaunchArgument('out', description='results folder of the night (bag, journal)'),
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, PARAMS_FILE),
                              description='ROS 2 parameter file of the rig'),
        DeclareLaunchArgument('namespace', default_value=''),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='the hardware nodes configure and activate themselves '
                                          '(false: this launch file brings them up in order with '
                                          'lifecycle events; or ros2 lifecycle set by hand)'),
        DeclareLaunchArgument('enclaves', default_value='false',
                              description='run each node in its SROS2 enclave /flap/<node> (a full ROS '
                                          'install with ROS_SECURITY_*: docs/network-security.md)'),
        *nodes,
    ])
