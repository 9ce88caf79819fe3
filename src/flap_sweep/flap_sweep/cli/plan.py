"""flap-plan: check a sweep plan before anything moves.

    flap-plan --check plan.yaml          trial count, estimated duration and where the hours
                                         go; exit 1 on a bad plan
    flap-plan --check --list plan.yaml   ... and every trial in run order
    flap-plan --compare A.yaml B.yaml    two protocols side by side: tunnel time by kind of step
                                         and the expected SE of each set's slope
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional

from flap_sweep.plan import PlanError, load_plan
from flap_sweep.plan.estimate import survey
from flap_sweep.plan.protocol_cost import (KINDS, NoiseModel, expected_wingbeats, slope_se_by_set,
                                           stop_rule_notes, time_by_kind)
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


def _hours_table(columns: list[tuple[str, dict]]) -> list[str]:
    """Rows of tunnel time by kind, one column per protocol, hours and share of the total."""
    kinds = list(KINDS) + sorted({k for _, c in columns for k in c if k.startswith('settle:')})
    rows = [f'    {"":22s}' + ''.join(f'{name:>24s}' for name, _ in columns)] if len(columns) > 1 else []
    for k in kinds + ['total']:
        if all(c.get(k, 0.0) == 0.0 for _, c in columns):
            continue
        label = ('  ' + k.split(':', 1)[1]) if k.startswith('settle:') else k
        cells = ''.join(f'{format_duration(c.get(k, 0.0)):>15s} ({100 * c.get(k, 0.0) / c["total"]:4.1f} %)'
                        for _, c in columns)
        rows.append(f'    {label:22s}{cells}')
    return rows


def _load(path: str):
    plan = load_plan(path)
    return plan, expand(plan)


def compare(path_a: str, path_b: str, noise: NoiseModel) -> int:
    """Print two protocols side by side; 1 on a bad plan."""
    try:
        (plan_a, trials_a), (plan_b, trials_b) = _load(path_a), _load(path_b)
    except PlanError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    ta, tb = time_by_kind(plan_a, trials_a, noise=noise), time_by_kind(plan_b, trials_b, noise=noise)
    print(f'A = {plan_a.name!r} ({path_a}): {len(trials_a)} trials, {format_duration(ta["total"])}')
    print(f'B = {plan_b.name!r} ({path_b}): {len(trials_b)} trials, {format_duration(tb["total"])}'
          f' = {100 * tb["total"] / ta["total"]:.1f} % of A')
    print('  tunnel time by kind of step:')
    for row in _hours_table([('A', ta), ('B', tb)]):
        print(row)
    se_a, se_b = slope_se_by_set(plan_a, trials_a, noise), slope_se_by_set(plan_b, trials_b, noise)
    common = sorted(k for k in se_a.keys() & se_b.keys()
                    if se_a[k] == se_a[k] and se_b[k] == se_b[k])      # both finite
    only_a, only_b = sorted(se_a.keys() - se_b.keys()), sorted(se_b.keys() - se_a.keys())
    print(f'  expected slope SE under the noise model: {noise.describe()}')
    print(f'    sets in both: {len(common)} with a slope; only in A: {len(only_a)}; only in B: {len(only_b)}')
    if common:
        ratios = sorted((se_b[k] / se_a[k], k) for k in common)
        med = ratios[len(ratios) // 2][0]
        print(f'    SE(B) / SE(A): median {med:.3f}, from {ratios[0][0]:.3f} to {ratios[-1][0]:.3f}')
        for r, (body, wings, u, f) in ratios[::-1][:5]:
            print(f'      {body} {"wings" if wings else "body-only"} U {u:g} m/s f {f:g} Hz: '
                  f'SE {se_a[(body, wings, u, f)]:.2e} -> {se_b[(body, wings, u, f)]:.2e} /deg ({r:.3f})')
    for name, keys in (('A', only_a), ('B', only_b)):
        for body, wings, u, f in keys[:5]:
            print(f'    only in {name}: {body} {"wings" if wings else "body-only"} U {u:g} m/s f {f:g} Hz')
    return 0


def main(argv: Optional[list[str]] = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:          # `flap-plan --check plan.yaml | head`
        sys.stderr.close()
        return 0


def _main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='flap-plan', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('plan', nargs='?', help='the plan YAML file')
    parser.add_argument('--check', action='store_true',
                        help='validate; print the trial count and estimated duration (the default action)')
    parser.add_argument('--list', action='store_true', help='also list every trial in run order')
    parser.add_argument('--compare', nargs=2, metavar=('A.yaml', 'B.yaml'),
                        help='put two protocols side by side (tunnel time, expected slope SEs)')
    noise = NoiseModel()
    for name, help_ in (('sigma_cycle_nm', 'wingbeat-to-wingbeat scatter of the cycle-averaged '
                         'pitch moment [N m]'),
                        ('sigma_glide_nm', 'scatter of the gliding moment [N m]'),
                        ('tau_glide_s', 'its correlation time [s]'),
                        ('sigma_offset_nm', 'what a tare or offset leaves per trial [N m]')):
        parser.add_argument('--' + name.replace('_', '-'), type=float, default=getattr(noise, name),
                            help=f'noise model for --compare: {help_} (default %(default)g, assumed)')
    args = parser.parse_args(argv)
    if args.compare:
        model = NoiseModel(args.sigma_cycle_nm, args.sigma_glide_nm, args.tau_glide_s,
                           args.sigma_offset_nm)
        for name in ('sigma_cycle_nm', 'sigma_glide_nm', 'tau_glide_s', 'sigma_offset_nm'):
            if not (getattr(model, name) >= 0 and getattr(model, name) < float('inf')):
                parser.error(f'--{name.replace("_", "-")} must be a finite number >= 0')
        return compare(args.compare[0], args.compare[1], model)
    if not args.plan:
        parser.error('give a plan (flap-plan --check plan.yaml) or --compare A.yaml B.yaml')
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
    noise = NoiseModel()
    if plan.stop:
        n_exp = [expected_wingbeats(plan, t, noise) for t in trials if not t.gliding]
        print(f'  stopping rules: {len(plan.stop)}; a window is expected to stop after '
              f'{sum(n_exp) / max(len(n_exp), 1):.0f} wingbeats on average under the noise model '
              f'({noise.describe()}); the hours below assume it')
        for note in stop_rule_notes(plan, trials):
            print(f'  note: {note}')
    print('  where the hours go:')
    for row in _hours_table([('', time_by_kind(plan, trials, noise=noise if plan.stop else None))]):
        print(row)
    if args.list:
        for i, t in enumerate(trials):
            print(f'  {i:5d}  {t.describe()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
