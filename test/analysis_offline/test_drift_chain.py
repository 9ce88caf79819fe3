"""The drift followed along the chain of wind-on offsets (issue 27, tare model_scope wind_speed)."""
import math

import numpy as np
import pytest

from flap_analysis.drift_chain import chain_drift, correct_rows
from flap_analysis.drift_correction import DriftRecord
from flap_analysis.records import TrialRow
from flap_common.rig import Rig

RIG = Rig()
S = 1_000_000_000


def drift(t_s):
    """The sim's kind of sensor drift since the tare [N m in T_y]: 2 mN m over 25 min."""
    return 2e-3 * math.sin(2 * math.pi * t_s / 1500.0) + 1e-6 * t_s


def campaign():
    """Angle outside, 3 frequencies inside, shared offsets: O T O T O T O | move | O T O ..."""
    rows, recs, truth = [], {}, {}
    t = 100.0
    angles = np.radians(np.r_[-16:16.1:4.0])
    for a in angles:
        park = 0.01 * a                                  # wind-on parked load, changes with alpha
        t_off = t
        for k, f in enumerate((2.0, 3.0, 4.0)):
            t_rec = t_off + 5.0
            t_after = t_rec + 40.0
            flap = 0.02 * a + 0.001 * f                     # the trial's own (tared) pitch moment
            tid = f'a{math.degrees(a):+.0f}f{f:g}'
            w = np.zeros(6)
            w[4] = flap + 0.5 * (drift(t_rec) + drift(t_after))
            rows.append(TrialRow(trial_id=tid, sweep_id='s', body_config='half', wings_attached=True,
                                 wind_speed_mps=4.0, air_density_kgpm3=1.2, frequency_hz=f, pitch_rad=float(a),
                                 strouhal=0.0, n_wingbeats_used=30, cl=0.0, cd=0.0, cm_le=0.0, cn=0.0,
                                 nominal_wind_speed_mps=4.0,
                                 **dict(zip(('fx_n', 'fy_n', 'fz_n', 'tx_nm', 'ty_nm', 'tz_nm'), map(float, w)))))
            o_before = np.zeros(6)
            o_before[4] = park + drift(t_off)
            o_after = np.zeros(6)
            o_after[4] = park + drift(t_after)
            recs[('s', tid)] = [DriftRecord('s', tid, 'wind_on', 'none', True, int(t_off * S), tuple(o_before),
                                            int(t_after * S), tuple(o_after))]
            truth[tid] = flap
            t_off = t_after
        t = t_off + 4.0                                      # a pitch move with the wind on
    return rows, recs, truth


def test_chain_sums_same_angle_increments_only():
    # +0.5 over 1 ns at one angle, a 2 ns move, -1.0 over 1 ns at the next: the move carries
    # the mean rate (0.5 - 1.0) / 2 per ns for 2 ns
    pts = [(1, 0.0, np.full(6, 1.0)), (2, 0.0, np.full(6, 1.5)), (4, 0.1, np.full(6, 9.0)), (5, 0.1, np.full(6, 8.0))]
    d = chain_drift(pts)
    assert [d[k][0] for k in (1, 2, 4, 5)] == pytest.approx([0.0, 0.5, 0.0, -1.0])


def test_chained_rows_are_as_if_tared_before_each_trial():
    rows, recs, truth = campaign()
    out, notes = correct_rows(rows, recs, RIG)
    err = np.array([r.ty_nm - truth[r.trial_id] for r in out])
    raw = np.array([r.ty_nm - truth[r.trial_id] for r in rows])
    # what is left: the drift at the first offset (a constant), its curvature over the moves and
    # the 5 s between a before-offset and its window
    assert np.ptp(err) < 5e-5 < 0.02 * np.ptp(raw)
    assert all('drift chained' in r.message for r in out)
    assert any('drift chain half wings U 4' in n for n in notes)
    # the slope over alpha, what the paper fits, comes back
    a = np.array([r.pitch_rad for r in out if r.frequency_hz == 3.0])
    y = np.array([r.ty_nm for r in out if r.frequency_hz == 3.0])
    assert np.polyfit(a, y, 1)[0] == pytest.approx(0.02, rel=1e-3)


def test_rows_without_records_stay():
    rows, recs, _ = campaign()
    recs.pop(('s', rows[0].trial_id))
    out, notes = correct_rows(rows, recs, RIG)
    assert out[0] == rows[0]
    assert any('without wind-on offsets' in n for n in notes)


def test_the_chains_random_walk_in_a_slope_by_hand_and_by_monte_carlo():
    from flap_analysis.drift_chain import chain_slope_variance
    # 3 angles after 0, 1, 2 moves: the errors are 0, xi1, xi1 + xi2, the OLS slope over
    # alpha = -1, 0, 1 is (e3 - e1) / 2 = (xi1 + xi2) / 2: variance 2 s^2 / 4
    assert chain_slope_variance([-1, 0, 1], [0, 1, 2], [1.0] * 3, [1.0] * 3) == pytest.approx(0.5)
    assert chain_slope_variance([-1, 0, 1], [0, 1, 2], [1.0] * 3, [2.0] * 3) == pytest.approx(0.125)
    # the ends after 2 moves each: in one chain they share both steps, the slope sees none of it;
    # in two chains (two nights) they share nothing: var((e3 - e1) / 2) = (2 + 2) / 4
    assert chain_slope_variance([-1, 0, 1], [2, 1, 2], [1.0] * 3, [1.0] * 3) == pytest.approx(0.0)
    assert chain_slope_variance([-1, 0, 1], [2, 1, 2], [1.0] * 3, [1.0] * 3,
                                chains=['a', 'b', 'b']) == pytest.approx(1.0)
    # 47 angles in one pass, one move between each: the formula against 20000 simulated walks
    rng = np.random.default_rng(4)
    alpha = np.radians(np.linspace(-16, 16, 47))
    walks = np.cumsum(rng.normal(0.0, 3e-4, (20000, 47)), axis=1)
    dx = alpha - alpha.mean()
    slopes = walks @ dx / (dx @ dx) / 0.5
    expected = chain_slope_variance(alpha, np.arange(1, 48), [9e-8] * 47, [0.5] * 47)
    assert slopes.var() == pytest.approx(expected, rel=0.05)


def test_chained_rows_carry_their_step_and_the_set_slope_se_includes_the_walk():
    from dataclasses import replace
    from flap_analysis.stability import fit_set, linear_fit
    rows, recs, _ = campaign()
    out, _ = correct_rows(rows, recs, RIG)
    steps = sorted({(round(math.degrees(r.pitch_rad)), r.drift_chain_step) for r in out})
    assert [k for _, k in steps] == list(range(len(steps)))      # one more move per angle
    assert all(r.drift_chain_var_nm2 > 0 for r in out)
    members = [replace(r, cm_le=r.ty_nm) for r in out if r.frequency_hz == 3.0]
    plain = linear_fit([r.pitch_rad for r in members], [r.cm_le for r in members])
    sf = fit_set(('half', False, 4.0, 3.0), members, RIG)
    assert sf.fit.slope == plain.slope and sf.fit.slope_se > plain.slope_se
    unchained = [replace(r, drift_chain_step=-1) for r in members]
    assert fit_set(('half', False, 4.0, 3.0), unchained, RIG).fit.slope_se == plain.slope_se


def test_the_step_variance_sees_the_offsets_noise_not_the_drift():
    from flap_analysis.drift_chain import step_variance
    rng = np.random.default_rng(8)
    sigma = 2e-5
    pts = []
    t = 0
    for a in np.radians(np.r_[-16:16.1:1.0]):
        for _ in range(13):                          # 12 trials per angle: 13 shared offsets
            w = np.zeros(6)
            w[4] = 0.01 * a + 3e-6 * t / S + sigma * rng.standard_normal()    # drift 3 uN m/s
            pts.append((t, float(a), w))
            t += 40 * S
        t += 4 * S
    assert step_variance(pts) == pytest.approx(2 * sigma ** 2, rel=0.15)
    # one trial per angle: no triple at an angle, the increments' mean square (drift included)
    sparse = [p for i, p in enumerate(pts) if i % 13 in (0, 1)]
    assert step_variance(sparse) > 10 * 2 * sigma ** 2
