"""flap-analyze on a synthetic bag it has never seen: slopes, SEs, AC, QSBE columns, outputs."""
import csv
import math
import subprocess

import numpy as np
import pytest

import truth
from flap_analysis import qsbe
from support.synthetic import write_campaign
from flap_common.rig import Rig
from rosproc import executable

RIG = Rig()


@pytest.fixture(scope='module')
def analyzed(tmp_path_factory):
    base = tmp_path_factory.mktemp('e2e')
    write_campaign(base / 'bag', truth.trials(), rig=RIG, rate_hz=400, noise=0.002, periodic=0.5, seed=11)
    out = base / 'out'
    proc = subprocess.run([executable('flap_analysis', 'flap_analyze'), str(base / 'bag'), '--out', str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with open(out / 'slopes.csv') as fh:
        slopes = [s for s in csv.DictReader(fh) if s['body_subtracted'] == 'true']   # raw rows: test_paper_fits
    with open(out / 'trials.csv') as fh:
        trials = list(csv.DictReader(fh))
    return out, slopes, trials, proc


def test_output_files_and_exact_columns(analyzed):
    out, slopes, trials, proc = analyzed
    with open(out / 'trials.csv') as fh:
        assert fh.readline().strip().startswith('trial_id,body_config,wings_attached,wind_speed_mps,frequency_hz,'
                                                'pitch_deg,strouhal,n_wingbeats_used,cl,cd,cm_le,cm_le_std,'
                                                'body_subtracted,')   # new columns are appended
    with open(out / 'slopes.csv') as fh:
        assert fh.readline().strip().startswith('body_config,wind_speed_mps,frequency_hz,strouhal,n_angles,'
                                                'slope_per_deg,slope_se_per_deg,intercept,body_subtracted,'
                                                'qsbe_full_per_deg,qsbe_reduced_per_deg,x_ac_chord,')
    for name in ('cm_le_vs_alpha.png', 'slope_vs_strouhal.png', 'x_ac_vs_strouhal.png', 'cm_ac_vs_strouhal.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    summary = (out / 'summary.md').read_text()
    assert 'Power law (half)' in summary and 'Problems (0)' in summary
    assert len(trials) == 2 * 6 * 9 and len(slopes) == 6
    assert '12 slope sets' in proc.stdout      # each set body-subtracted and raw


def test_trials_are_cycle_averaged_and_body_subtracted(analyzed):
    _, _, trials, _ = analyzed
    by_id = {t['trial_id']: t for t in trials}
    gen = {t.spec.trial_id: t for t in truth.trials()}
    for tid, row in by_id.items():
        g = gen[tid]
        assert float(row['pitch_deg']) == pytest.approx(math.degrees(g.spec.pitch_rad))
        assert float(row['wind_speed_mps']) == pytest.approx(g.wind_speed_mps)   # measured U
        f = g.spec.frequency_hz
        assert float(row['strouhal']) == pytest.approx(2 * 0.313 * 0.5 * f / g.wind_speed_mps)
        assert int(row['n_wingbeats_used']) == (8 if f else 0)
        if g.spec.wings_attached:
            assert row['body_subtracted'] == 'true'
            body = gen[tid.replace('-wings', '-body')]
            expect = g.cm_le - body.cm_le
            assert float(row['cl']) == pytest.approx(g.cl - body.cl, abs=5e-3)
        else:
            assert row['body_subtracted'] == 'false'
            expect = g.cm_le
        assert float(row['cm_le']) == pytest.approx(expect, abs=3e-3)


def test_slopes_and_ses_recover_the_truth(analyzed):
    _, slopes, _, _ = analyzed
    se_expect = truth.expected_slope_se()
    ratios = []
    for s in slopes:
        st = truth.SETS[(s['body_config'], float(s['wind_speed_mps']), float(s['frequency_hz']))]
        slope = float(s['slope_per_deg']) * 180 / math.pi
        se = float(s['slope_se_per_deg']) * 180 / math.pi
        assert s['body_subtracted'] == 'true' and int(s['n_angles']) == 9
        # the body's +0.30/rad would be 28 SE away: only a correct subtraction passes
        assert abs(slope - st.slope_cm) < 4.5 * se_expect, (s, st)
        ratios.append((se / se_expect) ** 2)
        assert float(s['intercept']) == pytest.approx(st.intercept_cm, abs=5 * se_expect * 0.2)
    assert 0.45 < np.mean(ratios) < 1.8


def test_aerodynamic_centre(analyzed):
    _, slopes, _, _ = analyzed
    for s in slopes:
        st = truth.SETS[(s['body_config'], float(s['wind_speed_mps']), float(s['frequency_hz']))]
        assert float(s['x_ac_chord']) == pytest.approx(truth.true_x_ac(st), abs=0.02)


def test_qsbe_columns_follow_a0_from_the_gliding_sets(analyzed):
    _, slopes, _, _ = analyzed
    glide = [s for s in slopes if float(s['frequency_hz']) == 0]
    a0 = float(np.mean([float(s['slope_per_deg']) for s in glide]))     # the lab's plain mean
    assert a0 * 180 / math.pi == pytest.approx(truth.A0, abs=4 * truth.expected_slope_se())
    for s in slopes:
        st = float(s['strouhal'])
        f, u = float(s['frequency_hz']), float(s['wind_speed_mps'])
        assert st == pytest.approx(2 * 0.313 * 0.5 * f / (1.01 * u), rel=1e-6)
        assert float(s['qsbe_full_per_deg']) == pytest.approx(a0 * qsbe.slope_factor_full(st), rel=1e-6)
        assert float(s['qsbe_reduced_per_deg']) == pytest.approx(a0 * qsbe.slope_factor_reduced(st, convention='as_plotted'), rel=1e-6)


def test_power_law_fit_in_the_summary(analyzed):
    """Truth: slope = A0 (1 + 1.5 (f/U)^2) with St = 2 R sin(theta_m) f / (1.01 U) -> b = 2."""
    import re
    out = analyzed[0]
    m = re.search(r'Power law \(half\), experiment, unweighted: d C_M_LE/d alpha = (\S+) St\^(\S+) ([+-]) (\S+) per deg',
                  (out / 'summary.md').read_text())
    assert m, 'power-law line missing from summary.md'
    a, b = float(m.group(1)), float(m.group(2))
    c = float(m.group(3) + m.group(4))
    k = 1.5 * (1.01 / (2 * 0.313 * 0.5)) ** 2
    assert b == pytest.approx(2.0, abs=0.15)
    assert a == pytest.approx(truth.A0 * k * math.pi / 180, rel=0.15)
    assert c == pytest.approx(truth.A0 * math.pi / 180, rel=0.05)
