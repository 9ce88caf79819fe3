"""The night's settle check: the first wingbeats of each window against the rest."""
import math
from types import SimpleNamespace

import numpy as np

from flap_analysis.settle_check import FIRST_WINGBEATS, settle_lines, settle_z
from flap_analysis.reduction import reduce_trial
from flap_analysis.bagreader import ContractReader
from support.synthetic import SetTruth, campaign_trials, write_campaign


def test_settle_z_by_hand():
    # n = 8, k = 2: means 2 and 0, sd^2 = 6/7, SE = sd * sqrt(1/2 + 1/6): z = sqrt(7)
    assert abs(settle_z(np.array([2, 2, 0, 0, 0, 0, 0, 0.0])) - math.sqrt(7)) < 1e-12
    assert math.isnan(settle_z(np.ones(20)))          # no scatter
    assert math.isnan(settle_z(np.arange(7.0)))       # too short to split


def _ar1(rng, n, rho=0.3):
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for i in range(1, n):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho ** 2) * e[i]
    return x


def _rows(transient, seed=3, trials=400, n=40):
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(trials):
        x = _ar1(rng, n)
        x[:FIRST_WINGBEATS] += transient * np.exp(-np.arange(FIRST_WINGBEATS) / 2.0)
        rows.append(SimpleNamespace(valid=True, settle_z=settle_z(x)))
    return rows


def test_a_settled_night_is_not_flagged_and_a_transient_of_a_third_of_the_noise_is():
    lines, problems = settle_lines(_rows(0.0))
    assert lines and 'mean z' in lines[0] and problems == []
    lines, problems = settle_lines(_rows(0.3))
    assert len(problems) == 1 and 'settle.wingbeat_s' in problems[0]


def test_too_few_trials_say_nothing():
    assert settle_lines(_rows(1.0, trials=5)) == ([], [])


def test_reduce_trial_fills_settle_z_for_flapping_windows(tmp_path):
    ts = campaign_trials({('half', 4.0, 3.0): SetTruth(-0.8, 0.01)}, [0.0, 0.1], SetTruth(0.2, 0.0),
                         n_wingbeats=12, glide_s=1.0)
    write_campaign(tmp_path / 'bag', ts, rate_hz=500, seed=2)
    rows = [reduce_trial(w) for _, w in ContractReader([str(tmp_path / 'bag')]).windows()]
    flapping = [r for r in rows if r.frequency_hz > 0]
    assert flapping and all(math.isfinite(r.settle_z) for r in flapping)
    assert all(math.isnan(r.settle_z) for r in rows if r.frequency_hz == 0)
