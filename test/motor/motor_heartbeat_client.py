"""A commanding client for the watchdog test: starts the wings, then holds the lease.

Usage: python motor_heartbeat_client.py FREQUENCY_HZ. Prints READY once the motor accepted
the command, then holds the lease (flap_motor.ros.lease.MotorLease, 10 Hz) until killed.
"""
import sys

import rclpy

from flap_common import topics
from flap_motor.ros.lease import MotorLease
from flap_msgs.srv import SetWingbeat


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('heartbeat_client')
    MotorLease(node, period_s=0.1)
    client = node.create_client(SetWingbeat, topics.MOTOR_SET_WINGBEAT)
    if not client.wait_for_service(timeout_sec=30):
        print('no motor service', flush=True)
        sys.exit(3)
    future = client.call_async(SetWingbeat.Request(frequency_hz=float(sys.argv[1])))
    rclpy.spin_until_future_complete(node, future, timeout_sec=30)
    if not (future.done() and future.result().success):
        print('refused', future.result(), flush=True)
        sys.exit(4)
    print('READY', flush=True)
    rclpy.spin(node)


if __name__ == '__main__':
    main()
