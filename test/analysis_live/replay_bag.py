"""Replay a contract bag over DDS as raw CDR, in log-time order (run as its own process).

Usage: replay_bag.py BAG [--rate MSGS_PER_S] [--wait-sub S]. Publishes every contract topic
with its graph QoS (the rig latched), waits until every topic has a subscriber, then prints
'replay done <n>' when all messages are out.
"""
import argparse
import sys
import time

import rclpy
from flap_msgs.msg import RigDescription, TrialEvent, TunnelState, Wingbeat
from geometry_msgs.msg import WrenchStamped
from rosbags.rosbag2 import Reader

from flap_common import topics as T
from flap_common.ros import qos

# Writer histories deep enough for the whole replay: a KEEP_LAST writer drops unacknowledged
# samples beyond its depth when the reader is slow (STATE's depth 10 lost tunnel states under load).
TYPES = {T.FT_WRENCH: (WrenchStamped, qos.SENSOR), T.MOTOR_WINGBEAT: (Wingbeat, qos.EVENTS),
         T.TUNNEL_STATE: (TunnelState, qos.EVENTS), T.SWEEP_EVENTS: (TrialEvent, qos.EVENTS),
         T.RIG_DESCRIPTION: (RigDescription, qos.LATCHED)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('bag')
    ap.add_argument('--rate', type=float, default=8000.0, help='messages per second')
    ap.add_argument('--wait-sub', type=float, default=30.0)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('bag_replay')
    pubs = {topic: node.create_publisher(cls, topic, q) for topic, (cls, q) in TYPES.items()}
    deadline = time.monotonic() + a.wait_sub
    while any(p.get_subscription_count() == 0 for t, p in pubs.items()):
        if time.monotonic() > deadline:
            print('no subscriber on ' + ', '.join(t for t, p in pubs.items() if p.get_subscription_count() == 0),
                  flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(1.0)   # discovery settles on every topic (reliable matching both ways)
    print('replay start', flush=True)
    n = 0
    t0 = time.monotonic()
    with Reader(a.bag) as reader:
        conns = [c for c in reader.connections if c.topic in pubs]
        for conn, _log_ns, raw in reader.messages(connections=conns):
            pubs[conn.topic].publish(bytes(raw))
            n += 1
            if n % 200 == 0:
                lag = t0 + n / a.rate - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
    print(f'replay done {n}', flush=True)
    time.sleep(30.0)    # keep the writers (and their reliable history) alive until the test ends
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
