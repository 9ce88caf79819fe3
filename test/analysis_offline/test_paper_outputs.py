"""flap-analyze's paper outputs on synthetic campaigns with a known truth: --figures paper,
the .mat files, both readings per set, and the wind-off subtraction (issue 12)."""
import csv
import math
import subprocess
from dataclasses import replace

import numpy as np
import pytest

import truth
from flap_analysis.trialspec import TrialSpec
from rosproc import executable
from support.synthetic import SyntheticTrial, campaign_trials, write_campaign

ANALYZE = executable('flap_analysis', 'flap_analyze')
QSBE = executable('flap_analysis', 'flap_qsbe')
PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def paper_run(tmp_path_factory):
    base = tmp_path_factory.mktemp('paper')
    write_campaign(base / 'bag', truth.trials(), rate_hz=400, noise=0.002, periodic=0.5, seed=11)
    out = base / 'out'
    proc = subprocess.run([ANALYZE, str(base / 'bag'), '--out', str(out), '--figures', 'paper'],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out


def _csv(path):
    with open(path, newline='') as fh:
        return list(csv.DictReader(fh))


def test_every_supported_paper_figure_is_written_and_captioned(paper_run):
    summary = (paper_run / 'summary.md').read_text()
    for name, fig in (('cm_le_vs_alpha.png', 'dMda_Hz'), ('slope_vs_strouhal.png', 'stability_slopes'),
                      ('slope_eff_vs_strouhal.png', 'stability_slopes'), ('grand_stability.png', 'grand_stability'),
                      ('moment_np.png', 'moment_NP'), ('glide_slope_vs_u.png', 'S3'),
                      ('model_variants_vs_data.png', 'S5'), ('x_ac_vs_strouhal.png', 'grand_stability'),
                      ('cm_ac_vs_strouhal.png', 'moment_NP')):
        assert (paper_run / name).read_bytes()[:8] == PNG, name
        line = next(ln for ln in summary.splitlines() if f'`{name}`' in ln)
        assert f'Fig. {fig}' in line, line
    # one body config only: the half-vs-tail figure is reported as not drawn, with the reason
    assert not (paper_run / 'body_configs.png').exists()
    assert 'not drawn: `body_configs.png`' in summary and 'only one body configuration' in summary


def test_summary_states_both_fits_and_the_readings(paper_run):
    summary = (paper_run / 'summary.md').read_text()
    assert 'Power law (half), experiment, unweighted: d C_M_LE/d alpha = ' in summary
    assert 'Power law (half), full QSBE at the same (U, f): d C_M_LE/d alpha = ' in summary
    assert 'Power law (half, no body subtraction), experiment' in summary
    assert 'plain mean of the gliding sets' in summary
    assert 'the printed a0 (0.93 + 3.95 St^2)' in summary and 'the paper: -0.12 vs -0.130' in summary
    assert 'mean |u_eff| over span and cycle' in summary and 'mean(u_rel' in summary
    assert '11-63 % with small-angle St inside' in summary


def test_both_readings_per_set_in_slopes_csv(paper_run):
    slopes = _csv(paper_run / 'slopes.csv')
    keys = {(s['wind_speed_mps'], s['frequency_hz'], s['body_subtracted']) for s in slopes}
    assert len(keys) == len(slopes) == 12
    for s in slopes:
        assert s['x_ac_chord'] != 'nan' and s['cm_ac'] != 'nan'
        st = truth.SETS[(s['body_config'], float(s['wind_speed_mps']), float(s['frequency_hz']))]
        slope = float(s['slope_per_deg']) / (math.pi / 180)
        if s['body_subtracted'] == 'true':
            assert slope == pytest.approx(st.slope_cm, abs=4.5 * truth.expected_slope_se())
        else:   # raw = wings + body: the body's +0.30/rad is in it
            assert slope == pytest.approx(st.slope_cm + truth.BODY.slope_cm, abs=4.5 * truth.expected_slope_se())


def test_mat_files_hold_the_csv_columns(paper_run):
    from scipy.io import loadmat
    for name in ('trials', 'slopes'):
        rows = _csv(paper_run / f'{name}.csv')
        mat = loadmat(paper_run / f'{name}.mat', squeeze_me=True, struct_as_record=False)[name]
        assert len(mat) == len(rows)
        assert set(mat[0]._fieldnames) == set(rows[0])
        for rec, row in zip(mat, rows):
            for col, text in row.items():
                value = getattr(rec, col)
                if text == '' and getattr(value, 'size', None) == 0:
                    continue                          # MATLAB's '' loads back as an empty char array
                if text in ('true', 'false'):
                    assert bool(value) == (text == 'true'), col
                elif isinstance(value, str):
                    assert value == text, col
                else:
                    assert float(value) == pytest.approx(float(text), rel=1e-9, nan_ok=True), col


def test_flap_qsbe_writes_the_model_figures(tmp_path):
    proc = subprocess.run([QSBE, '--figures', str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = (tmp_path / 'summary.md').read_text()
    for name, fig in (('stiffness_scaling.png', 'stiffness_scaling'), ('eff_aoa.png', 'eff_AoA'),
                      ('amplitude_study.png', 'S4'), ('model_variants.png', 'S5'), ('kinematics.png', 'S1')):
        assert (tmp_path / name).read_bytes()[:8] == PNG
        assert f'Fig. {fig}' in next(ln for ln in summary.splitlines() if f'`{name}`' in ln)


# --- wind-off trials -------------------------------------------------------------------------

WING_MASS_N, WING_COM = 0.25, np.array([0.03, 0.0, 0.012])   # the wings' weight and CoM in body axes


def _wing_gravity(alpha):
    f = WING_MASS_N * np.array([-math.sin(alpha), 0.0, -math.cos(alpha)])
    return tuple(f) + tuple(np.cross(WING_COM, f))


def _wind_off_campaign():
    sets = {k: v for k, v in truth.SETS.items() if k[2] in (0.0, 4.0)}
    on = campaign_trials(sets, truth.ANGLES, truth.BODY, n_wingbeats=8, glide_s=1.5, scatter=0.0, seed=3,
                         with_body=False)
    on = [replace(t, body_wrench=_wing_gravity(t.spec.pitch_rad)) for t in on]
    off = []
    for f in (0.0, 4.0):
        for a in truth.ANGLES:
            spec = TrialSpec(trial_id=f'off-f{f:g}-a{math.degrees(a):+.0f}', body_config='half', wings_attached=True,
                             wind_speed_mps=0.0, frequency_hz=f, pitch_rad=a, n_wingbeats=8 if f else 0,
                             duration_s=1.5 if f == 0 else 0.0)
            off.append(SyntheticTrial(spec, 0.0, 0.0, 0.0, body_wrench=_wing_gravity(a)))
    return off + on


def test_wind_off_trials_are_mean_wrenches_and_their_subtraction_removes_the_bias(tmp_path):
    write_campaign(tmp_path / 'bag', _wind_off_campaign(), rate_hz=400, noise=0.001, periodic=0.3, seed=2)
    results = {}
    for flag in ((), ('--subtract-wind-off',)):
        out = tmp_path / ('sub' if flag else 'plain')
        proc = subprocess.run([ANALYZE, str(tmp_path / 'bag'), '--out', str(out), '--no-figures', *flag],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        results[bool(flag)] = (_csv(out / 'slopes.csv'), _csv(out / 'trials.csv'))
    slopes, trials = results[False]
    off = [t for t in trials if t['wind_off'] == 'true']
    assert len(off) == 2 * len(truth.ANGLES)
    for t in off:   # mean body wrench, no coefficients
        a = math.radians(float(t['pitch_deg']))
        assert t['cm_le'] == 'nan'
        assert float(t['fx_n']) == pytest.approx(_wing_gravity(a)[0], abs=2e-3)
        assert float(t['ty_nm']) == pytest.approx(_wing_gravity(a)[4], abs=5e-4)
    assert {float(s['wind_speed_mps']) for s in slopes} == {3.0, 5.0}      # wind-off never a set

    def errors(rows):   # no body replicates: raw sets, whose truth is wings + body
        return [float(s['slope_per_deg']) / (math.pi / 180) - truth.BODY.slope_cm
                - truth.SETS[('half', float(s['wind_speed_mps']), float(s['frequency_hz']))].slope_cm for s in rows]
    biased, clean = errors(results[False][0]), errors(results[True][0])
    assert max(abs(e) for e in biased) > 0.05          # the wings' gravity moment tilts the slopes
    assert max(abs(e) for e in clean) < 0.01
    assert all(t['wind_off_subtracted'] == 'true' for t in results[True][1] if t['wind_off'] == 'false')
