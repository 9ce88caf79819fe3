#!/usr/bin/env python3
"""Live refit cost at the paper's size: 14,112 TrialRows through LiveAnalysis, one at a time.

No samples: each trial of the paper plan (src/flap_sweep/plans/paper.yaml, in the plan's order)
becomes a TrialRow with synthetic coefficients (a slope per set, noise), fed to
``LiveAnalysis.add_rows`` as the live node does after each reduced trial: campaign add, replicate
matching, body subtraction, refit of the touched sets, power-law refit of the touched groups.
Prints the per-trial refit time along the campaign (it must stay flat) and at the last trial
(target < 20 ms), then checks that the incremental table equals a full refit.

    python bench/bench_campaign_scale.py [--plan src/flap_sweep/plans/paper.yaml] [--every 1000]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def rows_of_plan(plan_path: Path, seed: int = 0) -> list:
    from flap_analysis.records import TrialRow
    from flap_common.rig import Rig
    from flap_sweep.plan import load_plan
    from flap_sweep.trials import expand

    rig = Rig()
    rng = np.random.default_rng(seed)
    rows = []
    for k, s in enumerate(expand(load_plan(str(plan_path)))):
        st = rig.strouhal(s.frequency_hz, s.wind_speed_mps)
        a = s.pitch_rad
        if s.wings_attached:
            slope = -0.3 * (1 + 2.0 * st ** 1.7)
            cl, cd, cm, cn = 5.0 * a, 0.1 + a * a, slope * a, 5.1 * a
        else:
            cl, cd, cm, cn = 0.2 * a, 0.02, -0.02 * a, 0.2 * a
        noise = rng.normal(0.0, 0.003, 4)
        rows.append(TrialRow(
            trial_id=s.trial_id, sweep_id='paper', body_config=s.body_config,
            wings_attached=s.wings_attached, wind_speed_mps=s.wind_speed_mps * (1 + 1e-3 * rng.normal()),
            air_density_kgpm3=1.2, frequency_hz=s.frequency_hz, pitch_rad=s.pitch_rad, strouhal=st,
            n_wingbeats_used=s.n_wingbeats, cl=cl + noise[0], cd=cd + noise[1], cm_le=cm + noise[2],
            cn=cn + noise[3], cl_std=0.01, cd_std=0.01, cm_le_std=0.002,
            nominal_wind_speed_mps=s.wind_speed_mps, start_ns=k * 1_000_000_000))
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--plan', default=str(ROOT / 'src/flap_sweep/plans/paper.yaml'))
    p.add_argument('--every', type=int, default=1000, help='print a line every this many trials')
    args = p.parse_args()
    from flap_analysis.live_analysis import LiveAnalysis, set_key

    rows = rows_of_plan(Path(args.plan))
    live = LiveAnalysis(se_target_per_rad=0.05 / (math.pi / 180))
    wall, cpu, power = (np.empty(len(rows)) for _ in range(3))
    sent = 0
    print(f'{len(rows)} trials from {args.plan}; load average at start {os.getloadavg()[0]:.2f} '
          f'on {os.cpu_count()} cores (wall times on a loaded machine grow with the load: the CPU '
          'time of this process is the figure)')
    print(f'{"trials":>7} {"refit CPU ms":>13} {"p99":>6} {"max":>6} {"wall ms":>8} {"p99":>6} '
          f'{"power law ms":>13} {"load":>5}  (median over the last {args.every})')
    for k, row in enumerate(rows):
        t0, c0 = time.perf_counter(), time.process_time()
        changed, _ = live.add_rows([row])
        wall[k], cpu[k] = time.perf_counter() - t0, time.process_time() - c0
        c0 = time.process_time()
        live.power_law_fits()
        power[k] = time.process_time() - c0
        sent += len(changed)
        if (k + 1) % args.every == 0 or k + 1 == len(rows):
            sl = slice(max(0, k + 1 - args.every), k + 1)
            c, w, pw = cpu[sl] * 1e3, wall[sl] * 1e3, power[sl] * 1e3
            print(f'{k + 1:7d} {np.median(c):13.2f} {np.percentile(c, 99):6.1f} {c.max():6.1f} '
                  f'{np.median(w):8.2f} {np.percentile(w, 99):6.1f} {np.median(pw):13.2f} '
                  f'{os.getloadavg()[0]:5.1f}')
    n = np.arange(len(rows))
    ms = cpu * 1e3
    trend = np.polyfit(n, ms, 1)[0] * 1000
    first, last = np.median(ms[1000:2000]), np.median(ms[-1000:])
    print(f'last trial: refit {ms[-1]:.2f} ms CPU ({wall[-1] * 1e3:.2f} ms wall), power law '
          f'{power[-1] * 1e3:.2f} ms (target < 20 ms); median refit of the last 1000 trials '
          f'{last:.2f} ms, of trials 1000-2000 {first:.2f} ms; trend {trend:+.3f} ms per 1000 trials '
          f'(flat: ~0); max {ms.max():.1f} ms (a gliding trial moves a0: every set of its body '
          f'config is refitted); total {cpu.sum():.1f} s CPU for {len(rows)} trials')
    print(f'/analysis/stability messages: {sent} ({sent / len(rows):.1f} per trial, changed sets '
          f'only; {len(live.current)} sets in the table); power laws: {len(live.power_law_fits())}')
    t0 = time.perf_counter()
    full = {set_key(r): r for r in live.campaign.fit(se_target=live.se_target)}
    same = full.keys() == live.current.keys() and all(
        repr(full[k]) == repr(live.current[k]) for k in full)
    print(f'full refit from scratch: {time.perf_counter() - t0:.2f} s; incremental table equals it: {same}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
