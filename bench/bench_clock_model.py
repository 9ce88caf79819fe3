#!/usr/bin/env python3
"""Benchmark the clock model on the acquisition path: CPU per read at 9 kHz (issue 21).

Feeds ``--minutes`` of reads (``--reads`` per second, 9 kHz) of a +100 ppm device with 5 ms
delivery jitter to ``flap_daq.clock_model.ClockModel.stamp`` and prints the process CPU per read
(mean, and the refit reads: once per 2 s bin), per sample, and as a fraction of one core.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from flap_daq.clock_model import ClockModel


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument('--minutes', type=float, default=10.0)
    p.add_argument('--reads', type=float, default=33.0, help='reads per second (daq_node default 33)')
    p.add_argument('--rate', type=float, default=9000.0)
    a = p.parse_args()
    n_read = int(round(a.rate / a.reads))
    n = int(a.minutes * 60 * a.reads)
    rng = np.random.default_rng(1)
    jit = rng.uniform(0, 0.005, n)
    t0 = 1_800_000_000 * 10**9
    m = ClockModel(a.rate)
    m.start(t0)
    per = np.empty(n)
    for k in range(n):
        first = k * n_read
        arr = t0 + int((first + n_read - 1) / (a.rate * 1.0001) * 1e9 + jit[k] * 1e9)
        c0 = time.process_time_ns()
        m.stamp(first, n_read, arr)
        per[k] = time.process_time_ns() - c0
    st = m.status()
    mean_us = per.mean() / 1e3
    print(f'clock model, {a.rate:g} Hz, {a.reads:g} reads/s of {n_read} samples, {a.minutes:g} min')
    print(f'  CPU per read: mean {mean_us:.1f} us, median {np.median(per) / 1e3:.1f} us, '
          f'p99 {np.percentile(per, 99) / 1e3:.1f} us, max {per.max() / 1e3:.0f} us')
    print(f'  per sample {mean_us * 1e3 / n_read:.0f} ns; {mean_us * a.reads / 1e4:.3f} % of a core')
    print(f'  fit: drift {st.drift_ppm:.2f} ppm (true 100), residual {st.residual_s * 1e6:.0f} us, '
          f'latency {st.latency_s * 1e3:.2f} ms')


if __name__ == '__main__':
    main()
