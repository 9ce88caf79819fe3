"""A separate subscriber process for the stall tests: /ft/wrench (raw) and /ft/wrench_block with
the production QoS, like the recorder. Prints 'ready' once samples arrive, then a count per s."""
import sys
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.experimental import EventsExecutor

from flap_common.ros import qos
from flap_msgs.msg import WrenchBlock


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('stall_test_subscriber')
    got = [0, 0]

    def on_sample(_raw):
        got[0] += 1

    def on_block(_m):
        got[1] += 1
    node.create_subscription(WrenchStamped, '/ft/wrench', on_sample, qos.SENSOR_DATA, raw=True)
    node.create_subscription(WrenchBlock, '/ft/wrench_block', on_block, qos.blocks(10.0))
    ex = EventsExecutor()
    ex.add_node(node)
    ready = False
    last = time.monotonic()
    while True:
        ex.spin_once(timeout_sec=0.05)
        if not ready and got[0] > 0:
            print('ready', flush=True)
            ready = True
        if time.monotonic() - last > 1.0:
            last = time.monotonic()
            print(f'samples {got[0]} blocks {got[1]}', flush=True)


if __name__ == '__main__':
    sys.exit(main())
