"""The paper's fits (issue 12 section 1) on sets with a known truth: power laws, a0, readings."""
import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from flap_analysis import fits, qsbe, stability
from flap_analysis.paper_fits import FitOptions, fit_rows, fit_slopes
from flap_analysis.records import SlopeRow, TrialRow
from flap_common.rig import Rig

RIG = Rig()
DEG = math.pi / 180
A, B, C = -0.087 / DEG, 1.66, -0.027 / DEG          # the paper's experimental fit, per radian


def _slope_rows(st, slope, se, sub=True):
    return [SlopeRow(body_config='half', wind_speed_mps=4.0, frequency_hz=1.0 if s > 0 else 0.0, strouhal=s,
                     n_angles=9, slope_per_rad=y, slope_se_per_rad=e, intercept=0.0, body_subtracted=sub,
                     qsbe_full_per_rad=C * qsbe.slope_factor_full(s))
            for s, y, e in zip(st, slope, se)]


def test_unweighted_power_law_recovers_the_papers_coefficients_and_ignores_st_zero():
    rng = np.random.default_rng(4)
    st = np.concatenate([[0.0, 0.0], np.linspace(0.08, 0.55, 24)])
    se = np.where(np.arange(st.size) % 2, 0.002, 0.02)          # unequal SEs: weighting matters
    y = A * st ** B + C + rng.normal(0, 1, st.size) * 2e-4
    y[:2] = -5.0                                                  # St = 0 must not enter
    got = fits.power_fits(_slope_rows(st, y, se))[('half', True)]
    assert got.a == pytest.approx(A, rel=0.03) and got.b == pytest.approx(B, abs=0.05)
    assert got.c == pytest.approx(C, rel=0.01)
    # independently: scipy's unweighted curve_fit over St > 0
    ref, _ = curve_fit(lambda s, a, b, c: a * s ** b + c, st[2:], y[2:], p0=(A, B, C))
    assert (got.a, got.b, got.c) == pytest.approx(tuple(ref), rel=1e-5)
    weighted = fits.power_fits(_slope_rows(st, y, se), weighted=True)[('half', True)]
    wref, _ = curve_fit(lambda s, a, b, c: a * s ** b + c, st[2:], y[2:], p0=(A, B, C), sigma=se[2:])
    assert (weighted.a, weighted.b, weighted.c) == pytest.approx(tuple(wref), rel=1e-5)
    assert weighted.a != pytest.approx(got.a, rel=1e-6)
    assert fits.per_degree(got).startswith('-0.08') and ' St^1.6' in fits.per_degree(got)


def test_qsbe_power_law_is_the_fit_of_the_full_model_at_the_same_points():
    st = np.array([0.0, 0.12, 0.18, 0.25, 0.31, 0.37, 0.44, 0.52])
    rows = _slope_rows(st, np.full(st.size, -0.5), np.full(st.size, 0.01))
    got = fits.qsbe_power_fits(rows)[('half', True)]
    model = C * np.asarray(qsbe.slope_factor_full(st[1:]))
    ref, _ = curve_fit(lambda s, a, b, c: a * s ** b + c, st[1:], model, p0=(-5, 1.8, C))
    assert (got.a, got.b, got.c) == pytest.approx(tuple(ref), rel=1e-4)
    # the paper's QSBE fit -0.082 St^1.77 - 0.028 per degree comes from a0 = -0.030/deg over its grid
    paper_grid = [2 * 0.313 * 0.5 * f / u for u in (3, 4, 5, 6) for f in (2, 2.5, 3, 3.5, 3.75, 4, 4.5, 5)]
    a0 = -0.0301 / DEG
    rows = [SlopeRow('half', 4.0, 1.0, s, 9, -1.0, 0.01, 0.0, True, qsbe_full_per_rad=a0 * qsbe.slope_factor_full(s))
            for s in paper_grid]
    paper = fits.qsbe_power_fits(rows)[('half', True)]
    assert paper.a * DEG == pytest.approx(-0.082, rel=0.15) and paper.b == pytest.approx(1.77, abs=0.15)
    assert paper.c * DEG == pytest.approx(-0.028, rel=0.05)


def _trial(tid, sub, f, u, a, cm, wings=True, **kw):
    return TrialRow(trial_id=tid, sweep_id='s', body_config='half', wings_attached=wings, wind_speed_mps=u,
                    air_density_kgpm3=1.2, frequency_hz=f, pitch_rad=a, strouhal=RIG.strouhal(f, u),
                    n_wingbeats_used=10, cl=0.1, cd=0.05, cm_le=cm, cn=1.0 * a + 0.1, body_subtracted=sub,
                    nominal_wind_speed_mps=u, **kw)


def test_every_set_fitted_raw_and_subtracted_and_wind_off_left_out():
    alphas = np.radians([-8, -4, 0, 4, 8])
    measured = [_trial(f'w{a}', False, 3.0, 4.0, a, -0.9 * a) for a in alphas]
    measured += [_trial(f'w0{a}', False, 0.0, 4.0, a, -0.7 * a) for a in alphas]
    measured += [_trial(f'off{a}', False, 3.0, 0.0, a, math.nan, wind_off=True) for a in alphas]
    fitted = [_trial(f'w{a}', True, 3.0, 4.0, a, -1.2 * a) for a in alphas]
    rows = fit_rows(fitted, measured)
    assert not any(r.wind_off for r in rows)
    slopes, _ = fit_slopes(fitted, measured, RIG)
    by = {(s.frequency_hz, s.body_subtracted): s for s in slopes}
    assert set(by) == {(3.0, False), (3.0, True), (0.0, False)}
    assert by[(3.0, False)].slope_per_rad == pytest.approx(-0.9)
    assert by[(3.0, True)].slope_per_rad == pytest.approx(-1.2)
    # the raw set uses the raw glide as a0, and every reading has its AC and C_M at the AC
    assert by[(3.0, False)].a0_per_rad == pytest.approx(-0.7)
    assert all(math.isfinite(s.x_ac_chord) and math.isfinite(s.cm_ac) for s in slopes)


def test_reduced_convention_and_effective_wind_options():
    st = 0.3
    c0, c2 = qsbe.reduced_coefficients(convention='small_angle')
    assert (c0, c2) == pytest.approx((0.93, 3.95), abs=0.01)           # the paper's printed eq. 11
    assert qsbe.slope_factor_reduced(st, convention='as_plotted') == pytest.approx(c0 + c2 * st ** 2)
    _, c2t = qsbe.reduced_coefficients(convention='table')
    assert qsbe.slope_factor_reduced(st) == pytest.approx(c0 + c2t * st ** 2)
    alphas = np.radians([-8, -4, 0, 4, 8])
    rows = [_trial(f'g{a}', True, 0.0, 4.0, a, -1.6 * a) for a in alphas]
    rows += [_trial(f'f{a}', True, 4.0, 4.0, a, -2.4 * a) for a in alphas]
    plain = {s.frequency_hz: s for s in stability.fit_sets(rows, RIG, reduced_convention='small_angle',
                                                          effective_wind='rms')}
    # the default (live and offline alike): what the paper printed
    other = {s.frequency_hz: s for s in stability.fit_sets(rows, RIG)}
    assert (stability.PAPER_REDUCED_CONVENTION, stability.PAPER_EFFECTIVE_WIND) == ('as_plotted', 'mean')
    s4 = plain[4.0].strouhal
    assert other[4.0].qsbe_reduced_per_rad == pytest.approx(-1.6 * (c0 + c2 * s4 ** 2))
    assert plain[4.0].qsbe_reduced_per_rad == pytest.approx(-1.6 * (c0 + c2t * s4 ** 2))
    rms = qsbe.mean_effective_wind_ratio(s4, kind='rms')
    mean = qsbe.mean_effective_wind_ratio(s4, kind='mean')
    assert 1 < mean < rms
    assert plain[4.0].slope_eff_per_rad == pytest.approx(-2.4 / rms ** 2)
    assert other[4.0].slope_eff_per_rad == pytest.approx(-2.4 / mean ** 2)
    with pytest.raises(ValueError, match='effective_wind'):
        stability.fit_sets(rows, RIG, effective_wind='median')
    assert FitOptions().a0_weighting == 'mean' and not FitOptions().weighted_power_law
