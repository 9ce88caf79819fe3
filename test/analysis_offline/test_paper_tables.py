"""The new outputs of issue 26 end to end on a synthetic campaign with a known truth: replicate
(-v2) sets kept apart and compared, body-subtracted v2 with v2; the power-law table; the
stabilising St; the quasi-static warning; slopes.csv's new columns."""
import csv
import math
from dataclasses import replace

import numpy as np
import pytest

import truth
from flap_analysis.cli.analyze import run
from support.synthetic import write_campaign

PER_DEG = math.pi / 180
DELTA = 0.05          # the v2 run's extra slope [1/rad] (wings on)
BODY_V2 = 0.03        # the v2 body-only runs carry this extra C_M, as do the v2 wings-on runs


def v2(trials):
    """The 3 m/s, 4 Hz set run again: ids -v2, the slope DELTA steeper, body and wings offset alike."""
    out = []
    for t in trials:
        s = t.spec
        if s.wind_speed_mps == 3.0 and s.frequency_hz == 4.0:
            extra = BODY_V2 + (DELTA * s.pitch_rad if s.wings_attached else 0.0)
            out.append(replace(t, spec=replace(s, trial_id=s.trial_id + '-v2'), cm_le=t.cm_le + extra))
    return out


@pytest.fixture(scope='module')
def result(tmp_path_factory):
    base = tmp_path_factory.mktemp('tables')
    trials = truth.trials()
    write_campaign(base / 'bag', trials + v2(trials), rate_hz=300, noise=0.002, periodic=0.5, seed=12)
    res = run([str(base / 'bag')], base / 'out', options={'pitch_inertia_kgm2': 1e-4})
    return base / 'out', res


def _csv(path):
    with open(path, newline='') as fh:
        return list(csv.DictReader(fh))


def test_replicates_stay_out_of_the_sets_and_are_compared(result):
    out, res = result
    s = next(x for x in res['slopes'] if x.body_subtracted and x.wind_speed_mps == 3.0 and x.frequency_hz == 4.0)
    assert s.extra['n_trials'] == len(truth.ANGLES) and not any(t.endswith('-v2') for t in s.extra['trial_ids'])
    reps = [r for r in _csv(out / 'repeatability.csv') if r['body_subtracted'] == 'true']
    assert len(reps) == 1
    r = reps[0]
    assert int(r['n_pairs']) == len(truth.ANGLES) and r['frequency_hz'] == '4' and r['replicate'] == '2'
    se = float(r['diff_se_per_deg'])
    assert abs(float(r['diff_per_deg']) - DELTA * PER_DEG) < 4 * se
    # v2 minus v2 body: the common offset cancels; mixing the two bodies would leave BODY_V2 / 2
    rows = [x for x in _csv(out / 'trials.csv') if x['body_subtracted'] == 'true' and x['frequency_hz'] == '4'
            and x['wind_speed_mps'].startswith('3')]
    first = {x['pitch_deg']: float(x['cm_le']) for x in rows if x['replicate'] == '1'}
    again = {x['pitch_deg']: float(x['cm_le']) for x in rows if x['replicate'] == '2'}
    d = [again[k] - first[k] - DELTA * math.radians(float(k)) for k in first]
    assert len(d) == len(truth.ANGLES) and abs(np.mean(d)) < BODY_V2 / 6
    assert 'Repeatability of the replicate sets' in (out / 'summary.md').read_text()


def test_power_law_table_and_stabilising_st(result):
    out, res = result
    laws = {(r['body_subtracted'], r['law']): r for r in _csv(out / 'power_laws.csv')}
    e = laws[('true', 'experiment')]
    for p in ('a_per_deg', 'b', 'c_per_deg'):
        unit = '_per_deg' if p != 'b' else ''
        name = p.replace('_per_deg', '')
        lo, hi = float(e[f'{name}_lo{unit}']), float(e[f'{name}_hi{unit}'])
        assert lo < float(e[p]) < hi
    assert e['distribution'] == 't(1)'           # 4 flapping sets: n - 3 = 1
    assert 0 <= float(e['b_eq_2_p']) <= 1 and float(e['chi2_dof']) == 4
    assert ('true', 'qsbe_full') in laws
    stab = [r for r in _csv(out / 'stabilising_st.csv') if r['body_subtracted'] == 'true']
    x0, x1 = float(stab[0]['x_ac_at_st0_chord']), float(stab[0]['x_ac_per_st_chord'])
    for r in stab:          # by construction x_AC(St*) = x_CoM
        assert x0 + x1 * float(r['stabilising_st']) == pytest.approx(float(r['x_com_chord']), abs=1e-9)
    # independently: x_AC vs St of the subtracted flapping sets, fitted by numpy
    ss = [s for s in res['slopes'] if s.body_subtracted and s.frequency_hz > 0]
    p = np.polyfit([s.strouhal for s in ss], [s.x_ac_chord for s in ss], 1)
    assert (x1, x0) == pytest.approx(tuple(p), rel=1e-9)


def test_new_slope_columns_and_the_quasi_static_warning(result):
    out, res = result
    rows = _csv(out / 'slopes.csv')
    r = next(x for x in rows if x['body_subtracted'] == 'true' and x['frequency_hz'] == '4'
             and x['wind_speed_mps'] == '3')
    st = truth.SETS[('half', 3.0, 4.0)]
    assert float(r['cl_slope_per_deg']) == pytest.approx(st.cl_slope * PER_DEG, rel=0.05)
    rho, u, c = 1.2, 3.0 * 1.01, 0.1
    assert float(r['reynolds']) == pytest.approx(rho * u * c / 1.81e-5, rel=1e-3)
    k = float(r['stiffness_le_nm_per_rad'])
    q = 0.5 * rho * u * u
    assert k == pytest.approx(-float(r['slope_per_deg']) / PER_DEG * q * 0.05 * 0.1, rel=1e-6)
    f_n = math.sqrt(k / 1e-4) / (2 * math.pi)
    assert float(r['f_over_fn']) == pytest.approx(4.0 / f_n, rel=1e-9)
    assert float(r['qsbe_full_se_per_deg']) > 0 and float(r['a0_se_per_deg']) > 0
    assert math.isfinite(float(r['cm_ac_se_paper'])) and float(r['cm_ac_se_paper']) > 0
    assert any('quasi-static assumption doubtful' in p for p in res['problems'])
    trials = _csv(out / 'trials.csv')
    assert all(math.isfinite(float(t['cn_std'])) for t in trials if t['frequency_hz'] != '0')
