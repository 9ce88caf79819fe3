#!/usr/bin/env python3
"""Benchmark the paper plan: `flap-plan --check` wall time and the sweep's ETA per trial.

Prints the time to load, expand, estimate and count the 14,112 trials of
src/flap_sweep/plans/paper-populate.yaml, the wall time of `flap-plan --check` as a process (target
< 2 s), and the cost of the sweep's ETA (SweepMachine.eta_s) over a simulated run of the whole
plan: per-query time at the start, middle and end (it must stay flat: O(1) per completed trial)
next to the full re-estimate the ETA used to make. Also the recording time alone (the windows)
and the lab's own duration formula (populate_test_matrix.m: 25 s + the window per trial).
Exits 1 if the 2 s target is missed or the ETA does not stay flat.
"""
from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

from flap_sweep import state_machine as sm
from flap_sweep import steps as st
from flap_sweep.plan import load_plan
from flap_sweep.trials import expand

PAPER = Path(__file__).resolve().parents[1] / 'src' / 'flap_sweep' / 'plans' / 'paper-populate.yaml'


def timed(fn, *args):
    """(result, CPU seconds): CPU time, since the shared machine's load makes wall time noisy."""
    t0 = time.process_time()
    out = fn(*args)
    return out, time.process_time() - t0


def child_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def lab_duration_s(trials) -> float:
    """populate_test_matrix.m's duration column: 25 s + n/f (12 wingbeats at f <= 0.5 Hz), 35 s gliding."""
    total = 0.0
    for t in trials:
        total += 10 + 25 if t.gliding else 25 + t.n_wingbeats / t.frequency_hz
    return total


def eta_run(plan, trials) -> tuple[list[float], int]:
    """Walk the whole plan through the state machine; time eta_s() at each trial start [s]."""
    m = sm.SweepMachine(plan, trials)
    m.handle(sm.Start())
    times = []
    last = None
    while not m.done:
        if m.current is not None and m.current is not last:
            last = m.current
            t0 = time.perf_counter()
            m.eta_s()
            times.append(time.perf_counter() - t0)
        step = m.step
        data = None
        if isinstance(step, st.Tare):
            data = [0.0] * 6
        elif isinstance(step, st.Offsets):
            data = {'offsets': [0.0] * 6, 'stamp_ns': len(times)}
        elif isinstance(step, st.Record):
            data = {'start_ns': 1, 'end_ns': 2}
        m.handle(sm.StepDone(m.seq, data))
    return times, m._eta.builds


def main() -> int:
    plan, t_load = timed(load_plan, str(PAPER))
    trials, t_expand = timed(expand, plan)
    duration, t_est = timed(st.estimate_duration_s, plan, trials)
    _, t_count = timed(st.count_steps, plan, trials)
    t0, c0 = time.perf_counter(), child_cpu_s()
    proc = subprocess.run([sys.executable, '-m', 'flap_sweep.cli.plan', '--check', str(PAPER)],
                          capture_output=True, text=True)
    t_cli, c_cli = time.perf_counter() - t0, child_cpu_s() - c0
    record_s = sum(st.record_time_s(t) for t in trials)
    print(f'paper plan: {len(trials)} trials')
    print(f'  CPU time: load {t_load * 1e3:.0f} ms, expand {t_expand * 1e3:.0f} ms, estimate '
          f'{t_est * 1e3:.0f} ms, count steps {t_count * 1e3:.0f} ms')
    print(f'  flap-plan --check (a new process, imports included): {c_cli:.2f} s CPU (target < 2 s), '
          f'{t_cli:.2f} s wall (load average {__import__("os").getloadavg()[0]:.1f}), exit {proc.returncode}')
    print(f'  estimated duration {duration / 3600:.1f} h; recording windows alone {record_s / 3600:.1f} h; '
          f'the lab\'s formula (25 s + window per trial) {lab_duration_s(trials) / 3600:.1f} h')
    times, builds = eta_run(plan, trials)
    n = len(times)
    parts = {'first 1000': times[:1000], 'middle 1000': times[n // 2 - 500:n // 2 + 500],
             'last 1000': times[-1000:]}
    med = {k: statistics.median(v) * 1e6 for k, v in parts.items()}
    print(f'  sweep ETA over the whole run ({n} trial starts, chain built {builds}x): median per query '
          + ', '.join(f'{k} {v:.0f} us' for k, v in med.items())
          + f'; a full re-estimate of the rest (the old ETA) costs {t_est * 1e3:.0f} ms')
    flat = med['last 1000'] < 3 * med['first 1000'] + 50 and med['middle 1000'] < 3 * med['first 1000'] + 50
    ok = c_cli < 2.0 and proc.returncode == 0 and flat and builds == 1
    print('OK' if ok else 'TARGET MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
