"""One-page ``summary.md`` of an analysis run: inputs, rig, trials, slopes, fits, problems."""
from __future__ import annotations

import math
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
    return [f'**Wind speed not measured** in {len(ids)} trial(s) (the tunnel reported its setpoint: '
            'wind_speed_source setpoint, or operator_setpoint when the operator confirmed without giving '
            'the display\'s reading; their coefficients use the commanded speed): '
            + ', '.join(ids[:40]) + (' ...' if len(ids) > 40 else ''), '']


def _readings(slopes: Sequence[SlopeRow], rig: Rig, options) -> list[str]:
    """How the paper's ambiguous choices were read, with both numbers where the paper has two."""
    from . import qsbe
    conv = getattr(options, 'reduced_convention', 'as_plotted')
    eff = getattr(options, 'effective_wind', 'mean')
    c0, c2_printed = qsbe.reduced_coefficients(rig.amplitude_rad, rig.span_ratio, convention='small_angle')
    _, c2_table = qsbe.reduced_coefficients(rig.amplitude_rad, rig.span_ratio, convention='table')
    if getattr(options, 'a0_weighting', 'mean') == 'mean':
        a0_text = 'plain mean of the gliding sets (the lab)'
    else:
        a0_text = 'inverse-variance weighted mean of the gliding sets (--a0-weighted)'
    if getattr(options, 'weighted_power_law', False):
        fit_text = 'weighted by 1/SE^2 (--weighted-fit)'
    else:
        fit_text = 'unweighted least squares (the lab: fit(..., power2))'
    if conv == 'as_plotted':
        reduced_text = (f'the printed a0 ({c0:.2f} + {c2_printed:.2f} St^2) with Table 1\'s St (default: the '
                        'paper\'s dashed line, -0.12 St^2 - 0.028 at a0 = -0.030/deg, as compareStabilityUI.m '
                        'draws it; `--reduced-convention small_angle` for the model\'s own St_sa inside)')
    else:
        reduced_text = (f'the model\'s small-angle St_sa inside, Table 1\'s St outside (= {c0:.2f} + {c2_table:.2f} St^2 '
                        'in Table 1\'s St; `--reduced-convention small_angle`; the default is the printed line)')
    a0s = sorted({s.a0_per_rad for s in slopes if math.isfinite(s.a0_per_rad)})
    if a0s:
        a0 = a0s[0] * PER_DEG
        reduced_text += (f'. With this campaign\'s a0 = {a0:.4f}/deg the St^2 term is {a0 * c2_printed:.3f} St^2 '
                         f'(as plotted) vs {a0 * c2_table:.3f} St^2 (small-angle St inside) per degree; '
                         'the paper: -0.12 vs -0.130')
    if eff == 'rms':
        eff_text = ('the RMS over span and cycle, eq. 12\'s closed form (`--effective-wind rms`; the default '
                    'is the mean)')
    else:
        eff_text = ('the mean |u_eff| over span and cycle by quadrature, as the lab divides by mean(u_rel, "all") '
                    '(default; `--effective-wind rms` for eq. 12\'s closed form, 3.8 % higher at St 0.52); the grey '
                    'model curves use the same u_eff')
    if getattr(options, 'wind_off_subtract', False):
        off_text = 'subtracted from the matching wind-on trials (--subtract-wind-off)'
    else:
        off_text = 'not subtracted (--subtract-wind-off removes the wings gravity/inertia bias)'
    out = ['## Readings of the paper used here', '',
           f'- a0 (the gliding slope that scales the model): {a0_text}.',
           f'- Power law a St^b + c: {fit_text}, pooled over wind speeds, St = 0 excluded; the same fit '
           'of the full QSBE model at the same (U, f) points.',
           f'- Reduced model: {reduced_text}.',
           f'- Effective wind of the grey points (slope_eff): {eff_text}.',
           f'- Wind-off (U = 0) trials: mean wrench only; {off_text}.',
           f'- Gains over the fixed wing (the text\'s 11-63 % at St 0.2-0.4): {_gains(rig)}.',
           '- Replicate sets (-v2 trial ids, the lab\'s "2 Hz v2"): kept out of the stability sets and the '
           'power laws (compareStabilityUI.m\'s freqs(1:end-2)); compared with the first run under '
           'Repeatability.',
           '- SE(C_M_AC): `cm_ac_se_paper` is the paper\'s (per-trial SDs across wingbeats through eq. 13); '
           '`cm_ac_se` the regression-based one (scatter about the mean and x_AC\'s error); the figures draw '
           'the paper\'s.',
           '- Figures: slope_vs_strouhal draws the data (red, by U), the same slopes by u_eff (grey), the '
           'QSBE full (solid) and reduced (dashed) curves by U (black) and by u_eff (grey), the band of a0 +- 1 SE '
           'on the full curve, and both power laws.']
    if not rig.sensor_aligned:
        deg = ', '.join(format(math.degrees(v), '.3f') for v in rig.sensor_rpy_rad)
        out.append(f'- Sensor mounting: wrenches rotated into the body frame by sensor_rpy_rad = [{deg}] deg '
                   '(roll, pitch, yaw).')
    return out + ['']


def _gains(rig: Rig) -> str:
    """The reduced model's gain over the fixed wing at St 0.2 and 0.4, in both conventions."""
    from . import qsbe
    parts = []
    for conv, name in (('small_angle', 'small-angle St inside (the text\'s convention)'),
                       ('as_plotted', 'the printed 0.93 + 3.95 St^2 with Table 1\'s St (the figure\'s)')):
        g = [float(qsbe.slope_factor_reduced(st, rig.amplitude_rad, rig.span_ratio, convention=conv)) - 1
             for st in (0.2, 0.4)]
        parts.append(f'{g[0] * 100:.0f}-{g[1] * 100:.0f} % with {name}')
    return '; '.join(parts)


def _provenance(prov) -> list[str]:
    if prov is None:
        return []
    out = ['## Where the data came from', '']
    if prov.simulated:
        out += [f'**{prov.banner()}** -- these are not measurements of the rig; every figure says so.', '']
    names = {'daq_backend': 'DAQ backend (/ft/status)', 'sensor_serial': 'F/T sensor serial',
             'cal_file': 'calibration file', 'motor_backend': 'wingbeat motor backend',
             'pitch_backend': 'pitch (AoA) backend', 'fan_backend': 'tunnel fan backend',
             'wind_source_node': 'tunnel node wind_source', 'wind_speed_source': 'wind-speed source of the trials'}
    for k, v in prov.values.items():
        out.append(f'- {names.get(k, k)}: {", ".join(v) or "unknown"}')
    if prov.n_not_measured:
        out.append(f'- **{prov.n_not_measured} trial(s) with a wind speed that was not measured** '
                   '(setpoint / operator_setpoint)')
    out.append('- per trial: trials.csv / trials.mat columns daq_backend, sensor_serial, cal_file, '
               'motor_backend, pitch_backend, fan_backend, wind_speed_source')
    out += [f'- {n}' for n in getattr(prov, 'notes', ())]
    return out + ['']


def render_summary(*, bags: Sequence[str], rig: Rig, rig_source: str, rows: Sequence[TrialRow],
                   slopes: Sequence[SlopeRow], power_fits, problems: Sequence[str],
                   figures: Sequence, counts: dict, options=None,
                   skipped_figures: Sequence[tuple[str, str]] = (), provenance=None, tables=None,
                   settle: Sequence[str] = ()) -> str:   # settle: settle_check.settle_lines()[0]
    valid = [r for r in rows if r.valid]
    invalid = [r for r in rows if not r.valid]
    wings = [r for r in valid if r.wings_attached]
    sim_line = ([f'**{provenance.banner()}**', ''] if provenance is not None and provenance.simulated else [])
    lines = ['# flap-analyze summary', '', *sim_line,
             f'Inputs: {len(bags)} bag(s): ' + ', '.join(f'`{b}`' for b in bags), '',
             'Messages read: ' + ', '.join(f'{t} {n}' for t, n in counts.items()), '',
             f'Rig ({rig_source}): c = {rig.chord_m} m, l = {rig.span_m} m, R = {rig.tip_radius_m} m, '
             f'theta_m = {math.degrees(rig.amplitude_rad):.4g} deg, S = {rig.wing_area_m2} m^2, '
             f'LE offset = {rig.le_offset_m} m', '',
             f'Trials: {len(rows)} ({len(valid)} valid, {len(invalid)} invalid); wings-on '
             f'{len(wings)}, body-only {len(valid) - len(wings)}, body-subtracted '
             f'{sum(r.body_subtracted for r in valid)}, wind-off {sum(r.wind_off for r in valid)}.', '',
             *_provenance(provenance),
             *_wind_not_measured(rows),
             *settle,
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
    from .fits import per_degree
    data_fits = getattr(power_fits, 'data', power_fits)
    qsbe_fits = getattr(power_fits, 'qsbe', {})
    how = 'weighted' if getattr(power_fits, 'weighted', False) else 'unweighted'
    for (cfg, sub), fit in sorted(data_fits.items()):
        lines.append(f'Power law ({cfg}{"" if sub else ", no body subtraction"}), experiment, {how}: '
                     f'd C_M_LE/d alpha = {per_degree(fit)} per deg ({fit.n} flapping sets)'
                     + ('; b sits on its bound, so these points do not determine the exponent.'
                        if fit.b_at_bound else '.'))
        model = qsbe_fits.get((cfg, sub))
        if model is not None:
            lines.append(f'Power law ({cfg}{"" if sub else ", no body subtraction"}), full QSBE at the same (U, f): '
                         f'd C_M_LE/d alpha = {per_degree(model)} per deg.')
    lines.append('(The paper, half body, subtracted: experiment -0.087 St^1.66 - 0.027, QSBE -0.082 St^1.77 - 0.028 per deg.)')
    lines += [''] + _readings(slopes, rig, options)
    if tables is not None:
        from .report_tables import summary_lines
        lines += summary_lines(tables, slopes)
    lines += ['## Figures', '']
    lines += [f'- `{f.name}`: {getattr(f, "caption", "")}' for f in figures]
    lines += [f'- not drawn: `{name}` ({why})' for name, why in skipped_figures]
    lines += ['', f'## Problems ({len(problems)})', '']
    lines += [f'- {p}' for p in problems[:40]] or ['- none']
    if len(problems) > 40:
        lines.append(f'- ... and {len(problems) - 40} more (see problems.txt)')
    return '\n'.join(lines) + '\n'
