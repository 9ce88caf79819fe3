"""QSBE model against independently derived numbers (reference.py: adaptive quadrature on the
paper's dimensional formulas; Bessel functions from their Poisson integrals)."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference as ref  # noqa: E402

from flap_analysis import qsbe  # noqa: E402

THETA = math.pi / 6
LHAT = 0.25 / 0.313


def test_reduced_coefficients_are_the_papers_093_and_395_with_small_angle_strouhal():
    p = ref.span_mean_rhat2(LHAT)                          # <rhat^2> over the span
    c0_ref = ref.bessel_j0(THETA)
    # expansion 1 + 2 k^2 with k = pi St_sa rhat sin(phi), <cos(theta) sin^2 phi> = J1/theta
    c2_sa_ref = 2 * math.pi ** 2 * p * ref.bessel_j1_over_x(THETA)
    c0, c2_sa = qsbe.reduced_coefficients(THETA, LHAT, convention='small_angle')
    _, c2_table = qsbe.reduced_coefficients(THETA, LHAT, convention='table')
    assert c0 == pytest.approx(c0_ref, abs=1e-12)
    assert c2_sa == pytest.approx(c2_sa_ref, rel=1e-12)
    assert round(c0, 2) == 0.93
    assert round(c2_sa, 2) == 3.95            # the paper's 3.95 multiplies St_sa^2 ...
    assert round(c2_table, 2) == 4.33         # ... in Table 1's St the coefficient is 4.33
    assert c2_table == pytest.approx(c2_sa * (THETA / math.sin(THETA)) ** 2, rel=1e-12)


def test_paper_gain_11_to_63_percent_needs_the_strouhal_conversion():
    gains = qsbe.slope_factor_reduced(np.array([0.2, 0.4]), THETA, LHAT) - 1
    assert [round(100 * g) for g in gains] == [11, 63]
    # independent: plug St_sa = St theta/sin(theta) into 0.9326 + 3.9469 St_sa^2
    c0, c2 = ref.bessel_j0(THETA), 2 * math.pi ** 2 * ref.span_mean_rhat2(LHAT) * ref.bessel_j1_over_x(THETA)
    for st, g in zip((0.2, 0.4), gains):
        assert g == pytest.approx(c0 + c2 * (st * THETA / math.sin(THETA)) ** 2 - 1, abs=1e-12)
    # without the conversion the statement would fail (9 % and 56 %)
    assert [round(100 * (c0 + c2 * st ** 2 - 1)) for st in (0.2, 0.4)] == [9, 56]


@pytest.mark.parametrize('st', [0.05, 0.3, 0.51])
def test_full_model_matches_adaptive_quadrature_of_the_si_formulas(st):
    assert qsbe.slope_factor_full(st, THETA, LHAT) == pytest.approx(ref.slope_factor(st), abs=1e-7)


@pytest.mark.parametrize('variant', ['no_cos', 'geometric_aoa', 'no_wind'])
def test_variants_match_adaptive_quadrature(variant):
    expected = ref.slope_factor(0.35, variant=variant)
    assert qsbe.slope_factor_full(0.35, THETA, LHAT, variant) == pytest.approx(expected, abs=1e-7)


def test_other_amplitude_matches_quadrature():
    theta = math.radians(60)
    f = ref.frequency_for(0.25, theta)
    h = 1e-4
    plus = ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, h, f, theta), f)
    minus = ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, -h, f, theta), f)
    assert qsbe.slope_factor_full(0.25, theta, LHAT) == pytest.approx((plus - minus) / (2 * h), abs=1e-7)


def test_fixed_wing_limit_and_gliding():
    assert qsbe.slope_factor_full(0.0, 1e-9, LHAT) == 1.0
    assert qsbe.slope_factor_full(0.0, 1e-9, LHAT, gliding_at_zero=False) == pytest.approx(1.0, abs=1e-12)
    assert qsbe.slope_factor_full(1e-6, 1e-6, LHAT) == pytest.approx(1.0, abs=1e-9)
    assert qsbe.slope_factor_reduced(1e-6, 0.0, LHAT) == pytest.approx(1.0, abs=1e-9)
    for v in qsbe.VARIANTS:
        assert qsbe.slope_factor_full(0.0, THETA, LHAT, v) == 1.0   # gliding: wings at midstroke


def test_jump_at_st_zero_comes_from_the_cos_term():
    j0 = ref.bessel_j0(THETA)
    tiny = 1e-7
    assert qsbe.slope_factor_full(tiny, THETA, LHAT) == pytest.approx(j0, abs=1e-9)      # jump 1 -> 0.93
    assert qsbe.slope_factor_full(tiny, THETA, LHAT, 'no_cos') == pytest.approx(1.0, abs=1e-9)  # no jump
    assert qsbe.slope_factor_full(tiny, THETA, LHAT, 'geometric_aoa') == pytest.approx(j0, abs=1e-9)
    assert qsbe.slope_factor_full(tiny, THETA, LHAT, 'no_wind') == pytest.approx(j0, abs=1e-9)


def test_variant_small_st_terms_are_2_1_minus1():
    """To O(k^2): full 1 + 2k^2, geometric 1 + k^2, no_wind 1 - k^2 (k = pi St_sa rhat sin phi)."""
    st = 0.01
    x = (math.pi * st * THETA / math.sin(THETA)) ** 2 * ref.span_mean_rhat2(LHAT) * ref.bessel_j1_over_x(THETA)
    j0 = ref.bessel_j0(THETA)
    assert qsbe.slope_factor_full(st, THETA, LHAT) - j0 == pytest.approx(2 * x, rel=1e-3)
    assert qsbe.slope_factor_full(st, THETA, LHAT, 'geometric_aoa') - j0 == pytest.approx(x, rel=1e-3)
    assert qsbe.slope_factor_full(st, THETA, LHAT, 'no_wind') - j0 == pytest.approx(-x, rel=1e-3)
    assert qsbe.slope_factor_full(st, THETA, LHAT, 'no_cos') - 1 == pytest.approx(2 * x / ref.bessel_j1_over_x(THETA) / 2, rel=1e-3)


def test_effective_wind_closed_form_is_the_rms_and_the_mean_is_less():
    for st in (0.1, 0.4):
        rms = qsbe.mean_effective_wind_ratio(st, THETA, LHAT, 'rms')
        for alpha in (0.0, 0.25):   # the RMS does not depend on alpha
            assert rms == pytest.approx(math.sqrt(ref.effective_wind(st, THETA, alpha, 2)), abs=1e-10)
        mean = qsbe.mean_effective_wind_ratio(st, THETA, LHAT, 'mean')
        assert mean == pytest.approx(ref.effective_wind(st, THETA, 0.0, 1), abs=1e-9)
        assert 1.0 < mean < rms


def test_analytic_slope_equals_central_difference_of_the_moment():
    st = np.array([0.1, 0.45])
    h = 1e-5
    for v in qsbe.VARIANTS:
        num = (qsbe.cycle_mean_moment(h, st, THETA, LHAT, v) - qsbe.cycle_mean_moment(-h, st, THETA, LHAT, v)) / (2 * h)
        np.testing.assert_allclose(qsbe.slope_factor_full(st, THETA, LHAT, v), num, atol=1e-8)


def test_moment_matches_quadrature_at_finite_alpha():
    f = ref.frequency_for(0.4, THETA)
    expected = ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, 0.2, f, THETA), f)
    assert qsbe.cycle_mean_moment(0.2, 0.4, THETA, LHAT) == pytest.approx(expected, abs=1e-9)


def test_grid_broadcasts_like_scalar_calls():
    st = np.array([0.0, 0.15, 0.5])
    th = np.radians([10.0, 30.0, 45.0, 70.0])
    grid = qsbe.slope_factor_full(st[:, None], th[None, :], LHAT)
    red = qsbe.slope_factor_reduced(st[:, None], th[None, :], LHAT)
    wind = qsbe.mean_effective_wind_ratio(st[:, None], th[None, :], LHAT, 'mean')
    assert grid.shape == red.shape == wind.shape == (3, 4)
    for i, s in enumerate(st):
        for j, t in enumerate(th):
            assert grid[i, j] == pytest.approx(qsbe.slope_factor_full(s, t, LHAT), abs=1e-12)
            assert red[i, j] == pytest.approx(qsbe.slope_factor_reduced(s, t, LHAT), abs=1e-15)


def test_strouhal_conversion_round_trip():
    assert qsbe.small_angle_strouhal(0.5, THETA) == pytest.approx(0.5 * THETA / 0.5)
    assert qsbe.table_strouhal(qsbe.small_angle_strouhal(0.37, 1.1), 1.1) == pytest.approx(0.37)
    assert qsbe.small_angle_strouhal(0.2, 0.0) == 0.2


@pytest.mark.parametrize('call, match', [
    (lambda: qsbe.slope_factor_full(-0.1), 'strouhal'),
    (lambda: qsbe.slope_factor_full(np.nan), 'strouhal'),
    (lambda: qsbe.slope_factor_full(0.1, variant='nope'), 'variant'),
    (lambda: qsbe.slope_factor_full(0.1, amplitude_rad=2.0), 'amplitude'),
    (lambda: qsbe.slope_factor_reduced(0.1, span_ratio=1.5), 'span_ratio'),
    (lambda: qsbe.mean_effective_wind_ratio(0.1, kind='median'), 'kind'),
])
def test_bad_input_is_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize('st, theta_deg', [(1.5, 30.0), (3.0, 60.0)])
def test_large_strouhal_stays_accurate(st, theta_deg):
    """Far beyond the paper's St: the quadrature refines itself (the singularity nears the axis)."""
    theta = math.radians(theta_deg)
    f = ref.frequency_for(st, theta)
    h = 1e-4
    plus = ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, h, f, theta), f)
    minus = ref.cycle_span_mean(lambda t, r: ref.blade_moment(t, r, -h, f, theta), f)
    assert qsbe.slope_factor_full(st, theta, LHAT) == pytest.approx((plus - minus) / (2 * h), abs=1e-6)
    grid = qsbe.slope_factor_full(np.linspace(0, st, 60)[:, None], np.radians(np.linspace(5, 80, 60))[None, :])
    assert grid.shape == (60, 60) and np.all(np.isfinite(grid))
