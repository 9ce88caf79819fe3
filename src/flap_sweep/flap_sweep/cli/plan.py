"""flap-plan: check a sweep plan before anything moves.

    flap-plan --check plan.yaml          trial count, estimated duration; exit 1 on a bad plan
    flap-plan --check --list plan.yaml   ... and every trial in run order
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional

from flap_sweep.plan import PlanError, load_plan
from flap_sweep.plan.estimate import survey
from flap_sweep.trials import expand, repeat_and_replicate


def format_duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    if h:
        return f'{h} h {m:02d} min'
    if m:
        return f'{m} min {s:02d} s'
    return f'{s} s'


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='flap-plan', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('plan', help='the plan YAML file')
    parser.add_argument('--check', action='store_true',
                        help='validate; print the trial count and estimated duration (the default action)')
    parser.add_argument('--list', action='store_true', help='also list every trial in run order')
    args = parser.parse_args(argv)
    try:
        plan = load_plan(args.plan)
        trials = expand(plan)
    except PlanError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    info = survey(plan, trials)
    duration, steps = info['duration_s'], info['steps']
    n_flap = sum(not t.gliding for t in trials)
    n_off = sum(t.wind_off for t in trials)
    tags = [repeat_and_replicate(t.trial_id) for t in trials]
    n_sets = len({t.set_key() for t in trials})
    repeats = sum(r > 1 for r, _ in tags)
    replicated = [t for t, (_, v) in zip(trials, tags) if v > 1]
    n_rep_sets = len({t.set_key() for t in replicated})
    print(f'plan {plan.name!r} ({args.plan}): OK')
    print(f'  trials: {len(trials)} ({n_flap} flapping, {len(trials) - n_flap} gliding; '
          f'{sum(not t.wings_attached for t in trials)} body-only replicates; {n_off} wind off)')
    print(f'  estimated duration: {format_duration(duration)} ({duration:.0f} s; recording '
          f'{format_duration(info["record_s"])})')
    print(f'  matrix: {n_sets} (body, wings, U, f) sets, {len(plan.angles_rad)} angles'
          + (f' ({repeats} repeated-angle trials)' if repeats else '')
          + (f', {len(plan.exclude)} exclusion(s)' if plan.exclude else ''))
    if replicated:
        freqs = sorted({t.frequency_hz for t in replicated})
        print(f'  replicate sets: {n_rep_sets} (frequencies run again: '
              + ', '.join(f'{f:g} Hz' for f in freqs)
              + f'), {len(replicated)} trials (-v2), {len(trials) - len(replicated)} without them; '
              'flap-analyze keeps them apart for repeatability')
    wb = sorted({(t.frequency_hz, t.n_wingbeats) for t in trials if not t.gliding})
    if len({n for _, n in wb}) > 1:
        print('  wingbeats per trial: ' + ', '.join(f'{f:g} Hz: {n}' for f, n in wb))
    print(f'  loop order (outermost first): {", ".join(plan.order)}')
    print(f'  rig moves: {steps["SetWind"]} tunnel speed changes (wind-off tares included), '
          f'{steps["SetPitch"]} pitch moves, {steps["SetWingbeat"]} wingbeat changes, '
          f'{steps["Tare"]} tares, {steps["Offsets"]} wind-on offsets, '
          f'{steps["SetRig"]} rig changes (wings on/off, body)')
    d = plan.drift
    coeff = ', '.join(f'{k} {v:g}' for k, v in (('dC_M', d.max_dcm), ('dC_L', d.max_dcl)) if v is not None)
    print(f'  tare (wind off): {plan.tare.when}, post-trial {"yes" if plan.tare.post_trial else "no"}; '
          f'drift offsets {plan.tare.drift_offsets}')
    if plan.tare.brackets_trials:
        print(f'  drift: {d.max_force_n:g} N / {d.max_torque_nm:g} N m' + (f', {coeff}' if coeff else '')
              + f' -> {d.policy}; correction {d.correct}')
    if args.list:
        try:
            for i, t in enumerate(trials):
                print(f'  {i:5d}  {t.describe()}')
        except BrokenPipeError:       # `flap-plan --list plan.yaml | head`
            sys.stderr.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
