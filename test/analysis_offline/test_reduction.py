"""reduce_trial against numbers derived by hand (DESIGN.md frames, signs and coefficients)."""
import math

import numpy as np
import pytest

from flap_analysis.assembler import TrialWindow
from flap_analysis.reduction import reduce_trial
from flap_analysis.trialspec import TrialSpec
from flap_common.rig import Rig

NS = 10 ** 9
RIG = Rig()


def window(spec, t, w, beats=None, index=None, u=4.0, rho=1.2, problem=''):
    beats = np.asarray(beats if beats is not None else [], np.int64)
    index = np.asarray(index if index is not None else np.arange(beats.size), np.int64)
    return TrialWindow(spec, 's', int(t[0]), int(t[-1]), np.asarray(t, np.int64), np.asarray(w, float),
                       beats, index, u, rho, 3, 'window', RIG, problem)


def hand_coefficients(fx, fz, ty, alpha, u, rho, rig=RIG):
    q = 0.5 * rho * u * u
    m = -ty                                   # nose-up positive
    m_le = m - rig.le_offset_m * fz           # LE ahead of the sensor centre
    lift = fx * math.sin(alpha) + fz * math.cos(alpha)
    drag = fz * math.sin(alpha) - fx * math.cos(alpha)
    return lift / (q * rig.wing_area_m2), drag / (q * rig.wing_area_m2), m_le / (q * rig.wing_area_m2 * rig.chord_m)


def flapping_case(extra_half_beat=True, n=8, f=2.5, rate=2000):
    """Constant wrench + big zero-mean periodic content; window has half a beat spare each side."""
    alpha = math.radians(8)
    spec = TrialSpec('flap1', 'half', True, 4.0, f, alpha, n, 0.0)
    period = 1 / f
    t0 = 50 * NS
    t = t0 + np.arange(int((n + 0.8) * period * rate)) * (NS // rate)   # not whole cycles
    beats = t0 + ((0.5 + np.arange(n + 1)) * period * NS).astype(np.int64)
    ph = 2 * np.pi * f * (t - beats[0]) / NS
    mean = np.array([0.3, 0.01, 1.1, 0.002, -0.04, 0.003])
    w = np.tile(mean, (t.size, 1)) + (2.0 * np.sin(ph) + 0.7 * np.cos(2 * ph))[:, None]
    return spec, t, w, beats, mean


def test_flapping_average_over_whole_wingbeats_recovers_the_mean():
    spec, t, w, beats, mean = flapping_case()
    row = reduce_trial(window(spec, t, w, beats))
    cl, cd, cm = hand_coefficients(mean[0], mean[2], mean[4], spec.pitch_rad, 4.0, 1.2)
    assert row.valid and row.n_wingbeats_used == 8
    assert row.cl == pytest.approx(cl, abs=2e-4)
    assert row.cd == pytest.approx(cd, abs=2e-4)
    assert row.cm_le == pytest.approx(cm, abs=2e-3)
    assert row.cn == pytest.approx(mean[2] / (0.5 * 1.2 * 16 * RIG.wing_area_m2), abs=2e-4)
    assert row.cm_le_std < 1e-2                      # periodic content cancels per wingbeat
    assert row.strouhal == pytest.approx(2 * 0.313 * 0.5 * 2.5 / 4.0)
    # the test can fail: the naive whole-window mean is biased by the periodic content
    naive = w.mean(axis=0)
    assert abs(hand_coefficients(naive[0], naive[2], naive[4], spec.pitch_rad, 4.0, 1.2)[0] - cl) > 1e-2


def test_only_the_first_n_wingbeats_are_used():
    spec, t, w, beats, mean = flapping_case(n=8)
    later = t >= beats[4]
    w2 = w.copy()
    w2[later & (t >= beats[8]), 2] += 100.0          # content after wingbeat 8 must be ignored
    spec4 = TrialSpec(**{**spec.__dict__, 'n_wingbeats': 8})
    row = reduce_trial(window(spec4, t, w2, beats))
    cl, _, _ = hand_coefficients(mean[0], mean[2], mean[4], spec.pitch_rad, 4.0, 1.2)
    assert row.cl == pytest.approx(cl, abs=2e-4)


def test_std_across_wingbeats():
    spec, t, w, beats, mean = flapping_case(n=6)
    w = w.copy()
    offsets = np.array([0.0, 0.1, -0.1, 0.2, 0.0, -0.2])
    for k in range(6):
        sel = (t >= beats[k]) & (t < beats[k + 1])
        w[sel, 2] += offsets[k]                       # fz step per wingbeat
    row = reduce_trial(window(spec, t, w, beats))
    qs = 0.5 * 1.2 * 16 * RIG.wing_area_m2
    per_beat_cl = offsets * math.cos(spec.pitch_rad) / qs
    assert row.cl_std == pytest.approx(np.std(per_beat_cl, ddof=1), rel=0.02)


def test_gliding_uses_the_whole_window():
    alpha = math.radians(-6)
    spec = TrialSpec('g1', 'half', True, 5.0, 0.0, alpha, 0, 3.0)
    t = 10 * NS + np.arange(3000) * (NS // 1000)
    rng = np.random.default_rng(1)
    w = np.tile([0.2, 0.0, -0.5, 0.0, 0.03, 0.0], (t.size, 1)) + 0.01 * rng.standard_normal((t.size, 6))
    row = reduce_trial(window(spec, t, w, u=5.0, rho=1.1))
    m = w.mean(axis=0)
    cl, cd, cm = hand_coefficients(m[0], m[2], m[4], alpha, 5.0, 1.1)
    assert row.valid and row.n_wingbeats_used == 0 and row.strouhal == 0.0
    assert (row.cl, row.cd, row.cm_le) == pytest.approx((cl, cd, cm), rel=1e-9)
    assert math.isfinite(row.cm_le_std) and row.cm_le_std > 0


def test_fewer_wingbeats_than_asked_is_invalid_and_named():
    spec, t, w, beats, _ = flapping_case(n=8)
    row = reduce_trial(window(spec, t, w, beats[:6]))
    assert not row.valid and 'flap1' in row.message and 'only 5 complete wingbeats' in row.message
    assert math.isnan(row.cm_le)


def test_a_missing_wingbeat_message_breaks_the_cycle_count():
    spec, t, w, beats, _ = flapping_case(n=8)
    keep = [k for k in range(9) if k != 3]            # counters jump 2 -> 4: not one wingbeat
    row = reduce_trial(window(spec, t, w, beats[keep], index=np.arange(9)[keep]))
    assert not row.valid and 'only 6 complete wingbeats' in row.message


def test_nans_and_empty_windows_are_invalid():
    spec, t, w, beats, _ = flapping_case()
    w = w.copy()
    w[len(t) // 2, 4] = np.nan
    row = reduce_trial(window(spec, t, w, beats))
    assert not row.valid and 'NaN' in row.message and 'flap1' in row.message
    empty = TrialWindow(spec, 's', 0, NS, np.empty(0, np.int64), np.empty((0, 6)), beats, np.arange(9),
                        4.0, 1.2, 1, 'window', RIG)
    assert 'no /ft/wrench samples' in reduce_trial(empty).message
    nowind = window(spec, t, w, beats)
    nowind.tunnel_source, nowind.wind_speed_mps = 'none', math.nan
    assert 'no /tunnel/state' in reduce_trial(nowind).message


def test_a_sample_gap_inside_a_wingbeat_is_invalid():
    spec, t, w, beats, _ = flapping_case()
    keep = ~((t > beats[2]) & (t < beats[2] + (beats[3] - beats[2]) * 0.8))
    row = reduce_trial(window(spec, t[keep], w[keep], beats))
    assert not row.valid and 'samples missing' in row.message
