"""Linear drift correction between a trial's before/after offsets (flap_analysis.drift_correction)."""
import math

import numpy as np
import pytest

from flap_analysis.assembler import END, START, TrialWindow
from flap_analysis.cli.analyze import run
from flap_analysis.drift_correction import DriftCorrector, DriftRecord, read_drift_records
from flap_analysis.outputs import TRIAL_COLUMNS, read_csv
from flap_analysis.reduction import reduce_trial
from flap_analysis.trialspec import TrialSpec
from flap_common.rig import Rig
from support.bagwriter import ContractBagWriter
from support.synthetic import wrench_from_coefficients

NS = 1_000_000_000
ALPHA = math.radians(4.0)
U, RHO = 4.0, 1.2
TRUTH = dict(cl=0.5, cd=0.08, cm_le=-0.1)
DRIFT = np.array([0.02, 0.0, 0.04, 0.0, -0.003, 0.0])    # after - before [N, N m]
SPEC = TrialSpec(trial_id='half-wings-U4.00-f0.00-a+004.000', body_config='half', wings_attached=True,
                 wind_speed_mps=U, frequency_hz=0.0, pitch_rad=ALPHA, n_wingbeats=0, duration_s=4.0)
T_BEFORE, T_START, T_END, T_AFTER = 10 * NS, 12 * NS, 16 * NS, 19 * NS


def drifting_samples(rate_hz=500.0):
    """Samples of [T_START, T_END]: the true mean load plus a drift linear from T_BEFORE to T_AFTER."""
    t = np.arange(T_START, T_END + 1, int(NS / rate_hz), dtype=np.int64)
    base = wrench_from_coefficients(TRUTH['cl'], TRUTH['cd'], TRUTH['cm_le'], ALPHA, U, RHO, Rig())
    frac = (t - T_BEFORE) / (T_AFTER - T_BEFORE)
    return t, base[None, :] + frac[:, None] * DRIFT[None, :]


def window(t, w):
    return TrialWindow(SPEC, 'night1', T_START, T_END, t, w, np.empty(0, np.int64), np.empty(0, np.int64),
                       U, RHO, 5, 'window', Rig())


def record(correct='linear', before_ns=T_BEFORE, after_ns=T_AFTER):
    before = (0.1, 0.0, -0.2, 0.0, 0.01, 0.0)
    return DriftRecord('night1', SPEC.trial_id, 'wind_on', correct, True, before_ns, before,
                       after_ns, tuple(np.add(before, DRIFT)))


def test_the_correction_removes_a_linear_drift_exactly():
    t, w = drifting_samples()
    raw = reduce_trial(window(t, w))
    # the uncorrected C_M carries the mean drift: -dTy - le * dFz at the window's mean time
    mean_frac = ((T_START + T_END) / 2 - T_BEFORE) / (T_AFTER - T_BEFORE)
    q_s_c = 0.5 * RHO * U ** 2 * Rig().wing_area_m2 * Rig().chord_m
    bias = mean_frac * (-DRIFT[4] - Rig().le_offset_m * DRIFT[2]) / q_s_c
    assert raw.cm_le == pytest.approx(TRUTH['cm_le'] + bias, rel=1e-6)
    fixed, done = DriftCorrector({('night1', SPEC.trial_id): [record()]}).apply(window(t, w))
    assert done
    row = reduce_trial(fixed)
    assert row.cm_le == pytest.approx(TRUTH['cm_le'], abs=1e-9)
    assert row.cl == pytest.approx(TRUTH['cl'], abs=1e-9)


def test_modes_and_records_that_do_not_bracket_the_window():
    t, w = drifting_samples()
    recs = {('night1', SPEC.trial_id): [record(correct='none')]}
    assert DriftCorrector(recs, 'plan').apply(window(t, w))[1] is False      # the plan did not ask
    assert DriftCorrector(recs, 'linear').apply(window(t, w))[1] is True
    assert DriftCorrector(recs, 'none').apply(window(t, w))[1] is False
    late = DriftCorrector({('night1', SPEC.trial_id): [record(before_ns=T_START + 1)]}, 'linear')
    assert late.apply(window(t, w))[1] is False and 'not drift-corrected' in late.notes[0]
    # a repeated trial: the record of the attempt whose offsets bracket the window is used
    first = record(before_ns=1 * NS, after_ns=5 * NS)
    c = DriftCorrector({('night1', SPEC.trial_id): [first, record()]}, 'linear')
    assert c.record_for(window(t, w)) == record()
    with pytest.raises(ValueError):
        DriftCorrector({}, 'sometimes')


def test_flap_analyze_reads_the_offsets_from_the_bag_and_marks_the_trial(tmp_path):
    t, w = drifting_samples()
    bag = tmp_path / 'bag'
    rec = record()
    with ContractBagWriter(bag, drift_offsets=True) as b:
        b.rig(T_BEFORE - NS, Rig())
        for tt in range(T_BEFORE, T_AFTER, NS // 10):
            b.tunnel(tt, U, RHO)
        b.event(T_START, START, 'night1', SPEC)
        b.wrench(t, w)
        b.event(T_END, END, 'night1', SPEC)
        b.drift_offsets(T_AFTER + NS // 2, 'night1', SPEC.trial_id, rec.before_ns, rec.before,
                        rec.after_ns, rec.after, correct='linear')
    found = read_drift_records([bag])
    assert found[('night1', SPEC.trial_id)][0].after == pytest.approx(rec.after)
    out = run([str(bag)], tmp_path / 'out', figures=False)
    row = next(r for r in out['rows'] if r.trial_id == SPEC.trial_id)
    assert row.drift_corrected and row.cm_le == pytest.approx(TRUTH['cm_le'], abs=1e-9)
    assert 'drift_corrected' in TRIAL_COLUMNS[13:]          # appended after the original columns
    assert read_csv(tmp_path / 'out' / 'trials.csv')[0]['drift_corrected'] == 'true'
    plain = run([str(bag)], tmp_path / 'plain', figures=False, drift_correction='none')
    row = next(r for r in plain['rows'] if r.trial_id == SPEC.trial_id)
    assert not row.drift_corrected and abs(row.cm_le - TRUTH['cm_le']) > 1e-3
