"""Stand-in F/T source for the recorder tests (run as its own process).

Publishes the samples of a --rate Hz stream as /ft/wrench_block (the recorder's lossless source:
blocks of rate / --block-rate samples, fx = sample index, stamp of sample k = t0 + k/rate, so
losses show up as missing indices in the bag's /ft/wrench), /rig/description latched, and a trial START/END
pair on /sweep/events every --trial-s seconds. With --mute A:B it sends no block from A to B
seconds into the stream while a /ft/status (2 Hz, samples_total = samples due so far) counts on:
what the recorder sees when its block reader stops receiving. Prints 'published <k> <t_ns>' lines
(k = last index published, t_ns = wall time) every 0.1 s and 'source ready'.
"""
import argparse
import sys
import time

import rclpy
from flap_msgs.msg import DaqStatus, RigDescription, TrialEvent
from flap_msgs.msg import WrenchBlock

from flap_common.ros import qos
from flap_common import topics as T


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--rate', type=float, default=9000.0)
    ap.add_argument('--duration', type=float, default=5.0)
    ap.add_argument('--trial-s', type=float, default=1.0)
    ap.add_argument('--wait-sub', type=float, default=15.0)
    ap.add_argument('--block-rate', type=float, default=10.0)
    ap.add_argument('--mute', default='', help='A:B seconds without blocks (statuses go on)')
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node('wrench_source')
    pub = node.create_publisher(WrenchBlock, T.FT_BLOCK, qos.blocks(a.block_rate))
    rig_pub = node.create_publisher(RigDescription, T.RIG_DESCRIPTION, qos.LATCHED)
    ev_pub = node.create_publisher(TrialEvent, T.SWEEP_EVENTS, qos.EVENTS)
    status_pub = node.create_publisher(DaqStatus, T.FT_STATUS, qos.STATE) if a.mute else None
    mute = tuple(float(x) for x in a.mute.split(':')) if a.mute else (-1.0, -1.0)
    last_status = -1.0
    rig_pub.publish(RigDescription(chord_m=0.1, span_m=0.25, tip_radius_m=0.313,
                                   amplitude_rad=0.5236, wing_area_m2=0.05, le_offset_m=0.063,
                                   sensor_serial='TEST'))
    deadline = time.monotonic() + a.wait_sub
    while pub.get_subscription_count() == 0 or ev_pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            print('no subscriber', flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(0.5)   # let discovery settle on all topics
    print('source ready', flush=True)
    per_block = max(1, int(round(a.rate / a.block_rate)))
    t0_ns = time.time_ns()
    start = time.monotonic()
    k = 0
    n_total = int(a.rate * a.duration)
    trial = 0
    in_trial = False
    last_print = 0.0

    def publish(k0: int, n: int) -> None:
        t = t0_ns + int(round(k0 * 1e9 / a.rate))
        blk = WrenchBlock(sample_rate_hz=a.rate, first_index=k0)
        blk.header.frame_id = T.FT_FRAME
        blk.header.stamp.sec, blk.header.stamp.nanosec = divmod(t, 1_000_000_000)
        blk.fx = [float(i) for i in range(k0, k0 + n)]
        blk.fy = blk.fz = blk.tx = blk.ty = blk.tz = [0.0] * n
        pub.publish(blk)
    while k < n_total:
        now = time.monotonic() - start
        due = min(n_total, int(now * a.rate) + 1)
        muted = mute[0] <= now < mute[1]
        while due - k >= per_block or (due == n_total and k < due):
            n = min(per_block, due - k)
            if not muted:
                publish(k, n)
            k += n
        if status_pub is not None and now - last_status >= 0.5:
            st = DaqStatus(backend='sim', sample_rate_hz=a.rate, samples_total=k, ok=True)
            st.header.stamp = node.get_clock().now().to_msg()
            status_pub.publish(st)
            last_status = now
        phase = int(now / a.trial_s)
        want_in = phase % 2 == 0
        if want_in != in_trial:
            ev = TrialEvent(event=TrialEvent.START if want_in else TrialEvent.END, sweep_id='test')
            ev.spec.trial_id = f't{trial}'
            ev.header.stamp = node.get_clock().now().to_msg()
            ev_pub.publish(ev)
            if not want_in:
                trial += 1
            in_trial = want_in
        if now - last_print >= 0.1:
            print(f'published {k - 1} {time.time_ns()} trials_ended {trial}', flush=True)
            last_print = now
        time.sleep(0.002)
    print(f'published {k - 1} {time.time_ns()} trials_ended {trial}', flush=True)
    print('source done', flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
