"""paper_tables.Tables as CSV files and as summary.md sections (per degree where a slope is)."""
from __future__ import annotations

import math
from pathlib import Path

from .outputs import write_table_csv

PER_DEG = math.pi / 180.0


def _g(x, fmt: str = '.4g') -> str:
    return 'nan' if not (isinstance(x, (int, float)) and math.isfinite(x)) else format(x, fmt)


def _name(key: tuple) -> str:
    return f'{key[0]}{"" if key[1] else ", no body subtraction"}'


def law_records(tables) -> list[dict]:
    out = []
    for lr in tables.laws:
        for what, m in (('experiment', lr.data), ('qsbe_full', lr.model)):
            if m is None:
                continue
            rec = {'body_config': lr.key[0], 'body_subtracted': lr.key[1], 'law': what, 'n': m.n,
                   'level': m.level, 'distribution': m.distribution}
            for p, scale in (('a', PER_DEG), ('b', 1.0), ('c', PER_DEG)):
                iv = getattr(m, p)
                unit = '_per_deg' if scale != 1.0 else ''
                rec.update({f'{p}{unit}': iv.value * scale, f'{p}_se{unit}': iv.se * scale,
                            f'{p}_lo{unit}': iv.lo * scale, f'{p}_hi{unit}': iv.hi * scale})
            rec.update({'b_eq_2_t': m.b2_t, 'b_eq_2_p': m.b2_p, 'b_at_bound': m.b_at_bound,
                        'a0_per_deg': lr.a0 * PER_DEG, 'a0_se_per_deg': lr.a0_se * PER_DEG})
            if what == 'experiment':
                rec.update({'chi2_vs_qsbe': lr.agreement.chi2, 'chi2_dof': lr.agreement.dof,
                            'chi2_p': lr.agreement.p})
                if lr.comparison is not None:
                    rec.update({f'{p}_vs_model_z': z for p, z in zip('abc', lr.comparison.z)})
                    rec.update({f'{p}_vs_model_p': z for p, z in zip('abc', lr.comparison.p)})
            out.append(rec)
    cols: list[str] = []
    for r in out:
        cols += [k for k in r if k not in cols]
    return [{c: r.get(c, math.nan) for c in cols} for r in out]


def write_tables(out: Path, tables) -> list[Path]:
    written = [write_table_csv(out / 'power_laws.csv', law_records(tables))]
    reps = [{'body_config': r.body_config, 'body_subtracted': r.body_subtracted, 'wind_speed_mps': r.wind_speed_mps,
             'frequency_hz': r.frequency_hz, 'replicate': r.replicate,
             'slope_first_per_deg': r.slope_first * PER_DEG, 'slope_replicate_per_deg': r.slope_rep * PER_DEG,
             'diff_per_deg': r.diff * PER_DEG, 'diff_se_per_deg': r.diff_se * PER_DEG, 'z': r.z,
             'n_pairs': r.n_pairs, 'rms_cm_diff': r.rms_cm_diff, 'trial_sd_between_runs': r.trial_sd,
             'within_trial_se': r.within_se} for r in tables.repeats]
    written.append(write_table_csv(out / 'repeatability.csv', reps, None if reps else (
        'body_config', 'wind_speed_mps', 'frequency_hz', 'replicate', 'diff_per_deg', 'z')))
    written.append(write_table_csv(out / 'uncertainty_budget.csv', tables.budget, None if tables.budget else (
        'body_config', 'wind_speed_mps', 'frequency_hz')))
    stab = [{'body_config': s.key[0], 'body_subtracted': s.key[1], 'x_ac_at_st0_chord': s.x0,
             'x_ac_per_st_chord': s.x1, 'x_com_chord': xc, 'stabilising_st': st, 'stabilising_st_se': se}
            for s in tables.stabilising for xc, st, se in s.points]
    written.append(write_table_csv(out / 'stabilising_st.csv', stab, None if stab else (
        'body_config', 'x_com_chord', 'stabilising_st')))
    return written


def summary_lines(tables, slopes) -> list[str]:
    L = ['## Power laws with 95 % intervals (per degree)', '',
         '| group | law | n | a [95 %] | b [95 %] | c [95 %] | b = 2: t, p |',
         '|---|---|---|---|---|---|---|']
    for lr in tables.laws:
        for what, m in (('experiment', lr.data), ('QSBE full (a, c carry a0\'s SE)', lr.model)):
            if m is None:
                continue

            def cell(p, scale):
                iv = getattr(m, p)
                return f'{_g(iv.value * scale, ".4f")} [{_g(iv.lo * scale, ".4f")}, {_g(iv.hi * scale, ".4f")}]'
            L.append(f'| {_name(lr.key)} | {what} | {m.n} | {cell("a", PER_DEG)} | {cell("b", 1.0)} | '
                     f'{cell("c", PER_DEG)} | {_g(m.b2_t, ".2f")}, {_g(m.b2_p, ".3g")} |')
    L.append('')
    for lr in tables.laws:
        ag = lr.agreement
        L.append(f'- {_name(lr.key)}: a0 = {_g(lr.a0 * PER_DEG, ".4f")} +- {_g(lr.a0_se * PER_DEG, ".4f")}/deg '
                 f'(SE; the QSBE band is a0 +- SE times the model factor, `qsbe_full_se_per_deg`). Data vs the '
                 f'full QSBE at every flapping set: chi2 = {_g(ag.chi2, ".1f")} on {ag.dof} sets, p = {_g(ag.p, ".3g")} '
                 '(slope SEs and a0\'s common SE).' + (
                     ' Data law vs model law, z (p): ' + ', '.join(
                         f'{p} {_g(z, ".2f")} ({_g(pp, ".2g")})' for p, z, pp in
                         zip('abc', lr.comparison.z, lr.comparison.p)) + '.' if lr.comparison else ''))
    L += ['', 'Intervals: unweighted fits use Student t on n - 3 dof with the residual-scaled covariance '
          '(MATLAB\'s confint of a power2 fit); SE-weighted fits (`--weighted-fit`) the normal quantile '
          '(absolute covariance). The live node fits its power law the same way (unweighted).', '']
    L += ['## Static-margin family and the stabilising St (Fig. grand_stability b, path ii)', '',
          'About a CoM at static margin x~ = x_AC - x_CoM the slope is -x~ dC_N/dalpha '
          '(`sm_slope_per_deg` per set: the family of lines through the AC). x_AC(St) fitted '
          'linearly; a CoM at x_CoM turns stable where x_AC(St) passes it:', '']
    for s in tables.stabilising:
        pts = '; '.join(f'x_CoM = {xc:.3f} c -> St* = {st:.3f} +- {se:.3f}' for xc, st, se in s.points)
        L.append(f'- {_name(s.key)}: x_AC = {s.x0:.3f} + {s.x1:.3f} St (chords); {pts or "x_AC does not move"}')
    if not tables.stabilising:
        L.append('- (fewer than 3 flapping sets with an aerodynamic centre)')
    L += ['', '## Trim (eqs. 14-15: C_M_AC = x~ C_L)', '',
          '| config | U | f | St | dC_L/dalpha [1/deg] | C_L(0) | C_M_AC +- SE (paper) | stable trim (C_M_AC > 0) |',
          '|---|---|---|---|---|---|---|---|']
    for s in slopes:
        ex = s.extra
        if not s.body_subtracted and any(x.body_subtracted and x.body_config == s.body_config for x in slopes):
            continue
        se = float(ex.get('cm_ac_se_paper', math.nan))
        ok = 'yes' if math.isfinite(s.cm_ac) and s.cm_ac > 0 else 'no'
        L.append(f'| {s.body_config} | {s.wind_speed_mps:g} | {s.frequency_hz:g} | {_g(s.strouhal, ".3f")} | '
                 f'{_g(float(ex.get("cl_slope_per_rad", math.nan)) * PER_DEG)} | {_g(float(ex.get("cl0", math.nan)))} | '
                 f'{_g(s.cm_ac)} +- {_g(se, ".2g")} | {ok} |')
    L += ['', '## Quasi-static check and Reynolds number per set', '',
          '| config | U | f | Re | k_LE [N m/rad] | I for f/f_n >= 10 [kg m^2] | f / f_n |', '|---|---|---|---|---|---|---|']
    for s in slopes:
        if not s.body_subtracted and any(x.body_subtracted and x.body_config == s.body_config for x in slopes):
            continue
        ex = s.extra
        L.append(f'| {s.body_config} | {s.wind_speed_mps:g} | {s.frequency_hz:g} | {_g(float(ex.get("reynolds", math.nan)), ".0f")} | '
                 f'{_g(float(ex.get("stiffness_le_nm_per_rad", math.nan)), ".3g")} | '
                 f'{_g(float(ex.get("inertia_qs_min_kgm2", math.nan)), ".3g")} | {_g(float(ex.get("f_over_fn", math.nan)), ".3g")} |')
    L += ['', 'Re = rho U c / mu (mu = 1.81e-5 Pa s). f_n = sqrt(k / I) / 2 pi as calc_nat_freq.m, CoM at '
          'the LE; `--pitch-inertia` gives f / f_n (a warning where < 10, the paper\'s criterion).', '']
    L += ['## Repeatability of the replicate sets (-v2, the lab\'s "2 Hz v2" / "4 Hz v2")', '']
    if tables.repeats:
        L += ['| config | U | f | slope first / v2 [1/deg] | diff +- SE | z | pairs | RMS dC_M | trial SD between runs | within-trial SE |',
              '|---|---|---|---|---|---|---|---|---|---|']
        for r in tables.repeats:
            L.append(f'| {r.body_config} | {r.wind_speed_mps:g} | {r.frequency_hz:g} | {_g(r.slope_first * PER_DEG)} / '
                     f'{_g(r.slope_rep * PER_DEG)} | {_g(r.diff * PER_DEG, ".2g")} +- {_g(r.diff_se * PER_DEG, ".2g")} | '
                     f'{_g(r.z, ".2f")} | {r.n_pairs} | {_g(r.rms_cm_diff, ".2g")} | {_g(r.trial_sd, ".2g")} | '
                     f'{_g(r.within_se, ".2g")} |')
    else:
        L.append('- no replicate (-v2) sets in these bags (plans/paper.yaml runs 2 and 4 Hz twice)')
    L += ['', '## Uncertainty budget per set (coefficient units)', '',
          '| config | U | f | q [Pa] | U scatter -> slope [1/deg] | rho scatter -> slope | sensor -> C_M | drift -> C_M | within-trial SE C_M | slope SE [1/deg] |',
          '|---|---|---|---|---|---|---|---|---|---|']
    for b in tables.budget:
        L.append(f'| {b["body_config"]} | {b["wind_speed_mps"]:g} | {b["frequency_hz"]:g} | {_g(b["q_pa"], ".3g")} | '
                 f'{_g(b["slope_from_u_per_deg"], ".2g")} | {_g(b["slope_from_rho_per_deg"], ".2g")} | '
                 f'{_g(b["cm_sensor"], ".2g")} | {_g(b["cm_drift"], ".2g")} | {_g(b["cm_within_se"], ".2g")} | '
                 f'{_g(b["slope_se_per_deg"], ".2g")} |')
    if tables.budget:
        L.append('')
        L.append(f'Sensor: {tables.budget[0]["sensor_basis"]} over q S c. U and rho: the relative scatter over the '
                 'set\'s trials, which scales the coefficients by 2 dU/U and drho/rho. Drift: the median |Ty after - '
                 'Ty before| of the trials\' drift offsets over q S c.')
    return L + ['']
