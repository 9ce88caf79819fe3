"""The launch files' side of the managed hardware nodes (a full ROS 2 install: launch_ros).

daq_node, motor_node and tunnel_node are lifecycle nodes. With the launch argument
``autostart:=true`` (the default) each configures and activates itself at start, as under
``ros2 run``. With ``autostart:=false`` the launch file brings them up in order with lifecycle
events: configure the DAQ, activate it once inactive, then the wingbeat motor, then the tunnel
fan, each configured only once the one before it is active (the measurement runs before
anything can move; a device that fails to configure stops the chain there, in unconfigured,
its reason on /diagnostics). Each step fires once: a later ``ros2 lifecycle set`` by the
operator is never undone by the launch file.

On shutdown (``shutdown_order``) the launch file asks the actuators to deactivate first, the
wingbeat motor then the tunnel fan, so they start their ramp to rest before anything else
stops. Launch does not wait for the transitions: it signals every process at the same time
(and a Ctrl+C in its terminal has already reached them all). What keeps the stop safe is each
node's own shutdown path; what keeps the ramp-down and the sweep's ABORT in the bag is the
recorder, which records on until the rig is at rest (``shutdown_drain_s``,
flap_sweep.recorder_drain). The recorder's ``sigterm_timeout`` (``RECORDER_SIGTERM_S``) is
longer than that wait, or launch's SIGTERM would cut it short.
"""
from __future__ import annotations

from typing import Mapping, Sequence

from launch.actions import EmitEvent, LogInfo, RegisterEventHandler
from launch.event_handlers import OnShutdown
from launch.events import matches_action
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition

# bring-up order; the safe stop order (docs/crash-safety.md) is the reverse for the actuators
MANAGED = ('daq_node', 'motor_node', 'tunnel_node')
# deactivated on shutdown, in this order; the DAQ stays active to measure their ramp-down
STOP_FIRST = ('motor_node', 'tunnel_node')
# launch's SIGINT -> SIGTERM delay for the recorder: beyond its shutdown_drain_s (30 s default)
RECORDER_SIGTERM_S = 40.0


def sigterm_timeout(executable: str, default_s: float) -> str:
    """The ``sigterm_timeout`` launch gives ``executable``: the recorder's outlasts its drain."""
    return str(max(default_s, RECORDER_SIGTERM_S) if executable == 'recorder_node' else default_s)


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


def shutdown_order(nodes: Mapping[str, LifecycleNode], condition=None) -> list:
    """An OnShutdown handler that asks the actuators among ``nodes`` (executable -> node) to
    deactivate, STOP_FIRST order: their ramp to rest starts before the processes are signalled.
    Launch emits the transitions and goes on without waiting; a node that is not active refuses
    the transition (logged by launch_ros), which is harmless: its own shutdown stops it safely."""
    targets = [nodes[name] for name in STOP_FIRST if name in nodes]
    if not targets:
        return []
    return [RegisterEventHandler(OnShutdown(on_shutdown=[
        LogInfo(msg='shutdown: deactivating ' + ', '.join(n for n in STOP_FIRST if n in nodes)
                    + ' first (the recorder records on until the rig is at rest)'),
        *[_change(node, Transition.TRANSITION_DEACTIVATE, None) for node in targets]]),
        condition=condition)]
