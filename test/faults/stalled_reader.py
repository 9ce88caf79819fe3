"""A monitor-like reader of the whole graph, in its own process, for the SIGSTOP fault test.

Subscribes with the production QoS to the topics a monitor, the live analysis or Foxglove
read (every F/T sample, blocks, states, events, status, /diagnostics). Prints 'ready' once
samples and rig states arrive; the test then SIGSTOPs it, so every writer has a stalled
reliable reader (it never reads, never acknowledges).
"""
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.experimental import EventsExecutor

from flap_common.ros import qos
from flap_msgs.msg import DaqStatus, SweepStatus, TrialEvent, TunnelState, WingState, Wingbeat, WrenchBlock


def main() -> int:
    rclpy.init()
    node = rclpy.create_node('stalled_monitor')
    got: dict[str, int] = {}

    def counter(topic):
        def on_message(_msg) -> None:
            got[topic] = got.get(topic, 0) + 1
        return on_message
    for msg_type, topic, profile, raw in (
            (WrenchStamped, '/ft/wrench', qos.SENSOR_DATA, True),
            (WrenchBlock, '/ft/wrench_block', qos.blocks(20.0), False),
            (DaqStatus, '/ft/status', qos.STATE, False),
            (WingState, '/motor/state', qos.STATE, False),
            (Wingbeat, '/motor/wingbeat', qos.EVENTS, False),
            (TunnelState, '/tunnel/state', qos.STATE, False),
            (TrialEvent, '/sweep/events', qos.EVENTS, False),
            (SweepStatus, '/sweep/status', qos.LATCHED, False),
            (DiagnosticArray, '/diagnostics', qos.STATE, False)):
        node.create_subscription(msg_type, topic, counter(topic), profile, raw=raw)
    ex = EventsExecutor()
    ex.add_node(node)
    ready = False
    while True:
        ex.spin_once(timeout_sec=0.05)
        if not ready and all(got.get(t) for t in ('/ft/wrench', '/motor/state', '/tunnel/state')):
            print('ready', flush=True)
            ready = True


if __name__ == '__main__':
    sys.exit(main())
