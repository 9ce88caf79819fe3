#!/usr/bin/env python3
"""Benchmark the live analysis node at the DAQ rate: CPU, lag, and equality with the offline path.

Three processes, as on the rig: a publisher (stands in for daq/motor/tunnel/sweep: /ft/wrench_block (10 blocks/s) of samples at
--rate Hz in real time, one /motor/wingbeat per beat, /tunnel/state at 10 Hz, START/END events,
the latched rig) that also writes everything it publishes to a contract bag; the real
analysis_node; and this process, which listens to /analysis/trial_result. Prints the node's CPU
use, the lag from END to the TrialResult, and whether the results equal flap-analyze's reduction
of the bag (a single lost sample would change them).

    python bench/bench_live_analysis.py [--rate 9000] [--trials 4] [--wingbeats 20] [--freq 5]
"""
from __future__ import annotations

import argparse
import math
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))  # test/support

ROOT = Path(__file__).resolve().parents[1]
NODE = ROOT / 'install' / 'flap_analysis' / 'lib' / 'flap_analysis' / 'analysis_node'
NS = 1_000_000_000


def publisher(args) -> int:
    """The stand-in graph: publish in real time and write the same messages to a bag."""
    import numpy as np
    import rclpy
    from flap_msgs.msg import RigDescription, TrialEvent, TunnelState, Wingbeat, WrenchBlock

    from support.bagwriter import ContractBagWriter
    from flap_common.wrench_cdr import encode_wrench_stamped
    from support.synthetic import wrench_from_coefficients
    from flap_analysis.trialspec import TrialSpec
    from flap_common import topics as T
    from flap_common.rig import Rig
    from flap_common.ros import qos

    rclpy.init()
    node = rclpy.create_node('bench_source')
    block_len = max(1, int(round(args.rate / 10)))     # the DAQ's 10 blocks/s
    pw = node.create_publisher(WrenchBlock, T.FT_BLOCK, qos.blocks(10.0))
    pb = node.create_publisher(Wingbeat, T.MOTOR_WINGBEAT, qos.EVENTS)
    pt = node.create_publisher(TunnelState, T.TUNNEL_STATE, qos.STATE)
    pe = node.create_publisher(TrialEvent, T.SWEEP_EVENTS, qos.EVENTS)
    pr = node.create_publisher(RigDescription, T.RIG_DESCRIPTION, qos.LATCHED)
    rig = Rig()
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in (pw, pb, pt, pe)):
        if time.monotonic() > deadline:
            print('no subscriber', flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(1.0)
    rng = np.random.default_rng(0)
    f, u, rho = args.freq, 4.0, 1.2
    period_ns = int(NS / f)
    dt_ns = int(round(NS / args.rate))
    t0 = time.time_ns()
    wall0 = time.monotonic()
    beat_index = 0
    with ContractBagWriter(Path(args.publish)) as bag:
        rig_msg = RigDescription(**{k: v for k, v in rig.to_dict().items()})
        pr.publish(rig_msg)
        bag.rig(t0, rig)
        events = []                       # (stamp, kind, spec)
        t = t0 + NS // 2
        for k in range(args.trials):
            spec = TrialSpec(trial_id=f'bench-{k}', body_config='half', wings_attached=True, wind_speed_mps=u,
                             frequency_hz=f, pitch_rad=math.radians(-8 + 4 * k), n_wingbeats=args.wingbeats)
            start = t
            end = start + (args.wingbeats + 1) * period_ns + period_ns // 3
            events += [(start, 0, spec), (end, 1, spec)]
            t = end + NS // 2
        t_stop = t
        beats = list(range(t0 + period_ns // 4, t_stop, period_ns))
        tunnel = list(range(t0, t_stop, NS // 10))
        n = (t_stop - t0) // dt_ns
        stamps = t0 + np.arange(n, dtype=np.int64) * dt_ns
        mean = {e[2].trial_id: wrench_from_coefficients(0.5, 0.1, -0.2 + 0.01 * i, e[2].pitch_rad, u, rho, rig)
                for i, e in enumerate(events[::2])}
        w = np.tile(wrench_from_coefficients(0.3, 0.1, -0.1, 0.0, u, rho, rig), (n, 1))
        for start, end, spec in [(events[i][0], events[i + 1][0], events[i][2]) for i in range(0, len(events), 2)]:
            sel = (stamps >= start - NS // 4) & (stamps <= end + NS // 4)
            w[sel] = mean[spec.trial_id]
        ph = 2 * math.pi * f * (stamps - beats[0]) / NS
        w += 0.5 * np.sin(ph)[:, None] * np.array([1.0, 0.3, 2.0, 0.2, 0.1, 0.05])
        w += 0.05 * rng.standard_normal(w.shape)
        records = encode_wrench_stamped(stamps, w)
        others = sorted([(b, 'beat') for b in beats] + [(x, 'tunnel') for x in tunnel]
                        + [(e[0], 'event', e) for e in events], key=lambda x: x[0])
        j = 0
        sent = 0
        for i in range(n):
            ts = int(stamps[i])
            while j < len(others) and others[j][0] <= ts:
                item = others[j]
                j += 1
                stamp = item[0]
                sec, nsec = divmod(stamp, NS)
                if item[1] == 'beat':
                    m = Wingbeat(index=beat_index, period_s=1.0 / f)
                    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                    pb.publish(m)
                    bag.wingbeat(stamp, beat_index, 1.0 / f)
                    beat_index += 1
                elif item[1] == 'tunnel':
                    m = TunnelState(wind_speed_mps=u, air_density_kgpm3=rho)
                    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                    pt.publish(m)
                    bag.tunnel(stamp, u, rho)
                else:
                    _, kind, spec = item[2]
                    m = TrialEvent(event=kind, sweep_id='bench')
                    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                    for name in ('trial_id', 'body_config', 'wings_attached', 'wind_speed_mps', 'frequency_hz',
                                 'pitch_rad', 'n_wingbeats', 'duration_s'):
                        setattr(m.spec, name, getattr(spec, name))
                    pe.publish(m)
                    bag.event(stamp, kind, 'bench', spec)
                    if kind == 1:
                        print(f'END {spec.trial_id} {time.time_ns()}', flush=True)
            bag.write_raw(T.FT_WRENCH, ts, records[i])
            if (i + 1) % block_len == 0 or i + 1 == n:   # the live analysis reads the blocks
                k0 = i + 1 - ((i % block_len) + 1)
                blk = WrenchBlock(sample_rate_hz=float(args.rate), first_index=k0)
                blk.header.stamp.sec, blk.header.stamp.nanosec = divmod(int(stamps[k0]), NS)
                blk.header.frame_id = 'ft_sensor'
                for axis, name in enumerate(('fx', 'fy', 'fz', 'tx', 'ty', 'tz')):
                    setattr(blk, name, w[k0:i + 1, axis].tolist())
                pw.publish(blk)
            sent += 1
            if i % 64 == 0:
                lag = wall0 + (ts - t0) / NS - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
        elapsed = time.monotonic() - wall0
    print(f'done {sent} {sent / elapsed:.0f}', flush=True)
    try:
        time.sleep(3.0)
    except KeyboardInterrupt:
        pass
    return 0


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as fh:
        parts = fh.read().rsplit(')', 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rate', type=float, default=9000.0)
    ap.add_argument('--trials', type=int, default=4)
    ap.add_argument('--wingbeats', type=int, default=20)
    ap.add_argument('--freq', type=float, default=5.0)
    ap.add_argument('--publish', default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.publish:
        return publisher(args)
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(101, 200)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.experimental import EventsExecutor
    from flap_msgs.msg import TrialResult

    from flap_analysis.bagreader import ContractReader
    from flap_analysis.reduction import reduce_trial
    from flap_common import topics as T
    from flap_common.ros import qos

    tmp = Path(tempfile.mkdtemp(prefix='bench-live-'))
    bag = tmp / 'bag'
    rclpy.init()
    me = rclpy.create_node('bench_listener')
    got = []
    me.create_subscription(TrialResult, T.ANALYSIS_TRIAL_RESULT, lambda m: got.append((time.time_ns(), m)), qos.EVENTS)
    ex = EventsExecutor()
    ex.add_node(me)
    node_log = open(tmp / 'analysis_node.log', 'wb')
    node = subprocess.Popen([str(NODE)], stdout=node_log, stderr=subprocess.STDOUT, start_new_session=True)
    pub = subprocess.Popen([sys.executable, __file__, '--publish', str(bag), '--rate', str(args.rate),
                            '--trials', str(args.trials), '--wingbeats', str(args.wingbeats), '--freq', str(args.freq)],
                           stdout=subprocess.PIPE, text=True, start_new_session=True)
    ends: dict[str, int] = {}
    cpu0 = wall0 = None
    done_line = ''
    os.set_blocking(pub.stdout.fileno(), False)
    buf = ''
    deadline = time.monotonic() + 120 + args.trials * (args.wingbeats + 2) / args.freq
    try:
        while time.monotonic() < deadline and (pub.poll() is None or buf):
            ex.spin_once(timeout_sec=0.02)
            try:
                chunk = pub.stdout.read() or ''
            except (BlockingIOError, TypeError):
                chunk = ''
            buf += chunk
            while '\n' in buf:
                line, buf = buf.split('\n', 1)
                if line.startswith('END '):
                    _, tid, t = line.split()
                    ends[tid] = int(t)
                    if cpu0 is None:
                        pass
                elif line.startswith('done'):
                    done_line = line
                elif line == 'no subscriber':
                    print('publisher found no subscriber (node did not start?)')
                    return 1
            if cpu0 is None and node.poll() is None:
                cpu0, wall0 = cpu_seconds(node.pid), time.monotonic()
            if done_line and len(got) >= args.trials:
                break
        cpu1, wall1 = cpu_seconds(node.pid), time.monotonic()
        t_end = time.monotonic() + 3
        while len(got) < args.trials and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in (pub, node):
            if p.poll() is None:
                p.send_signal(2)
        for p in (pub, node):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        node_log.close()
    if not done_line:
        print('publisher did not finish; node log:', (tmp / 'analysis_node.log').read_text()[-2000:])
        return 1
    _, sent, rate = done_line.split()
    print(f'publisher: {sent} WrenchStamped at {float(rate):.0f} Hz (target {args.rate:.0f}), '
          f'{args.trials} trials x {args.wingbeats} wingbeats at {args.freq:g} Hz')
    cpu = (cpu1 - cpu0) / max(wall1 - wall0, 1e-9)
    print(f'machine load average (1 min, {os.cpu_count()} cores): {os.getloadavg()[0]:.1f}')
    print(f'analysis_node CPU: {100 * cpu:.0f}% of one core over {wall1 - wall0:.1f} s (includes start-up)')
    lags = [(t - ends[m.spec.trial_id]) / 1e6 for t, m in got if m.spec.trial_id in ends]
    if lags:
        lags.sort()
        print(f'lag END -> TrialResult: median {lags[len(lags) // 2]:.0f} ms, max {lags[-1]:.0f} ms '
              f'({len(lags)} trials)')
    rows = {r.trial_id: r for r in (reduce_trial(w) for _s, w in ContractReader([bag]).windows())}
    equal = 0
    for _t, m in got:
        r = rows.get(m.spec.trial_id)
        if r is not None and all(getattr(m, k) == getattr(r, k) for k in ('cl', 'cd', 'cm_le', 'cm_le_std')) \
                and m.n_wingbeats_used == r.n_wingbeats_used and m.valid == r.valid:
            equal += 1
    print(f'TrialResults equal to the offline reduction of the recorded bag: {equal}/{len(rows)} '
          f'(valid live: {sum(m.valid for _t, m in got)}/{len(got)})')
    return 0 if equal == len(rows) == args.trials else 1


if __name__ == '__main__':
    raise SystemExit(main())
