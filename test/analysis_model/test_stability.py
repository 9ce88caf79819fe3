"""Stability fits on synthetic trial rows with a known truth."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as ref  # noqa: E402

from flap_analysis import qsbe, stability  # noqa: E402
from flap_analysis.records import TrialRow  # noqa: E402
from flap_common.rig import Rig  # noqa: E402

RIG = Rig()
ALPHAS = np.radians(np.arange(-16, 17, 2.0))


def row(alpha, cm, cn, f=0.0, u=4.0, config='half', nominal=math.nan, sub=True, **kw):
    st = RIG.strouhal(f, u)
    return TrialRow(trial_id=f'{config}-{u}-{f}-{alpha:.4f}-{kw.get("tag", "")}', sweep_id='s',
                    body_config=config, wings_attached=kw.get('wings', True), wind_speed_mps=u,
                    air_density_kgpm3=1.2, frequency_hz=f, pitch_rad=float(alpha), strouhal=st,
                    n_wingbeats_used=0 if f == 0 else 180, cl=0.0, cd=0.0, cm_le=float(cm), cn=float(cn),
                    body_subtracted=sub, valid=kw.get('valid', True), nominal_wind_speed_mps=nominal)


def make_set(slope, cn_slope, f=0.0, u=4.0, cm0=-0.01, cn0=0.1, noise=0.0, rng=None, **kw):
    rng = rng or np.random.default_rng(0)
    out = []
    for a in ALPHAS:
        cm = cm0 + slope * a + (noise * rng.standard_normal() if noise else 0.0)
        out.append(row(a, cm, cn0 + cn_slope * a, f=f, u=u, **kw))
    return out


def test_linear_fit_matches_scipy_linregress():
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.3, 0.3, 25)
    y = 0.2 - 1.3 * x + 0.01 * rng.standard_normal(25)
    fit = stability.linear_fit(x, y)
    lr = stats.linregress(x, y)
    assert fit.slope == pytest.approx(lr.slope, rel=1e-12)
    assert fit.intercept == pytest.approx(lr.intercept, rel=1e-12)
    assert fit.slope_se == pytest.approx(lr.stderr, rel=1e-10)
    assert fit.intercept_se == pytest.approx(lr.intercept_stderr, rel=1e-10)
    two = stability.linear_fit([0, 1], [1, 3])
    assert two.slope == 2 and math.isnan(two.slope_se)
    assert math.isnan(stability.linear_fit([0.1, 0.1, 0.1], [1, 2, 3]).slope)


def test_fit_sets_recovers_slopes_a0_and_qsbe_predictions():
    rng = np.random.default_rng(7)
    a0_true = -1.6
    rows = make_set(a0_true, 5.0, f=0.0, u=4.0, noise=1e-3, rng=rng)
    rows += make_set(a0_true + 0.02, 5.0, f=0.0, u=6.0, noise=1e-3, rng=rng)
    rows += make_set(-2.1, 5.5, f=3.0, u=4.0, noise=1e-3, rng=rng)
    # the small-angle reduced model and the RMS effective wind, derived below from first principles
    # (the defaults, what the paper printed, are checked in test_paper_fits)
    slopes = {(s.wind_speed_mps, s.frequency_hz): s
              for s in stability.fit_sets(rows, RIG, reduced_convention='small_angle', effective_wind='rms')}
    assert set(slopes) == {(4.0, 0.0), (6.0, 0.0), (4.0, 3.0)}
    g4, g6, fl = slopes[(4.0, 0.0)], slopes[(6.0, 0.0)], slopes[(4.0, 3.0)]
    for s, truth in ((g4, a0_true), (g6, a0_true + 0.02), (fl, -2.1)):
        assert abs(s.slope_per_rad - truth) < 5 * s.slope_se_per_rad
        assert s.n_angles == len(ALPHAS)
        assert s.slope_se_per_rad < 0.01
    w4, w6 = 1 / g4.slope_se_per_rad ** 2, 1 / g6.slope_se_per_rad ** 2
    weighted = (w4 * g4.slope_per_rad + w6 * g6.slope_per_rad) / (w4 + w6)
    a0 = (g4.slope_per_rad + g6.slope_per_rad) / 2          # default: the lab's plain mean
    assert fl.a0_per_rad == pytest.approx(a0, rel=1e-12)
    assert weighted != pytest.approx(a0, rel=1e-9)
    by_weight = {(s.wind_speed_mps, s.frequency_hz): s for s in stability.fit_sets(rows, RIG, a0_weighting='weighted')}
    assert by_weight[(4.0, 3.0)].a0_per_rad == pytest.approx(weighted, rel=1e-12)
    st = 2 * 0.313 * 0.5 * 3.0 / 4.0
    assert fl.strouhal == pytest.approx(st)
    assert fl.qsbe_full_per_rad == pytest.approx(a0 * ref.slope_factor(st), rel=1e-7)
    c2 = 2 * math.pi ** 2 * ref.span_mean_rhat2(RIG.span_ratio) * ref.bessel_j1_over_x(math.pi / 6)
    red = ref.bessel_j0(math.pi / 6) + c2 * (st * (math.pi / 6) / 0.5) ** 2
    assert fl.qsbe_reduced_per_rad == pytest.approx(a0 * red, rel=1e-10)
    assert g4.qsbe_full_per_rad == pytest.approx(a0) and g4.qsbe_reduced_per_rad == pytest.approx(a0)
    assert fl.deviation_se == pytest.approx((fl.slope_per_rad - fl.qsbe_full_per_rad) / fl.slope_se_per_rad)
    ueff2 = ref.effective_wind(st, math.pi / 6, 0.0, 2)        # paper: q with the mean effective wind
    assert fl.slope_eff_per_rad == pytest.approx(fl.slope_per_rad / ueff2, rel=1e-9)
    assert g4.slope_eff_per_rad == g4.slope_per_rad


def test_per_u_a0_uses_the_gliding_set_at_the_same_speed():
    rng = np.random.default_rng(2)
    rows = make_set(-1.5, 5.0, f=0.0, u=4.0, noise=1e-3, rng=rng)
    rows += make_set(-1.7, 5.0, f=0.0, u=6.0, noise=2e-3, rng=rng)
    rows += make_set(-2.0, 5.0, f=2.0, u=6.0) + make_set(-2.0, 5.0, f=2.0, u=5.0)
    by = {(s.wind_speed_mps, s.frequency_hz): s for s in stability.fit_sets(rows, RIG, a0_mode='per_u')}
    g4, g6 = by[(4.0, 0.0)], by[(6.0, 0.0)]
    assert by[(6.0, 2.0)].a0_per_rad == g6.slope_per_rad
    # no gliding at 5 m/s: pooled (plain mean by default)
    assert by[(5.0, 2.0)].a0_per_rad == pytest.approx((g4.slope_per_rad + g6.slope_per_rad) / 2)
    with pytest.raises(ValueError, match='a0_mode'):
        stability.fit_sets(rows, RIG, a0_mode='nearest')


def test_aerodynamic_centre_zeroes_the_shifted_slope_and_error_measure():
    rng = np.random.default_rng(11)
    cm = -0.02 - 1.2 * ALPHAS + 2e-3 * rng.standard_normal(ALPHAS.size)
    cn = 0.05 + 4.8 * ALPHAS + 0.3 * ALPHAS ** 2
    ac = stability.aerodynamic_centre(ALPHAS, cm, cn)
    # brute force, as the paper's iterative procedure: bisect x until the slope of cm + cn x vanishes
    lo, hi = -2.0, 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if ref.linear_slope(ALPHAS, cm + cn * mid) < 0:
            lo = mid
        else:
            hi = mid
    assert ac.x_chord == pytest.approx(mid, abs=1e-12)
    shifted = cm + cn * ac.x_chord
    se_ac = stats.linregress(ALPHAS, shifted).stderr
    for sign in (+1, -1):   # moving x by the error measure makes |slope| equal the SE at the AC
        moved = cm + cn * (ac.x_chord + sign * ac.x_err_chord)
        assert abs(ref.linear_slope(ALPHAS, moved)) == pytest.approx(se_ac, rel=1e-9)
    assert ac.cm_ac == pytest.approx(shifted.mean())
    resid = shifted - np.polyval(np.polyfit(ALPHAS, shifted, 1), ALPHAS)
    s2 = resid @ resid / (ALPHAS.size - 2)
    assert ac.cm_ac_se == pytest.approx(math.sqrt(s2 / ALPHAS.size + (cn.mean() * ac.x_err_chord) ** 2))


def test_noiseless_ac_is_exact():
    # cm_le = cm0 + s a, cn = n0 + sn a  ->  x_ac = -s/sn, cm_ac = cm0 + n0 x_ac
    rows = make_set(-1.2, 4.0, cm0=-0.03, cn0=0.2, f=1.0)
    (s,) = stability.fit_sets(rows, RIG)
    assert s.x_ac_chord == pytest.approx(0.3, abs=1e-12)
    assert s.cm_ac == pytest.approx(-0.03 + 0.2 * 0.3, abs=1e-12)
    assert s.x_ac_err_chord == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(s.a0_per_rad) and math.isnan(s.qsbe_full_per_rad)   # no gliding set: no a0


def test_grouping_by_nominal_or_clustered_speed_and_filters():
    rows = []
    jitter = [3.97, 4.03, 4.01, 3.99]
    for i, a in enumerate(ALPHAS):
        cm, cn = -1.0 * a, 5 * a
        rows.append(row(a, cm, cn, f=2.0, u=jitter[i % 4]))                 # clustered into one set
        rows.append(row(a, cm, cn, f=2.0, u=5.0 + 0.02 * (i % 2)))          # a second set
        rows.append(row(a, cm, cn, f=2.0, u=3.6 + 0.1 * (i % 3), nominal=3.5, config='tail'))
        rows.append(row(a, 99.0, cn, f=2.0, u=4.0, valid=False))            # invalid: ignored
        rows.append(row(a, 99.0, cn, f=2.0, u=4.0, wings=False))            # body only: ignored
        rows.append(row(a, -0.5 * a, cn, f=2.0, u=4.0, sub=False, tag='raw'))  # not subtracted: own set
    sets = stability.fit_sets(rows, RIG)
    keys = [(s.body_config, s.body_subtracted, round(s.wind_speed_mps, 2)) for s in sets]
    assert keys == [('half', False, 4.0), ('half', True, 4.0), ('half', True, 5.01), ('tail', True, 3.5)]
    for s in sets:
        assert s.n_angles == len(ALPHAS)
        assert s.slope_per_rad == pytest.approx(-0.5 if not s.body_subtracted else -1.0)


def test_se_target_and_small_sets():
    rows = make_set(-1.0, 5.0, f=1.0, noise=1e-3)
    (s,) = stability.fit_sets(rows, RIG, se_target=1.0)
    assert s.se_target_met
    (s,) = stability.fit_sets(rows, RIG, se_target=s.slope_se_per_rad / 2)
    assert not s.se_target_met
    (s,) = stability.fit_sets(rows[:2], RIG, se_target=1.0)
    assert s.n_angles == 2 and math.isnan(s.slope_se_per_rad) and not s.se_target_met
    (s,) = stability.fit_sets(rows[:1], RIG)
    assert math.isnan(s.slope_per_rad)
    assert stability.fit_sets([], RIG) == []
    with pytest.raises(ValueError, match='se_target'):
        stability.fit_sets(rows, RIG, se_target=-1)


def test_power_law_fit_recovers_known_parameters():
    st = np.linspace(0.05, 0.5, 12)
    truth = (-0.087, 1.66, -0.027)
    fit = stability.power_law_fit(st, truth[0] * st ** truth[1] + truth[2])
    assert (fit.a, fit.b, fit.c) == pytest.approx(truth, rel=1e-6)
    assert fit.cov.shape == (3, 3) and fit.n == 12
    rng = np.random.default_rng(5)
    sigma = np.full(st.size, 5e-4)
    hits = 0
    for _ in range(40):
        y = truth[0] * st ** truth[1] + truth[2] + sigma * rng.standard_normal(st.size)
        f = stability.power_law_fit(np.r_[0.0, st], np.r_[-0.03, y], sigma=np.r_[1e-3, sigma])  # St=0 ignored
        hits += abs(f.b - truth[1]) < 2 * f.se[1]
    assert hits >= 32       # ~95 % of 2-sigma intervals cover the truth


def test_power_law_fit_reproduces_the_papers_qsbe_fit():
    """Paper (Fig. 4): the QSBE points fit -0.082 St^1.77 - 0.028, a0 = -0.028/0.93 per degree."""
    sts = [RIG.strouhal(f, u) for u in (3, 4, 5, 6) for f in (1, 2, 3, 4, 5)]
    a0 = -0.028 / 0.93
    fit = stability.power_law_fit(sts, a0 * qsbe.slope_factor_full(np.array(sts)))
    assert fit.a == pytest.approx(-0.082, abs=0.004)
    assert fit.b == pytest.approx(1.77, abs=0.1)
    assert fit.c == pytest.approx(-0.028, abs=0.001)


def test_power_law_fit_needs_four_flapping_points():
    with pytest.raises(ValueError, match='at least 4 flapping points'):
        stability.power_law_fit([0.0, 0.1, 0.2, 0.3], [1, 2, 3, 4])
    with pytest.raises(ValueError, match='length'):
        stability.power_law_fit([0.1, 0.2], [1.0])
