"""The reviewer's statistics (flap_analysis.stats) against synthetic sets with a known truth."""
import math

import numpy as np
import pytest

from flap_analysis import stats
from flap_analysis.stability import power_law_fit
from flap_common.rig import Rig

RIG = Rig()
# the analysed matrix's flapping (U, f) sets (plans/paper.yaml): 3-5 m/s at 0.1-5 Hz, 6 m/s at 0.1-4 Hz
SETS = [(u, f) for u in (3.0, 4.0, 5.0) for f in (0.1, 2, 2.5, 3, 3.5, 3.75, 4, 4.5, 5)] + \
       [(6.0, f) for f in (0.1, 2, 2.5, 3, 3.5, 3.75, 4)]
ST = np.array([RIG.strouhal(f, u) for u, f in SETS])
TRUE = (-5.0, 1.66, -1.55)      # per radian: about the paper's -0.087 St^1.66 - 0.027 per degree


def law(st, a, b, c):
    return a * st ** b + c


@pytest.mark.parametrize('weighted', [False, True])
def test_95_percent_intervals_cover_the_truth(weighted):
    rng = np.random.default_rng(26)
    sigma = np.full(ST.size, 0.03) * (1 + ST)       # heteroscedastic, known to the weighted fit
    cover = np.zeros(3)
    n = 200
    for _ in range(n):
        y = law(ST, *TRUE) + sigma * rng.standard_normal(ST.size)
        fit = power_law_fit(ST, y, sigma=sigma if weighted else None)
        s = stats.power_law_summary(fit, 0.95, weighted=weighted)
        for i, p in enumerate((s.a, s.b, s.c)):
            cover[i] += p.lo <= TRUE[i] <= p.hi
    frac = cover / n
    assert np.all((frac >= 0.90) & (frac <= 0.99)), frac


def test_b_equal_2_test_holds_its_size_and_finds_1_66():
    rng = np.random.default_rng(3)
    rejections = 0
    for _ in range(200):
        y = law(ST, -5.0, 2.0, -1.55) + 0.03 * rng.standard_normal(ST.size)
        rejections += stats.power_law_summary(power_law_fit(ST, y)).b2_p < 0.05
    assert 2 <= rejections <= 20                      # about 5 % of 200
    y = law(ST, *TRUE) + 0.01 * rng.standard_normal(ST.size)
    s = stats.power_law_summary(power_law_fit(ST, y))
    assert s.b2_p < 1e-3 and s.dof == ST.size - 3 and s.distribution == f't({ST.size - 3})'


def test_model_agreement_chi2_with_a_common_a0_error():
    rng = np.random.default_rng(5)
    f = 0.93 + 4.33 * ST ** 2
    ses = np.full(ST.size, 0.02)
    a0, a0_se = -1.72, 0.03
    chi2 = []
    for _ in range(300):
        a0_true = a0 + a0_se * rng.standard_normal()      # the model's a0 is itself an estimate
        y = a0_true * f + ses * rng.standard_normal(ST.size)
        chi2.append(stats.model_agreement(y, ses, f, a0, a0_se).chi2)
    assert np.mean(chi2) == pytest.approx(ST.size, rel=0.1)
    # ignoring a0's error would overstate the disagreement
    y = (a0 + 3 * a0_se) * f
    assert stats.model_agreement(y, ses, f, a0, a0_se).chi2 < stats.model_agreement(y, ses, f, a0, 0.0).chi2 / 5


def test_a0_standard_error():
    assert stats.a0_standard_error([0.3, 0.4]) == pytest.approx(0.25)            # sqrt(0.09 + 0.16) / 2
    assert stats.a0_standard_error([0.3, 0.4], 'weighted') == pytest.approx(1 / math.sqrt(1 / 0.09 + 1 / 0.16))
    assert math.isnan(stats.a0_standard_error([0.3, float('nan')]))


def test_cm_ac_se_through_eq_13_matches_a_monte_carlo():
    """Per-wingbeat C_M_LE and C_N draws; the set's C_M_AC = mean over trials of mean(cm + x cn)."""
    rng = np.random.default_rng(9)
    n_trials, n_beats, x = 12, 40, 0.31
    sd_m = rng.uniform(0.005, 0.02, n_trials)
    sd_n = rng.uniform(0.02, 0.08, n_trials)
    predicted = stats.cm_ac_se_paper(sd_m, sd_n, [n_beats] * n_trials, x)
    means = []
    for _ in range(3000):
        m = rng.standard_normal((n_trials, n_beats)) * sd_m[:, None]
        c = rng.standard_normal((n_trials, n_beats)) * sd_n[:, None]
        means.append(float(np.mean((m + x * c).mean(axis=1))))
    assert np.std(means) == pytest.approx(predicted, rel=0.06)
    assert math.isnan(stats.cm_ac_se_paper(sd_m, [math.nan] * n_trials, [n_beats] * n_trials, x))
