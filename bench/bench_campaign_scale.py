#!/usr/bin/env python3
"""Live refit cost at the paper's size: 14,112 TrialRows through LiveAnalysis, one at a time.

No samples: each trial of the paper plan (src/flap_sweep/plans/paper-populate.yaml, in the plan's order)
becomes a TrialRow with synthetic coefficients (a slope per set, noise), fed to
``LiveAnalysis.add_rows`` as the live node does after each reduced trial: campaign add, replicate
matching, body subtraction, refit of the touched sets, power-law refit of the touched groups.
Prints the per-trial refit time along the campaign (it must stay flat) by kind of trial
(wings-on flapping, gliding, body-only), at the last trial of each kind (target < 20 ms), then
checks that the incremental table equals a full refit bit for bit.

    python bench/bench_campaign_scale.py [--plan src/flap_sweep/plans/paper-populate.yaml] [--every 1000]
"""
from __future__ import annotations

import argparse
import gc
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


KINDS = ('wings-on flapping', 'wings-on gliding', 'body-only flapping', 'body-only gliding', 'wind off')


def kind_of(row) -> str:
    if row.nominal_wind_speed_mps == 0:
        return KINDS[4]
    return KINDS[(0 if row.wings_attached else 2) + (row.frequency_hz == 0)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--plan', default=str(ROOT / 'src/flap_sweep/plans/paper-populate.yaml'))
    p.add_argument('--every', type=int, default=1000, help='print a line every this many trials')
    p.add_argument('--shuffle', action='store_true', help='feed the trials in a random order (worst case '
                   'for caches: every set grows at once)')
    args = p.parse_args()
    from flap_analysis.live_analysis import LiveAnalysis, set_key

    rows = rows_of_plan(Path(args.plan))
    if args.shuffle:
        np.random.default_rng(1).shuffle(rows)
    kinds = np.array([KINDS.index(kind_of(r)) for r in rows])
    live = LiveAnalysis(se_target_per_rad=0.05 / (math.pi / 180))
    wall, cpu, power = (np.empty(len(rows)) for _ in range(3))
    sent = 0
    gc_ms = np.zeros(len(rows))           # time in the garbage collector during each trial
    gc_t0 = [0.0]
    k_now = [0]

    def on_gc(phase, info):
        if phase == 'start':
            gc_t0[0] = time.process_time()
        else:
            gc_ms[k_now[0]] += (time.process_time() - gc_t0[0]) * 1e3
    gc.callbacks.append(on_gc)
    load0 = os.getloadavg()
    print(f'{len(rows)} trials from {args.plan}{" (shuffled)" if args.shuffle else " (plan order)"}; '
          f'load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} at start on {os.cpu_count()} cores '
          '(wall times grow with the load of this shared machine: the CPU time of this process is the figure)')
    print('refit = LiveAnalysis.add_rows (campaign add, replicates, subtraction, set refits, a0); '
          'power = power_law_fits (only groups whose St/slope/SE changed); CPU ms, median over the bin')
    head = ' '.join(f'{k.split()[0][:4]}-{k.split()[1][:4]:>5}' for k in KINDS[:4])
    print(f'{"trials":>7} | refit median by kind: {head} | {"all p99":>7} {"max":>6} | '
          f'{"power med":>9} {"p99":>6} | {"wall med":>8} | {"load":>5}')
    for k, row in enumerate(rows):
        k_now[0] = k
        t0, c0 = time.perf_counter(), time.process_time()
        changed, _ = live.add_rows([row])
        wall[k], cpu[k] = time.perf_counter() - t0, time.process_time() - c0
        c0 = time.process_time()
        live.power_law_fits()
        power[k] = time.process_time() - c0
        sent += len(changed)
        if (k + 1) % args.every == 0 or k + 1 == len(rows):
            sl = slice(max(0, k + 1 - args.every), k + 1)
            c, w, pw, kk = cpu[sl] * 1e3, wall[sl] * 1e3, power[sl] * 1e3, kinds[sl]
            by = ' '.join(f'{np.median(c[kk == i]):10.2f}' if np.any(kk == i) else f'{"-":>10}'
                          for i in range(4))
            print(f'{k + 1:7d} | {"":21} {by} | {np.percentile(c, 99):7.2f} {c.max():6.1f} | '
                  f'{np.median(pw):9.2f} {np.percentile(pw, 99):6.1f} | {np.median(w):8.2f} | '
                  f'{os.getloadavg()[0]:5.1f}')
    ms, pms = cpu * 1e3, power * 1e3
    n = np.arange(len(rows))
    print('per kind (CPU ms): count, at the last trial of the kind (refit + power), median and p99 '
          'of the last 1000 of the kind, of its first 1000 after 1000 trials, trend per 1000 trials')
    ok = True
    for i, name in enumerate(KINDS):
        idx = np.flatnonzero(kinds == i)
        if idx.size == 0:
            continue
        last = idx[-1]
        tail, early = idx[-1000:], idx[(idx >= 1000)][:1000]
        trend = np.polyfit(n[idx], ms[idx], 1)[0] * 1000 if idx.size > 1 else math.nan
        at_last = ms[last] + pms[last]
        ok &= at_last < 20
        print(f'  {name:19} {idx.size:6d}  last (#{last + 1}): {ms[last]:6.2f} + {pms[last]:5.2f} = '
              f'{at_last:6.2f} ms {"< 20 ok" if at_last < 20 else ">= 20 FAIL"} | last 1000: '
              f'{np.median(ms[tail]):6.2f} p99 {np.percentile(ms[tail], 99):6.2f} | early: '
              f'{np.median(ms[early]) if early.size else math.nan:6.2f} | trend {trend:+.3f}')
    gc.callbacks.remove(on_gc)
    worst = int(ms[1:].argmax()) + 1
    print('the curve is a sawtooth, not a rise with n: a refit costs what its (body config, f) group '
          'holds, which fills while a body config is swept and starts again at the next one')
    print(f'whole campaign: first trial {ms[0]:.1f} ms (imports, first use), then max refit {ms[worst]:.1f} '
          f'ms (trial #{worst + 1}, {kind_of(rows[worst])}), max refit + power {(ms + pms)[1:].max():.1f} ms; total '
          f'{cpu.sum():.1f} s refit + {power.sum():.1f} s power CPU for {len(rows)} trials')
    no_gc = ms - gc_ms
    print(f'garbage collector: {gc_ms.sum() / 1e3:.2f} s in all, {int((gc_ms > 5).sum())} trials with a '
          f'pause > 5 ms (max {gc_ms.max():.1f} ms, {gc_ms[worst]:.1f} ms of the worst trial); max refit '
          f'without its GC time {no_gc[1:].max():.1f} ms')
    print(f'/analysis/stability messages: {sent} ({sent / len(rows):.1f} per trial, changed sets '
          f'only; {len(live.current)} sets in the table); power laws: {len(live.power_law_fits())}')
    t0 = time.perf_counter()
    full = {set_key(r): r for r in live.campaign.fit(se_target=live.se_target)}
    same = full.keys() == live.current.keys() and all(
        repr(full[k]) == repr(live.current[k]) for k in full)
    print(f'full refit from scratch: {time.perf_counter() - t0:.2f} s; incremental table equals it '
          f'bit for bit (repr of every SlopeRow): {same}')
    load1 = os.getloadavg()
    print(f'load average at end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}; target met (< 20 ms at the '
          f'last trial of every kind): {ok}')
    return 0 if same and ok else 1


if __name__ == '__main__':
    sys.exit(main())
