#!/usr/bin/env python3
"""End-to-end F/T throughput: daq_node (sim) -> a separate subscriber process.

For each rate: start daq_node, start a subscriber process (EventsExecutor, raw CDR), count
samples over --duration seconds after the first one arrives, and report lost samples (from the
sample stamps: expected = span * fs + 1), node CPU (from /proc), and latency = receipt wall
time - sample stamp (p50 / p99). Then the same for WrenchBlock at --block-rate-hz samples/s.

    python bench/bench_daq_throughput.py --duration 60            # the issue's 60 s figure
    python bench/bench_daq_throughput.py --duration 10 --rates 9000 12000
    python bench/bench_daq_throughput.py --rates 9000 --node ./old_daq_node
                                                    # compare another build under the same load
"""
from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / 'install' / 'flap_daq' / 'lib' / 'flap_daq' / 'daq_node'


def subscriber(mode: str, rate: float, duration: float, settle: float) -> None:
    """Runs in the child process: prints one JSON line of results."""
    import numpy as np
    import rclpy
    from rclpy.experimental import EventsExecutor

    from flap_common.ros import qos
    from flap_common.wrench_cdr import decode_wrench_stamped
    rclpy.init()
    node = rclpy.create_node('bench_subscriber')
    stamps: list[int] = []
    recv: list[int] = []
    blocks: list[tuple[int, int, int]] = []
    if mode == 'wrench':
        from geometry_msgs.msg import WrenchStamped

        def on_msg(raw):
            recv.append(time.time_ns())
            stamps.append(raw)
        node.create_subscription(WrenchStamped, '/ft/wrench', on_msg, qos.SENSOR, raw=True)
    else:
        from flap_msgs.msg import WrenchBlock

        def on_block(m):
            recv.append(time.time_ns())
            blocks.append((m.first_index, len(m.fz),
                           m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))
        node.create_subscription(WrenchBlock, '/ft/wrench_block', on_block, qos.SENSOR)
    ex = EventsExecutor()
    ex.add_node(node)
    t_first = None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        if recv and t_first is None:
            t_first = time.monotonic()
            deadline = t_first + settle + duration
    out: dict = {'mode': mode, 'rate_hz': rate}
    if mode == 'wrench':
        st = decode_wrench_stamped(stamps)[0] if stamps else np.empty(0, np.int64)
        rv = np.array(recv, dtype=np.int64)
        t_cut = st[0] + int(settle * 1e9) if len(st) else 0
        keep = st >= t_cut
        st, rv = st[keep], rv[keep]
        expected = int(round((st[-1] - st[0]) * rate / 1e9)) + 1 if len(st) else 0
        lat = (rv - st) / 1e6
        out.update(received=int(len(st)), expected=expected, lost=expected - int(len(st)),
                   latency_p50_ms=float(np.percentile(lat, 50)) if len(lat) else None,
                   latency_p99_ms=float(np.percentile(lat, 99)) if len(lat) else None)
    else:
        skip = max(1, int(settle * 10))
        bl = blocks[skip:]
        got = sum(n for _, n, _ in bl)
        expected = (bl[-1][0] + bl[-1][1] - bl[0][0]) if bl else 0
        lat = [(r - t) / 1e6 for (_, _, t), r in zip(bl, recv[skip:])]
        out.update(received=got, expected=expected, lost=expected - got,
                   latency_p50_ms=float(np.percentile(lat, 50)) if lat else None,
                   latency_p99_ms=float(np.percentile(lat, 99)) if lat else None,
                   note='latency = receipt - first-sample stamp of the block')
    print(json.dumps(out), flush=True)
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()


def publish_cost(n: int = 20000) -> dict:
    """In-process cost of one /ft/wrench publish: message objects vs pre-serialised CDR."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import WrenchStamped

    from flap_common.ros import qos
    from flap_common.wrench_cdr import WrenchStampedEncoder
    rclpy.init()
    node = rclpy.create_node('bench_publish_cost')
    pub = node.create_publisher(WrenchStamped, '/bench/publish_cost', qos.SENSOR)
    w = np.random.default_rng(0).normal(size=(n, 6))
    stamps = time.time_ns() + np.arange(n) * 111_111
    t0 = time.perf_counter()
    for k in range(n):
        m = WrenchStamped()
        m.header.frame_id = 'ft_sensor'
        m.header.stamp.sec, m.header.stamp.nanosec = int(stamps[k] // 10**9), int(stamps[k] % 10**9)
        f, t = m.wrench.force, m.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in w[k])
        pub.publish(m)
    t1 = time.perf_counter()
    enc = WrenchStampedEncoder('ft_sensor')
    raws = enc.encode(stamps, w)
    t2 = time.perf_counter()
    for r in raws:
        pub.publish(r)
    t3 = time.perf_counter()
    node.destroy_node()
    rclpy.shutdown()
    return {'publish_msg_us': 1e6 * (t1 - t0) / n, 'encode_cdr_us': 1e6 * (t2 - t1) / n,
            'publish_cdr_us': 1e6 * (t3 - t2) / n, 'note': 'no subscriber, per message'}


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_one(mode: str, rate: float, duration: float, block_rate: float, env: dict,
            node_cmd: list[str], read_rate: float = 0.0) -> dict:
    params = ['-p', f'sample_rate_hz:={float(rate)!r}', '-p', f'block_rate_hz:={float(block_rate)!r}',
              *(['-p', f'read_rate_hz:={float(read_rate)!r}'] if read_rate else []),
              '-p', f'publish_samples:={"true" if mode == "wrench" else "false"}']
    node = subprocess.Popen([*node_cmd, '--ros-args', *params], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        if node.poll() is not None:
            return {'mode': mode, 'rate_hz': rate, 'error': f'daq_node exited with {node.returncode}'}
        cpu0, t0 = cpu_seconds(node.pid), time.monotonic()
        sub = subprocess.run([sys.executable, __file__, '--subscriber', mode, '--rates', str(rate),
                              '--duration', str(duration)], env=env, capture_output=True,
                             text=True, timeout=duration + 120)
        cpu1, t1 = cpu_seconds(node.pid), time.monotonic()
    finally:
        node.send_signal(2)
        try:
            node.wait(10)
        except subprocess.TimeoutExpired:
            node.kill()
    try:
        res = json.loads(sub.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        res = {'mode': mode, 'rate_hz': rate, 'error': sub.stderr[-2000:]}
    res['node_cpu_percent'] = 100 * (cpu1 - cpu0) / (t1 - t0)
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=15.0, help='seconds measured per rate (issue: 60)')
    ap.add_argument('--rates', type=float, nargs='+', default=[9000, 12000, 18000],
                    help='per-sample WrenchStamped rates to try, ascending')
    ap.add_argument('--block-samples-hz', type=float, default=50000,
                    help='sample rate carried as WrenchBlock only')
    ap.add_argument('--block-rate-hz', type=float, default=10,
                    help="daq_node's block_rate_hz (WrenchBlocks/s, its default: 10)")
    ap.add_argument('--read-rate-hz', type=float, default=0.0,
                    help="daq_node's read_rate_hz (device reads/s; 0 = its default, 50)")
    ap.add_argument('--node', default=str(EXE), help='daq_node executable to measure')
    ap.add_argument('--subscriber', choices=('wrench', 'block'), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.subscriber:
        subscriber(a.subscriber, a.rates[0], a.duration, settle=1.0)
        return 0
    if not Path(a.node).exists():
        print(f'{a.node} missing: run `make setup` first', file=sys.stderr)
        return 1
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env = {**os.environ, 'ROS_DOMAIN_ID': os.environ.get('BENCH_DOMAIN_ID', str(random.randint(100, 110))),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    print(json.dumps({'publish_cost': publish_cost()}), flush=True)
    best = None
    print(f'# daq_node -> subscriber process, {a.duration:g} s per rate, {os.cpu_count()} cores, '
          f'load average {os.getloadavg()[0]:.1f} at start')
    for rate in a.rates:
        r = run_one('wrench', rate, a.duration, a.block_rate_hz, env, [a.node], a.read_rate_hz)
        print(json.dumps(r), flush=True)
        if r.get('lost') == 0 and r.get('received', 0) > 0:
            best = rate
        else:
            break
    r = run_one('block', a.block_samples_hz, a.duration, a.block_rate_hz, env, [a.node], a.read_rate_hz)
    print(json.dumps(r), flush=True)
    print(f'highest per-sample WrenchStamped rate with zero loss: {best} Hz')
    print(f'WrenchBlock at {a.block_samples_hz:g} samples/s: lost {r.get("lost")} of {r.get("expected")}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
