#!/usr/bin/env python3
"""Recorder figures: core write throughput, and recorder_node at 9 kHz end to end.

1. core: SegmentedBag.write of WrenchStamped CDR (in process, flush every 1 s of fake time):
   messages/s and microseconds per message.
   fsync: the same at 9 kHz with a trial (START/END, segment roll) every 5 s, fsync on (the
   default: every flush, and file -> rename -> directory -> metadata before each confirmation)
   and off; the time spent in os.fsync per second of recording and the longest single fsync.
2. node: recorder_node (a real process) records the stand-in 9 kHz source of
   test/recorder/wrench_source.py for --duration s; prints samples lost (from the indices),
   the recorder's CPU use (from /proc, as % of one core) and the bag size per second.

    python bench/bench_recorder.py [--duration 10] [--rate 9000] [--fsync true|false]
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


def bench_fsync(seconds: float, rate: float = 9000.0) -> None:
    """Durable recording vs not: wall time per recorded second, and what fsync costs of it."""
    from bagtools import TS, event_cdr, wrench_cdr
    from flap_bag.segments import SegmentedBag
    import struct
    template = bytearray(wrench_cdr(0))      # little-endian CDR: header stamp at bytes 4..12
    real = os.fsync
    for fsync in (False, True):
        calls: list[float] = []

        def timed(fd):
            t = time.perf_counter()
            real(fd)
            calls.append(time.perf_counter() - t)
        os.fsync = timed
        clock = [1_800_000_000 * 10**9]
        step = int(1e9 / rate)
        try:
            with tempfile.TemporaryDirectory(dir=os.environ.get('BENCH_DIR')) as tmp:
                bag = SegmentedBag(Path(tmp) / 'b', TS, clock_ns=lambda: clock[0], fsync=fsync,
                                   roll_delay_s=0.2)
                bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
                bag.register('/sweep/events', 'flap_msgs/msg/TrialEvent')
                bag.open()
                n = int(seconds * rate)
                per_trial = int(5 * rate)
                t0 = time.perf_counter()
                for k in range(n):
                    clock[0] += step
                    if k % per_trial == int(0.5 * rate):
                        bag.write('/sweep/events', event_cdr(0, f't{k // per_trial}', clock[0]))
                    elif k % per_trial == int(4.0 * rate):
                        bag.write('/sweep/events', event_cdr(1, f't{k // per_trial}', clock[0]))
                    struct.pack_into('<iI', template, 4, *divmod(clock[0], 1_000_000_000))
                    bag.write('/ft/wrench', bytes(template))
                bag.close()
                dt = time.perf_counter() - t0
                segments = bag.segment_count
        finally:
            os.fsync = real
        spent = sum(calls)
        print(f'load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; ', end='')
        print(f'fsync {"on " if fsync else "off"}: {seconds:g} s at {rate:g} Hz ({segments} segments) '
              f'written in {dt:.2f} s = {dt / seconds * 100:.1f}% of real time; {len(calls)} fsyncs, '
              f'{spent / seconds * 1e3:.1f} ms per recorded second, longest {max(calls, default=0) * 1e3:.1f} ms')


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench_node(duration: float, rate: float, fsync: str = 'true') -> None:
    from bagtools import read_bag, wrench_indices
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 2))
    tmp = Path(tempfile.mkdtemp(prefix='bench-recorder-'))
    exe = ROOT / 'install' / 'flap_sweep' / 'lib' / 'flap_sweep' / 'recorder_node'
    rec_log = open(tmp / 'recorder.log', 'w')
    rec = subprocess.Popen([str(exe), '--ros-args', '-p', f'bag_path:={tmp / "bag"}',
                            '-p', f'fsync:={fsync}'],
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
        print(f'node (fsync {fsync}): {published} samples published at {rate:g} Hz over {duration:g} s; '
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
    ap.add_argument('--fsync-seconds', type=float, default=30.0)
    ap.add_argument('--fsync', choices=('true', 'false'), default='true', help='recorder_node fsync')
    a = ap.parse_args()
    bench_core(a.core_messages)
    bench_fsync(a.fsync_seconds, a.rate)
    bench_node(a.duration, a.rate, a.fsync)
    return 0


if __name__ == '__main__':
    sys.exit(main())
