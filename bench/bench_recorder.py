#!/usr/bin/env python3
"""Recorder figures: core write throughput, and recorder_node at 9 kHz end to end.

1. core: SegmentedBag.write of WrenchStamped CDR (in process, flush every 1 s of fake time):
   messages/s and microseconds per message.
2. node: recorder_node (a real process) records the stand-in 9 kHz source of
   test/recorder/wrench_source.py for --duration s; prints samples lost (from the indices),
   the recorder's CPU use (from /proc, as % of one core) and the bag size per second.

    python bench/bench_recorder.py [--duration 10] [--rate 9000]
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test' / 'recorder'))


def bench_core(n: int) -> None:
    from bagtools import TS, wrench_cdr
    from flap_bag.segments import SegmentedBag
    msgs = [wrench_cdr(k) for k in range(2000)]
    clock = [1_800_000_000 * 10**9]
    with tempfile.TemporaryDirectory() as tmp:
        bag = SegmentedBag(Path(tmp) / 'b', TS, clock_ns=lambda: clock[0])
        bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
        bag.open()
        t0 = time.perf_counter()
        for k in range(n):
            clock[0] += 111_111
            bag.write('/ft/wrench', msgs[k % 2000])
        bag.close()
        dt = time.perf_counter() - t0
    print(f'core: {n} WrenchStamped writes in {dt:.2f} s = {n / dt:,.0f} msg/s '
          f'({dt / n * 1e6:.1f} us/msg, {9000 * dt / n * 100:.0f}% of a core at 9 kHz)')


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench_node(duration: float, rate: float) -> None:
    from bagtools import read_bag, wrench_indices
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 2))
    tmp = Path(tempfile.mkdtemp(prefix='bench-recorder-'))
    exe = ROOT / 'install' / 'flap_sweep' / 'lib' / 'flap_sweep' / 'recorder_node'
    rec_log = open(tmp / 'recorder.log', 'w')
    rec = subprocess.Popen([str(exe), '--ros-args', '-p', f'bag_path:={tmp / "bag"}'],
                           stdout=rec_log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while 'recording ' not in (tmp / 'recorder.log').read_text():
            if rec.poll() is not None or time.monotonic() > deadline:
                raise SystemExit('recorder did not start:\n' + (tmp / 'recorder.log').read_text())
            time.sleep(0.05)
        cpu0, t0 = cpu_seconds(rec.pid), time.monotonic()
        src = subprocess.run([sys.executable, str(ROOT / 'test' / 'recorder' / 'wrench_source.py'),
                              '--duration', str(duration), '--rate', str(rate), '--trial-s', '5'],
                             capture_output=True, text=True, timeout=duration + 120)
        time.sleep(1.0)
        cpu1, t1 = cpu_seconds(rec.pid), time.monotonic()
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=60)
        published = int(src.stdout.split('published ')[-1].split()[0]) + 1
        got = wrench_indices(read_bag(tmp / 'bag'))
        size = sum(f.stat().st_size for f in (tmp / 'bag').glob('*.mcap'))
        lost = published - len(set(got))
        print(f'node: {published} samples published at {rate:g} Hz over {duration:g} s; '
              f'recorded {len(got)}, lost {lost}, duplicates {len(got) - len(set(got))}')
        print(f'node: recorder CPU {100 * (cpu1 - cpu0) / (t1 - t0):.0f}% of one core; '
              f'bag {size / 1e6:.1f} MB = {size / 1e6 / duration:.2f} MB/s; '
              f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    finally:
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--rate', type=float, default=9000.0)
    ap.add_argument('--core-messages', type=int, default=200_000)
    a = ap.parse_args()
    bench_core(a.core_messages)
    bench_node(a.duration, a.rate)
    return 0


if __name__ == '__main__':
    sys.exit(main())
