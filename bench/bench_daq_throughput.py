#!/usr/bin/env python3
"""End-to-end F/T throughput: daq_node (sim) -> a separate subscriber process.

First, in one run, the old configuration (10 WrenchBlocks/s, one device read per block: 10
reads/s) against faster reads (--read-rates, default 10 25 50) at 9 kHz, interleaved and repeated:
for each, start daq_node, start a subscriber process (EventsExecutor, raw CDR), count samples
over --duration seconds after the first one arrives, and report lost samples (from the sample
stamps: expected = span * fs + 1), latency = receipt wall time - sample stamp (p50 / p99), and the
CPU seconds per second of acquisition of daq_node (from /proc) and of the subscriber (its own
process_time), both over the same measured window. With --rates, the rate ladder and WrenchBlock
at --block-samples-hz follow.

    python bench/bench_daq_throughput.py                          # old vs new at 9 kHz
    python bench/bench_daq_throughput.py --duration 60 --rates 9000 12000 18000
    python bench/bench_daq_throughput.py --rates 9000 --node ./old_daq_node
                                                    # compare another build under the same load
    python bench/bench_daq_throughput.py --stalled-reader    # only the stalled-reader row

The stalled-reader row (issue 23, docs/qos.md): daq_node at 9 kHz, the recorder writing a bag, and
a viewer process (best-effort /ft/wrench and reliable /ft/wrench_block, the worst case measured)
SIGSTOPped for --stall-s seconds: the DAQ's published (lossless) rate before, during and after
the stall, samples dropped for publishing, and the bag's /ft/wrench completeness (samples in the
bag vs the span they cover, the largest gap) during and after.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / 'install' / 'flap_daq' / 'lib' / 'flap_daq' / 'daq_node'
DEFAULT_READ_RATE_HZ = 33.0     # daq_node's read_rate_hz default (flap_daq.ros.daq_node)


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
    win = None                      # (wall, CPU) at the start of the measured window
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        if recv and t_first is None:
            t_first = time.monotonic()
            deadline = t_first + settle + duration
        if t_first is not None and win is None and time.monotonic() >= t_first + settle:
            win = (time.monotonic(), time.process_time())
            print(json.dumps({'event': 'window_start'}), flush=True)
    print(json.dumps({'event': 'window_end'}), flush=True)
    out: dict = {'mode': mode, 'rate_hz': rate}
    if win is not None:
        out['subscriber_cpu_s_per_s'] = (time.process_time() - win[1]) / (time.monotonic() - win[0])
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


def path_cost(read_rates: list[float], fs: float = 9000.0, seconds: float = 2.0, repeats: int = 5) -> list[dict]:
    """In-process CPU of daq_node's per-read path per second of data, at each read rate: sim
    device read (its physics), saturation check, tare offsets, CDR encode, one publish per sample
    (no subscriber). Both publish paths: Publisher.publish per message (before) and one handle
    hold per read with publish_raw (daq_node now). Best of ``repeats``: the least-disturbed run on
    a shared machine. This part of the CPU is what the read rate changes."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped

    from flap_common.ros import qos
    from flap_common.wrench_cdr import WrenchStampedEncoder
    from flap_daq.backends.sim import SimBackend
    from flap_daq.saturation import SaturationMonitor
    rclpy.init()
    node = rclpy.create_node('bench_path_cost')
    pub = node.create_publisher(WrenchStamped, '/bench/path_cost', qos.SENSOR)
    enc = WrenchStampedEncoder('ft_sensor')
    offsets = np.zeros(6)
    best = {(rr, path): math.inf for rr in read_rates for path in ('publish', 'handle')}
    for _ in range(repeats):           # interleaved: a load swing hits every case
        for rr, path in best:
            dev = SimBackend(fs, rr)
            sat = SaturationMonitor(dev.rated_max, 0.95)
            n, k = max(1, int(round(fs / rr))), 0
            c0 = time.process_time()
            for _ in range(int(seconds * fs / n)):
                blk = dev.generate(k, n)
                k += n
                stamps = blk.stamps_ns()
                sat.update(blk.data, blk.gauge_fraction)
                raws = enc.encode(stamps, blk.data - offsets)
                if path == 'publish':
                    for r in raws:
                        pub.publish(r)
                else:
                    h = pub.handle
                    with h:
                        for r in raws:
                            h.publish_raw(r)
            best[(rr, path)] = min(best[(rr, path)], (time.process_time() - c0) / seconds)
    out = [{'read_rate_hz': rr, 'publish': best[(rr, 'publish')], 'handle': best[(rr, 'handle')]}
           for rr in read_rates]
    node.destroy_node()
    rclpy.shutdown()
    return out


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_one(mode: str, rate: float, duration: float, block_rate: float, env: dict,
            node_cmd: list[str], read_rate: float = 0.0) -> dict:
    """One daq_node + one subscriber process; CPU of both over the subscriber's measured window."""
    params = ['-p', f'sample_rate_hz:={float(rate)!r}', '-p', f'block_rate_hz:={float(block_rate)!r}',
              *(['-p', f'read_rate_hz:={float(read_rate)!r}'] if read_rate else []),
              '-p', f'publish_samples:={"true" if mode == "wrench" else "false"}']
    node = subprocess.Popen([*node_cmd, '--ros-args', *params], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lines: list[str] = []
    cpu0 = t0 = cpu1 = t1 = None
    sub = None
    try:
        time.sleep(1.5)
        if node.poll() is not None:
            return {'mode': mode, 'rate_hz': rate, 'error': f'daq_node exited with {node.returncode}'}
        errf = tempfile.TemporaryFile('w+')     # a file, not a pipe: a chatty child never blocks
        sub = subprocess.Popen([sys.executable, __file__, '--subscriber', mode, '--rates', str(rate),
                                '--duration', str(duration)], env=env, stdout=subprocess.PIPE,
                               stderr=errf, text=True)
        for line in sub.stdout:         # the child says when its measured window starts and ends
            if '"window_start"' in line:
                cpu0, t0 = cpu_seconds(node.pid), time.monotonic()
            elif '"window_end"' in line:
                cpu1, t1 = cpu_seconds(node.pid), time.monotonic()
            else:
                lines.append(line)
        sub.wait(30)
        errf.seek(0)
        err = errf.read()
    finally:
        if sub is not None and sub.poll() is None:
            sub.kill()
        node.send_signal(2)
        try:
            node.wait(10)
        except subprocess.TimeoutExpired:
            node.kill()
    try:
        res = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        res = {'mode': mode, 'rate_hz': rate, 'error': err[-2000:]}
    res['block_rate_hz'], res['read_rate_hz'] = block_rate, read_rate or max(DEFAULT_READ_RATE_HZ, block_rate)
    if t0 is not None and t1 is not None:
        res['node_cpu_s_per_s'] = (cpu1 - cpu0) / (t1 - t0)
        res['node_cpu_percent'] = 100 * res['node_cpu_s_per_s']
    return res


def compare(a, env: dict) -> list[dict]:
    """The old configuration (one device read per WrenchBlock, 10 reads/s) against faster reads,
    interleaved ``--repeats`` times so that a change of the machine's load hits every config."""
    configs = [(rr, a.node) for rr in a.read_rates]
    if a.old_node:
        configs.insert(0, (a.block_rate_hz, a.old_node))
    runs: dict[tuple, list[dict]] = {c: [] for c in configs}
    for rep in range(a.repeats):
        for rr, exe in configs:
            r = run_one('wrench', a.compare_rate, a.duration, a.block_rate_hz, env, [exe], rr)
            r.update(repeat=rep, load=os.getloadavg()[0], node=exe)
            print(json.dumps(r), flush=True)
            runs[(rr, exe)].append(r)
    print(f'# {a.compare_rate:g} Hz per-sample /ft/wrench, {a.block_rate_hz:g} WrenchBlocks/s, '
          f'{a.duration:g} s x {a.repeats} per config; CPU = process CPU s per s of acquisition '
          '(node from /proc, subscriber from its own process_time), mean over repeats; latency = '
          'receipt - sample stamp, median over repeats (a load spike of the other users ruins single runs)')
    print(f'{"reads/s":>8} {"":7} {"p50 ms":>7} {"p99 ms":>7} {"lost":>6} {"node CPU":>9} '
          f'{"sub CPU":>8} {"sum":>6} {"load":>5}')
    summary = []
    for (rr, exe), rs in runs.items():
        ok = [r for r in rs if 'error' not in r and r.get('latency_p99_ms') is not None]
        if not ok:
            print(f'{rr:8g} error: {rs[-1].get("error", "")[:200]}')
            continue
        node = float(np.mean([r.get('node_cpu_s_per_s', math.nan) for r in ok]))
        subc = float(np.mean([r.get('subscriber_cpu_s_per_s', math.nan) for r in ok]))
        p99s = [r['latency_p99_ms'] for r in ok]
        row = {'read_rate_hz': rr, 'p50_ms': float(np.median([r['latency_p50_ms'] for r in ok])),
               'p99_ms': float(np.median(p99s)), 'p99_each': p99s, 'lost': sum(r['lost'] for r in ok),
               'node_cpu': node, 'sub_cpu': subc, 'load': float(np.mean([r['load'] for r in ok]))}
        summary.append(row)
        label = ('old' if exe == a.old_node else
                 'default' if rr == DEFAULT_READ_RATE_HZ else '') if a.old_node else \
            ('old' if rr == a.block_rate_hz else 'default' if rr == DEFAULT_READ_RATE_HZ else '')
        print(f'{rr:8g} {label:7} {row["p50_ms"]:7.1f} {row["p99_ms"]:7.1f} {row["lost"]:6d} '
              f'{node:9.3f} {subc:8.3f} {node + subc:6.3f} {row["load"]:5.1f}  '
              f'p99 of each run: {" ".join(f"{x:.0f}" for x in p99s)}')
    return summary


VIEWER = """
import rclpy, sys
from rclpy.experimental import EventsExecutor
from flap_common.ros import qos
from flap_msgs.msg import WrenchBlock
from geometry_msgs.msg import WrenchStamped
rclpy.init()
node = rclpy.create_node('stalled_viewer')
got = [0]
node.create_subscription(WrenchStamped, '/ft/wrench', lambda m: got.__setitem__(0, 1), qos.SENSOR_DATA, raw=True)
node.create_subscription(WrenchBlock, '/ft/wrench_block', lambda m: None, qos.blocks(10.0), raw=True)
ex = EventsExecutor(); ex.add_node(node)
while not got[0]:
    ex.spin_once(timeout_sec=0.05)
print('ready', flush=True)
while True:
    ex.spin_once(timeout_sec=0.05)
"""


def stalled_reader_row(env: dict, node_exe: str, stall_s: float = 10.0, before_s: float = 5.0,
                       after_s: float = 10.0) -> dict:
    """The issue-23 row: the DAQ's rate and the bag's completeness around a SIGSTOPped viewer."""
    import signal
    from rosbags.rosbag2 import Reader
    from flap_bag.segments import header_stamp_ns
    from flap_bag.typestore import flap_typestore
    rec_exe = ROOT / 'install' / 'flap_sweep' / 'lib' / 'flap_sweep' / 'recorder_node'
    tmp = Path(tempfile.mkdtemp(prefix='bench-stall-'))
    bag = tmp / 'bag'
    logs = open(tmp / 'nodes.log', 'w')
    rec = subprocess.Popen([str(rec_exe), '--ros-args', '-p', f'bag_path:={bag}', '-p',
                            "topics:=['/ft/wrench','/ft/status']"], env=env, stdout=logs,
                           stderr=subprocess.STDOUT, start_new_session=True)
    daq = subprocess.Popen([node_exe, '--ros-args', '-p', 'sample_rate_hz:=9000.0'], env=env, stdout=logs,
                           stderr=subprocess.STDOUT, start_new_session=True)
    viewer = subprocess.Popen([sys.executable, '-u', '-c', VIEWER], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        for line in viewer.stdout:
            if line.strip() == 'ready':
                break
        time.sleep(before_s)                       # phases of the measurement, not waits for events
        t_stop = time.time_ns()
        os.killpg(viewer.pid, signal.SIGSTOP)
        time.sleep(stall_s)
        os.killpg(viewer.pid, signal.SIGCONT)
        t_cont = time.time_ns()
        time.sleep(after_s)
        t_end = time.time_ns()
    finally:
        os.killpg(viewer.pid, signal.SIGKILL)
        viewer.wait(timeout=10)
        for proc in (daq, rec):                    # the DAQ first: the recorder takes its backlog
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=60)
        logs.close()
    ts = flap_typestore()
    stamps, status = [], []
    with Reader(bag) as reader:
        for conn, log_ns, raw in reader.messages():
            if conn.topic == '/ft/wrench':
                stamps.append(header_stamp_ns(raw))
            elif conn.topic == '/ft/status':
                status.append(ts.deserialize_cdr(raw, conn.msgtype))
    stamps = np.array(sorted(stamps), dtype=np.int64)

    def phase(lo: int, hi: int) -> dict:
        sel = stamps[(stamps >= lo) & (stamps < hi)]
        rates = [m.effective_rate_hz for m in status
                 if lo <= m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec < hi]
        span = (int(sel[-1]) - int(sel[0])) * 9000 / 1e9 + 1 if len(sel) > 1 else 0
        return {'daq_rate_hz_min': round(min(rates)) if rates else None,
                'daq_rate_hz_mean': round(float(np.mean(rates))) if rates else None,
                'bag_samples': int(len(sel)), 'bag_missing': int(round(span - len(sel))) if span else None,
                'bag_max_gap_ms': round(float(np.diff(sel).max()) / 1e6, 3) if len(sel) > 1 else None}
    last = status[-1] if status else None
    return {'row': 'stalled reader at 9 kHz (best-effort /ft/wrench + reliable /ft/wrench_block, SIGSTOP '
                   f'{stall_s:g} s)',
            'during': phase(t_stop, t_cont), 'after': phase(t_cont, t_end),
            'samples_publish_dropped': int(last.samples_publish_dropped) if last else None,
            'samples_acquired': int(last.samples_acquired) if last else None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=15.0, help='seconds measured per run (issue: 60)')
    ap.add_argument('--compare-rate', type=float, default=9000, help='sample rate of the old/new comparison')
    ap.add_argument('--read-rates', type=float, nargs='+', default=[10, 25, 50],
                    help='read_rate_hz values compared (10 = the old configuration: one read per block)')
    ap.add_argument('--repeats', type=int, default=2, help='interleaved repeats of the comparison')
    ap.add_argument('--rates', type=float, nargs='+', default=[],
                    help='also: per-sample WrenchStamped rates to try, ascending (e.g. 9000 12000 18000), '
                         'and WrenchBlock at --block-samples-hz')
    ap.add_argument('--block-samples-hz', type=float, default=50000,
                    help='sample rate carried as WrenchBlock only')
    ap.add_argument('--block-rate-hz', type=float, default=10,
                    help="daq_node's block_rate_hz (WrenchBlocks/s, its default: 10)")
    ap.add_argument('--read-rate-hz', type=float, default=0.0,
                    help="daq_node's read_rate_hz for --rates (device reads/s; 0 = its default, max(33, block rate))")
    ap.add_argument('--node', default=str(EXE), help='daq_node executable to measure')
    ap.add_argument('--old-node', default='', help='also run this daq_node executable (e.g. a build of '
                    'the previous commit) at --block-rate-hz reads/s as the old configuration')
    ap.add_argument('--subscriber', choices=('wrench', 'block'), help=argparse.SUPPRESS)
    ap.add_argument('--stalled-reader', action='store_true', help='only the stalled-reader row')
    ap.add_argument('--stall-s', type=float, default=10.0, help='how long the stalled reader is stopped')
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
    la = os.getloadavg()
    print(f'# daq_node -> subscriber process, {os.cpu_count()} cores, load average '
          f'{la[0]:.2f} {la[1]:.2f} {la[2]:.2f} at start', flush=True)
    if a.stalled_reader:
        print(json.dumps(stalled_reader_row(env, a.node, a.stall_s)), flush=True)
        return 0
    costs = path_cost(sorted({a.block_rate_hz, *a.read_rates}))
    base = next(c['publish'] for c in costs if c['read_rate_hz'] == a.block_rate_hz)
    print(f'# daq_node per-read path in-process at {a.compare_rate:g} Hz (sim read + saturation + offsets + '
          'encode + publish, no subscriber), CPU s per s of data, best of 5 interleaved runs of 2 s:')
    print(f'{"reads/s":>8} {"Publisher.publish":>18} {"handle+publish_raw":>19} {"vs old config":>14}')
    for c in costs:
        print(f'{c["read_rate_hz"]:8g} {c["publish"]:18.4f} {c["handle"]:19.4f} {c["handle"] - base:+14.4f}')
    print(f'# (old config = {a.block_rate_hz:g} reads/s with Publisher.publish: {base:.4f})', flush=True)
    compare(a, env)
    if a.rates:
        print(json.dumps({'publish_cost': publish_cost()}), flush=True)
        best = None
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
    print(json.dumps(stalled_reader_row(env, a.node, a.stall_s)), flush=True)
    la = os.getloadavg()
    print(f'# load average at end {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
