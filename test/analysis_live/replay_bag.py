"""Replay a contract bag over DDS as raw CDR, in log-time order (run as its own process).

Usage: replay_bag.py BAG [--rate MSGS_PER_S] [--wait-sub S]. Publishes every contract topic
with its graph QoS (the rig latched), /ft/wrench as the DAQ's lossless /ft/wrench_block (what
the live analysis reads: runs of samples whose stamps are exactly t0 + round(j * 1e9 / rate),
so the node sees the bag's very stamps), waits until every topic has a subscriber, then prints
'replay done <n>' when all messages are out.
"""
import argparse
import sys
import time

import rclpy
from flap_msgs.msg import RigDescription, TrialEvent, TunnelState, Wingbeat
from flap_msgs.msg import WrenchBlock
import numpy as np
from rosbags.rosbag2 import Reader

from flap_common import topics as T
from flap_common.ros import qos
from flap_common.wrench_cdr import decode_one

# Writer histories deep enough for the whole replay: a KEEP_LAST writer drops unacknowledged
# samples beyond its depth when the reader is slow (STATE's depth 10 lost tunnel states under load).
TYPES = {T.FT_BLOCK: (WrenchBlock, qos.blocks(10.0, 600.0)), T.MOTOR_WINGBEAT: (Wingbeat, qos.EVENTS),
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
    run: list = []            # (stamp, values) of the block being assembled
    first_index = [0]
    period = [None]

    def flush(last: bool = False) -> None:
        if not run or (period[0] is None and not last):    # the rate needs two samples
            return
        if period[0] is None:
            period[0] = 1e9
        stamps = np.array([t for t, _ in run], dtype=np.int64)
        w = np.array([v for _, v in run])
        msg = WrenchBlock(sample_rate_hz=1e9 / period[0], first_index=first_index[0])
        msg.header.frame_id = T.FT_FRAME
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamps[0]), 1_000_000_000)
        msg.fx, msg.fy, msg.fz, msg.tx, msg.ty, msg.tz = (w[:, i].tolist() for i in range(6))
        pubs[T.FT_BLOCK].publish(msg)
        first_index[0] += len(run)
        run.clear()

    def add_sample(raw) -> None:
        t, v = decode_one(bytes(raw))
        if run and period[0] is None:
            period[0] = float(t - run[0][0])
        if run and (len(run) >= 1000 or t != run[0][0] + round(len(run) * period[0])):
            flush()
        run.append((t, v))
    with Reader(a.bag) as reader:
        conns = [c for c in reader.connections if c.topic in pubs or c.topic == T.FT_WRENCH]
        for conn, _log_ns, raw in reader.messages(connections=conns):
            if conn.topic == T.FT_WRENCH:
                add_sample(raw)
            else:
                flush()               # keep the samples ahead of what follows them in the bag
                pubs[conn.topic].publish(bytes(raw))
            n += 1
            if n % 200 == 0:
                lag = t0 + n / a.rate - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
    flush(last=True)
    print(f'replay done {n}', flush=True)
    time.sleep(30.0)    # keep the writers (and their reliable history) alive until the test ends
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
