"""One-page ``summary.md`` of an analysis run: inputs, rig, trials, slopes, fits, problems."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from flap_common.rig import Rig

from .records import SlopeRow, TrialRow

PER_DEG = math.pi / 180.0


def _g(x: float, fmt: str = '.4g') -> str:
    return 'nan' if not math.isfinite(x) else format(x, fmt)


def _wind_not_measured(rows: Sequence[TrialRow]) -> list[str]:
    ids = [r.trial_id for r in rows if r.wind_speed_note]
    if not ids:
        return []
    return [f'**Wind speed not measured** in {len(ids)} trial(s) (the tunnel reported its setpoint, '
            'wind_source setpoint; their coefficients use the commanded speed): '
            + ', '.join(ids[:40]) + (' ...' if len(ids) > 40 else ''), '']


def render_summary(*, bags: Sequence[str], rig: Rig, rig_source: str, rows: Sequence[TrialRow],
                   slopes: Sequence[SlopeRow], power_fits: dict, problems: Sequence[str],
                   figures: Sequence[Path], counts: dict) -> str:
    valid = [r for r in rows if r.valid]
    invalid = [r for r in rows if not r.valid]
    wings = [r for r in valid if r.wings_attached]
    lines = ['# flap-analyze summary', '',
             f'Inputs: {len(bags)} bag(s): ' + ', '.join(f'`{b}`' for b in bags), '',
             'Messages read: ' + ', '.join(f'{t} {n}' for t, n in counts.items()), '',
             f'Rig ({rig_source}): c = {rig.chord_m} m, l = {rig.span_m} m, R = {rig.tip_radius_m} m, '
             f'theta_m = {math.degrees(rig.amplitude_rad):.4g} deg, S = {rig.wing_area_m2} m^2, '
             f'LE offset = {rig.le_offset_m} m', '',
             f'Trials: {len(rows)} ({len(valid)} valid, {len(invalid)} invalid); wings-on '
             f'{len(wings)}, body-only {len(valid) - len(wings)}, body-subtracted '
             f'{sum(r.body_subtracted for r in valid)}.', '',
             *_wind_not_measured(rows),
             '## Stability slopes (per degree; QSBE given a0 from the gliding sets)', '',
             '| config | sub | U [m/s] | f [Hz] | St | n | slope | SE | QSBE full | QSBE red. | x_ac [c] | C_M_AC |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for s in slopes:
        lines.append(f'| {s.body_config} | {"y" if s.body_subtracted else "n"} | {s.wind_speed_mps:g} | '
                     f'{s.frequency_hz:g} | {_g(s.strouhal, ".3f")} | {s.n_angles} | '
                     f'{_g(s.slope_per_rad * PER_DEG)} | {_g(s.slope_se_per_rad * PER_DEG, ".2g")} | '
                     f'{_g(s.qsbe_full_per_rad * PER_DEG)} | {_g(s.qsbe_reduced_per_rad * PER_DEG)} | '
                     f'{_g(s.x_ac_chord, ".3f")} | {_g(s.cm_ac)} |')
    if not slopes:
        lines.append('| (no set could be fitted) |||||||||||| ')
    lines.append('')
    for (cfg, sub), fit in sorted(power_fits.items()):
        lines.append(f'Power law ({cfg}{"" if sub else ", no body subtraction"}): d C_M_LE/d alpha = '
                     f'{fit.a * PER_DEG:.3g} St^{fit.b:.2f} {fit.c * PER_DEG:+.3g} per deg '
                     f'({fit.n} flapping sets)'
                     + ('; b sits on its bound, so these points do not determine the exponent.'
                        if fit.b_at_bound else '.'))
    lines += ['', '## Figures', ''] + [f'- `{p.name}`' for p in figures]
    lines += ['', f'## Problems ({len(problems)})', '']
    lines += [f'- {p}' for p in problems[:40]] or ['- none']
    if len(problems) > 40:
        lines.append(f'- ... and {len(problems) - 40} more (see problems.txt)')
    return '\n'.join(lines) + '\n'
