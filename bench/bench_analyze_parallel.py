#!/usr/bin/env python3
"""flap-analyze on a multi-night campaign at --jobs 1 and --jobs 2: samples/s, speed-up, memory.

Writes one synthetic night (test/support/synthetic.py: 9 kHz /ft/wrench, flapping and gliding
trials, tunnel states, wingbeats, events), re-records it as the recorder does (one segment file
per trial, test/support/segmented.py) and copies it to ``--bags`` nights (a copy records the
same trials again: the campaign counts each once, the reduction work is all done). None of this
is timed. Every file is then read once so that all runs find the page cache equally warm, and
the real CLI (``python -m flap_analysis.cli.analyze ... --no-figures``) runs for each ``--jobs``
value, alternated, ``--repeat`` times (the fastest counts), sampling the resident memory of the
parent and of each worker. Printed: samples/s (total and per worker), the speed-up, peak memory
(parent, largest worker, whole tree), the load average at the start and end of each run, and
the extrapolation of the paper's 7e9 samples to 8 workers.

    python bench/bench_analyze_parallel.py [--bags 8] [--jobs 1 2] [--repeat 2] [--keep DIR]
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))          # test/support


def write_night(path: Path, rate_hz: float) -> int:
    """One night: 7 angles x (gliding 4 s + 2, 3, 4, 5 Hz x 10 wingbeats), wings on and body only
    (about 300 s of recording)."""
    from support.synthetic import SetTruth, campaign_trials, write_campaign
    angles = [math.radians(a) for a in range(-12, 13, 4)]
    sets = {('half', 4.0, f): SetTruth(-0.5 - 0.1 * f, 0.0) for f in (0.0, 2.0, 3.0, 4.0, 5.0)}
    trials = campaign_trials(sets, angles, SetTruth(0.05, 0.0), n_wingbeats=10, glide_s=4.0)
    write_campaign(path, trials, rate_hz=rate_hz, seed=1, sweep_id='bench-night', t0_s=100.0)
    return len(trials)


def tree_rss_kb(root: int) -> tuple[int, int, int]:
    """(sum over the tree, ``root``'s own, largest descendant's) resident KiB."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            with open(f'/proc/{d}/stat') as fh:
                parts = fh.read().rsplit(')', 1)[1].split()
            children.setdefault(int(parts[1]), []).append(int(d))
            rss[int(d)] = int(parts[21]) * os.sysconf('SC_PAGE_SIZE') // 1024
        except (OSError, IndexError, ValueError):
            continue
    total, peak, todo = 0, 0, list(children.get(root, []))
    while todo:
        pid = todo.pop()
        total += rss.get(pid, 0)
        peak = max(peak, rss.get(pid, 0))
        todo += children.get(pid, [])
    return total + rss.get(root, 0), rss.get(root, 0), peak


def wait_load(limit: float, max_s: float) -> float:
    """Wait for the 1-min load average to fall below ``limit`` (at most ``max_s``); seconds waited."""
    t0 = time.monotonic()
    while os.getloadavg()[0] >= limit and time.monotonic() - t0 < max_s:
        time.sleep(5.0)
    return time.monotonic() - t0


def run_cli(bags: list[Path], jobs: int, out: Path) -> dict:
    cmd = [sys.executable, '-m', 'flap_analysis.cli.analyze', *map(str, bags), '--out', str(out),
           '--jobs', str(jobs), '--no-figures']
    import resource
    load0 = os.getloadavg()[0]
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = [0, 0, 0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            now = tree_rss_kb(proc.pid)
            for k in range(3):
                peak[k] = max(peak[k], now[k])
            stop.wait(0.1)
    th = threading.Thread(target=sample, daemon=True)
    th.start()
    stdout, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    stop.set()
    th.join()
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)      # the CLI and its workers, all waited for
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f'flap-analyze --jobs {jobs} failed ({proc.returncode}):\n{stderr[-2000:]}')
    return {'wall': wall, 'cpu': cpu, 'tree_mb': peak[0] / 1024, 'parent_mb': peak[1] / 1024,
            'worker_mb': peak[2] / 1024, 'load0': load0,
            'load1': os.getloadavg()[0], 'stdout': stdout.strip()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--bags', type=int, default=16)
    p.add_argument('--rate', type=float, default=9000.0)
    p.add_argument('--jobs', type=int, nargs='+', default=[1, 2])
    p.add_argument('--repeat', type=int, default=2, help='runs per --jobs value (the fastest counts)')
    p.add_argument('--keep', metavar='DIR', help='write/reuse the nights here instead of a temp dir')
    p.add_argument('--wait-load', type=float, default=2.5, metavar='L',
                   help='before each run wait (up to --wait-max s) for the 1-min load average to drop below L '
                        '(the machine is shared)')
    p.add_argument('--wait-max', type=float, default=120.0)
    args = p.parse_args()
    from rosbags.rosbag2 import Reader

    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix='bench-analyze-'))
    try:
        base.mkdir(parents=True, exist_ok=True)
        first = base / 'night01'
        t0 = time.perf_counter()
        if not (first / 'metadata.yaml').exists():
            from support.segmented import resegment
            one_file = base / 'one-file-night'
            shutil.rmtree(one_file, ignore_errors=True)
            n_trials = write_night(one_file, args.rate)
            n_seg = resegment(one_file, first)
            shutil.rmtree(one_file)
            print(f'wrote one night: {n_trials} trials, {n_seg} segment files, in '
                  f'{time.perf_counter() - t0:.0f} s (not timed)')
        bags = [first]
        for k in range(2, args.bags + 1):
            bags.append(base / f'night{k:02d}')
            if not bags[-1].exists():
                shutil.copytree(first, bags[-1])
        with Reader(first) as r:
            per_bag = sum(c.msgcount for c in r.connections if c.topic == '/ft/wrench')
        samples = per_bag * len(bags)
        size = sum(f.stat().st_size for b in bags for f in b.rglob('*') if f.is_file())
        n_files = sum(1 for b in bags for f in b.glob('*.mcap'))
        for b in bags:                      # the same warm page cache for every run
            for f in sorted(b.iterdir()):
                with open(f, 'rb') as fh:
                    while fh.read(1 << 24):
                        pass
        print(f'campaign: {len(bags)} bags of {n_files // len(bags)} segment files, {samples / 1e6:.1f} M '
              f'samples, {size / 1e9:.2f} GB (read once: page cache warm for every run); '
              f'{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} before the runs')
        results = {}
        for rep in range(args.repeat):
            for jobs in args.jobs:               # alternated, so a change of load hits both
                waited = wait_load(args.wait_load, args.wait_max)
                res = run_cli(bags, jobs, base / f'out-j{jobs}')
                res['waited'] = waited
                print(f'  run {rep + 1} --jobs {jobs}: {res["wall"]:.1f} s wall, {samples / res["wall"] / 1e6:.2f} M '
                      f'samples/s, load average {res["load0"]:.2f} -> {res["load1"]:.2f} (waited '
                      f'{res["waited"]:.0f} s for it)', flush=True)
                if jobs not in results or res['wall'] < results[jobs]['wall']:
                    results[jobs] = res
        for jobs in args.jobs:
            res = results[jobs]
            rate = samples / res['wall']
            print(f'--jobs {jobs}: {res["wall"]:6.1f} s wall  {rate / 1e6:5.2f} M samples/s '
                  f'({rate / jobs / 1e6:.2f} M/s per worker)  {res["cpu"]:.1f} CPU-s: '
                  f'{samples / res["cpu"] / 1e6:.2f} M samples per CPU-second  peak memory: parent '
                  f'{res["parent_mb"]:.0f} MB, largest worker '
                  f'{(str(round(res["worker_mb"])) + " MB") if jobs > 1 else "- (none: the parent reads)"}, all '
                  f'{res["tree_mb"]:.0f} MB  load average {res["load0"]:.2f} -> {res["load1"]:.2f}')
        same = len({(base / f'out-j{j}' / 'slopes.csv').read_bytes() + (base / f'out-j{j}' / 'trials.csv').read_bytes()
                    for j in args.jobs}) == 1
        print(f'outputs identical across --jobs: {same}')
        if 1 in results and len(results) > 1:
            top = max(results)
            speedup = results[1]['wall'] / results[top]['wall']
            print(f'speed-up --jobs {top} vs --jobs 1: {speedup:.2f}x (target >= 1.7 on 2 cores)')
            eff = speedup / top
            print(f'CPU for the same work (for the record, not a speed-up): {results[1]["cpu"]:.1f} s at '
                  f'--jobs 1, {results[top]["cpu"]:.1f} s at --jobs {top}')
            # measured, wall clock: the --jobs 1 rate per worker and the parallel efficiency of --jobs top
            per_worker = samples / results[1]['wall']
            t8 = 7e9 / (per_worker * 8 * min(eff, 1.0))
            print(f'paper campaign, 7e9 samples on 8 workers at {per_worker / 1e6:.2f} M/s per worker and '
                  f'{100 * min(eff, 1.0):.0f} % parallel efficiency (both measured here): {t8 / 60:.1f} min '
                  '(target < 10 min)')
        return 0 if same else 1
    finally:
        if not args.keep:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
