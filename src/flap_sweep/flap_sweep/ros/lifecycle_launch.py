"""The launch files' side of the managed hardware nodes (a full ROS 2 install: launch_ros).

daq_node, motor_node and tunnel_node are lifecycle nodes. With the launch argument
``autostart:=true`` (the default) each configures and activates itself at start, as under
``ros2 run``. With ``autostart:=false`` the launch file brings them up in order with lifecycle
events: configure the DAQ, activate it once inactive, then the wingbeat motor, then the tunnel
fan, each configured only once the one before it is active (the measurement runs before
anything can move; a device that fails to configure stops the chain there, in unconfigured,
its reason on /diagnostics). Each step fires once: a later ``ros2 lifecycle set`` by the
operator is never undone by the launch file.
"""
from __future__ import annotations

from typing import Sequence

from launch.actions import EmitEvent, RegisterEventHandler
from launch.events import matches_action
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

# bring-up order; the safe stop order (docs/crash-safety.md) is the reverse for the actuators
MANAGED = ('daq_node', 'motor_node', 'tunnel_node')


def is_managed(executable: str) -> bool:
    return executable in MANAGED


def _change(node: LifecycleNode, transition_id: int, condition) -> EmitEvent:
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                       transition_id=transition_id), condition=condition)


def ordered_bringup(nodes: Sequence[LifecycleNode], condition=None) -> list:
    """Actions that configure and activate ``nodes`` (given in MANAGED order) one after the
    other; ``condition`` (e.g. UnlessCondition(autostart)) gates them all."""
    if not nodes:
        return []
    actions: list = [_change(nodes[0], Transition.TRANSITION_CONFIGURE, condition)]
    for i, node in enumerate(nodes):
        actions.append(RegisterEventHandler(OnStateTransition(
            target_lifecycle_node=node, start_state='configuring', goal_state='inactive',
            entities=[_change(node, Transition.TRANSITION_ACTIVATE, None)], handle_once=True),
            condition=condition))
        if i + 1 < len(nodes):
            actions.append(RegisterEventHandler(OnStateTransition(
                target_lifecycle_node=node, start_state='activating', goal_state='active',
                entities=[_change(nodes[i + 1], Transition.TRANSITION_CONFIGURE, None)],
                handle_once=True), condition=condition))
    return actions
