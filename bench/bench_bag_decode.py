#!/usr/bin/env python3
"""Benchmark the offline analyzer's bag path; prints figures, asserts nothing.

1. /ft/wrench decode on a 200k-sample MCAP it writes: rosbags raw read, rosbags per-message
   deserialize_cdr, the bulk numpy decode of flap_common.wrench_cdr, and the whole reader on the
   rosbags message path and on the chunk-wise MCAP path (samples/s, speed-ups).
2. Peak memory (max RSS of a child process) of flap-analyze on a multi-trial bag and on one
   three times as long: streaming keeps it flat; also the most samples held at once.

    python bench/bench_bag_decode.py [--samples 200000]
"""
from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))  # test/support

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from flap_analysis.bagreader import ContractReader
from support.bagwriter import ContractBagWriter
from flap_common.wrench_cdr import decode_wrench_stamped
from support.synthetic import SetTruth, campaign_trials, write_campaign

WT = 'geometry_msgs/msg/WrenchStamped'


def write_wrench_bag(path: Path, n: int) -> None:
    rng = np.random.default_rng(0)
    t = 10 ** 9 + np.arange(n, dtype=np.int64) * (10 ** 9 // 9000)
    with ContractBagWriter(path, topics_=['/ft/wrench']) as bag:
        for k in range(0, n, 20000):
            bag.wrench(t[k:k + 20000], rng.normal(size=(min(20000, n - k), 6)))


def raws(path: Path) -> list[bytes]:
    with Reader(path) as r:
        return [raw for _, _, raw in r.messages()]


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def decode_bench(tmp: Path, n: int) -> None:
    bag = tmp / 'wrench200k'
    write_wrench_bag(bag, n)
    store = get_typestore(Stores.ROS2_JAZZY)
    t_read = best(lambda: raws(bag), 2)
    records = raws(bag)
    sub = records[: min(n, 50000)]
    t_deser = best(lambda: [store.deserialize_cdr(r, WT) for r in sub], 2) * (n / len(sub))
    t_bulk = best(lambda: [decode_wrench_stamped(records[k:k + 4096]) for k in range(0, n, 4096)])
    t_all = best(lambda: decode_wrench_stamped(records))

    def bulk_path():
        with Reader(bag) as r:
            batch = []
            for _, _, raw in r.messages():
                batch.append(raw)
                if len(batch) == 4096:
                    decode_wrench_stamped(batch)
                    batch = []
            decode_wrench_stamped(batch)

    def deser_path():
        with Reader(bag) as r:
            for _, _, raw in r.messages():
                store.deserialize_cdr(raw, WT)
    def reader_path(fast: bool):
        r = ContractReader([bag], fast=fast)
        for _ in r.windows():
            pass
        assert r.counts['/ft/wrench'] == n
    t_read_bulk = best(bulk_path, 2)
    t_read_deser = best(deser_path, 1)
    t_reader_fast = best(lambda: reader_path(True), 2)
    t_reader_slow = best(lambda: reader_path(False), 1)
    print(f'/ft/wrench decode, {n} WrenchStamped samples ({bag.stat().st_size if bag.is_file() else sum(p.stat().st_size for p in bag.iterdir()) / 1e6:.1f} MB mcap)')
    print(f'  rosbags raw read                    {n / t_read / 1e3:9.0f} k samples/s')
    print(f'  rosbags deserialize_cdr per message {n / t_deser / 1e3:9.0f} k samples/s (decode only)')
    print(f'  bulk numpy, batches of 4096         {n / t_bulk / 1e3:9.0f} k samples/s (decode only)'
          f'  -> {t_deser / t_bulk:5.1f}x per-message')
    print(f'  bulk numpy, one batch               {n / t_all / 1e3:9.0f} k samples/s (decode only)')
    print(f'  read + per-message deserialize      {n / t_read_deser / 1e3:9.0f} k samples/s')
    print(f'  read + bulk decode                  {n / t_read_bulk / 1e3:9.0f} k samples/s'
          f'  -> {t_read_deser / t_read_bulk:5.1f}x end to end')
    print(f'  ContractReader, rosbags messages    {n / t_reader_slow / 1e3:9.0f} k samples/s (read, decode, assemble)')
    print(f'  ContractReader, MCAP chunks + numpy {n / t_reader_fast / 1e3:9.0f} k samples/s (read, decode, assemble)'
          f'  -> {t_read_deser / t_reader_fast:5.1f}x read + per-message deserialize')


def memory_bench(tmp: Path) -> None:
    angles = [math.radians(a) for a in range(-16, 17, 4)]
    print('flap-analyze peak memory (child max RSS), 2 kHz, 20 wingbeats per trial:')
    for reps, name in ((1, 'short'), (3, 'long')):
        sets = {('half', u, f): SetTruth(-0.6, 0.0) for u in (3.0, 4.0, 5.0)[:reps] for f in (0.0, 2.0, 4.0)}
        trials = campaign_trials(sets, angles, SetTruth(0.2, 0.0), n_wingbeats=20, glide_s=5.0)
        bag = tmp / f'campaign_{name}'
        write_campaign(bag, trials, rate_hz=2000)
        code = ('import resource, sys; from flap_analysis.bagreader import ContractReader;'
                'from flap_analysis.reduction import reduce_trial;'
                f'r = ContractReader([{str(bag)!r}]); n = sum(1 for _, w in r.windows() if reduce_trial(w).valid);'
                'print(n, r.counts["/ft/wrench"], r.max_buffered, '
                'resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)')
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
        dt = time.perf_counter() - t0
        n, total, held, rss_kb = (int(x) for x in out.stdout.split())
        size = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
        print(f'  {name:5s}: {len(trials):3d} trials, {total / 1e6:5.2f} M samples, {size:6.1f} MB bag -> '
              f'peak RSS {rss_kb / 1024:6.1f} MB, at most {held} samples held '
              f'({held * 56 / 1e6:.1f} MB), {dt:.1f} s, {n} valid trials')
    cli = [sys.executable, '-m', 'flap_analysis.cli.analyze', str(tmp / 'campaign_long'), '--out', str(tmp / 'out')]
    t0 = time.perf_counter()
    subprocess.run(cli, capture_output=True, check=True)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f'  full flap-analyze (CSV, figures, summary) on the long bag: {time.perf_counter() - t0:.1f} s, '
          f'children peak RSS {usage.ru_maxrss / 1024:.1f} MB')


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--samples', type=int, default=200_000)
    args = p.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench-bag-') as tmp:
        decode_bench(Path(tmp), args.samples)
        memory_bench(Path(tmp))
    return 0


if __name__ == '__main__':
    sys.exit(main())
