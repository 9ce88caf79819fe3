"""A lab member's viewer of the live graph, in its own process, for the viewer fault tests.

What `ros2 topic echo /ft/wrench`, rqt_plot or a student's script does: a plain Python node on a
SingleThreadedExecutor (the executor that cannot keep up with 9 kHz here) subscribed to
/ft/wrench with the reliability given (``--reliability reliable``: rclpy's default,
``create_subscription(..., 10)``; ``best_effort``: the sensor-data profile), optionally
sleeping ``--sleep-ms`` in every callback (a reader that never keeps up), and, like a monitor,
to the lossless /ft/wrench_block and the rig's states, reliable (``--block-sleep-ms`` per
block: a reliable block reader that never keeps up either).

Prints 'ready' once it is attached: a /ft/wrench sample arrived, or (reliable) the DAQ's
best-effort writer was reported incompatible -- rclpy's warning, so the viewer is told why
it gets nothing -- and blocks and motor states arrived. Then a line of counts per second.
"""
import argparse
import sys
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flap_common.ros import qos
from flap_msgs.msg import DaqStatus, TunnelState, WingState, WrenchBlock


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--reliability', choices=('reliable', 'best_effort'), default='reliable')
    ap.add_argument('--depth', type=int, default=10)
    ap.add_argument('--sleep-ms', type=float, default=0.0)
    ap.add_argument('--block-sleep-ms', type=float, default=0.0)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('lab_viewer')
    got = {'wrench': 0, 'block': 0, 'state': 0, 'status': 0, 'incompatible': 0}
    sleep_s, block_sleep_s = a.sleep_ms / 1000.0, a.block_sleep_ms / 1000.0

    def on_wrench(_msg) -> None:
        got['wrench'] += 1
        if sleep_s:
            time.sleep(sleep_s)

    def on_block(_msg) -> None:
        got['block'] += 1
        if block_sleep_s:
            time.sleep(block_sleep_s)

    def on_incompatible(event) -> None:
        got['incompatible'] += 1
        print(f'incompatible QoS on /ft/wrench: {event.last_policy_kind}', flush=True)

    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=a.depth,
                         reliability=(ReliabilityPolicy.RELIABLE if a.reliability == 'reliable'
                                      else ReliabilityPolicy.BEST_EFFORT),
                         durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(WrenchStamped, '/ft/wrench', on_wrench, profile,
                             event_callbacks=SubscriptionEventCallbacks(incompatible_qos=on_incompatible))
    node.create_subscription(WrenchBlock, '/ft/wrench_block', on_block, qos.blocks(20.0))
    node.create_subscription(WingState, '/motor/state', lambda _m: got.__setitem__('state', got['state'] + 1),
                             qos.STATE)
    node.create_subscription(TunnelState, '/tunnel/state', lambda _m: None, qos.STATE)
    node.create_subscription(DaqStatus, '/ft/status', lambda _m: got.__setitem__('status', got['status'] + 1),
                             qos.STATE)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ready = False
    last = time.monotonic()
    while True:
        ex.spin_once(timeout_sec=0.05)
        if not ready and (got['wrench'] or got['incompatible']) and got['block'] and got['state']:
            print('ready', flush=True)
            ready = True
        if time.monotonic() - last >= 1.0:
            last = time.monotonic()
            print(' '.join(f'{k} {v}' for k, v in got.items()), flush=True)


if __name__ == '__main__':
    sys.exit(main())
