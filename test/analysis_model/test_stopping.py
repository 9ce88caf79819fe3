"""Stopping rule (issue 27): the running SE against numbers derived independently."""
import math

import numpy as np
import pytest

from flap_analysis.stopping import (REASON_MAX, REASON_SE, RunningSE, StopRule, ar1_mean_variance_factor,
                                    expected_wingbeats)


def ar1(rng, n, rho, sigma, size=None):
    """AR(1) series with marginal SD sigma, started from its stationary distribution."""
    shape = (size, n) if size else (n,)
    e = rng.standard_normal(shape) * sigma * math.sqrt(1 - rho ** 2)
    x = np.empty(shape)
    x[..., 0] = rng.standard_normal(shape[:-1]) * sigma
    for k in range(1, n):
        x[..., k] = rho * x[..., k - 1] + e[..., k]
    return x


@pytest.mark.parametrize('rho,n', [(0.0, 10), (0.3, 30), (0.6, 100), (0.9, 7)])
def test_ar1_factor_is_the_covariance_matrix_sum(rho, n):
    i = np.arange(n)
    brute = (rho ** np.abs(i[:, None] - i[None, :])).sum() / n      # n var(mean) / s^2
    assert ar1_mean_variance_factor(rho, n) == pytest.approx(brute, rel=1e-12)


def test_running_sums_match_numpy():
    x = np.random.default_rng(1).normal(3.0, 0.5, 57)
    r = RunningSE()
    r.extend(x)
    assert r.mean == pytest.approx(x.mean())
    assert r.variance == pytest.approx(x.var(ddof=1))
    d = x - x.mean()
    rho = (d[1:] * d[:-1]).sum() / (d * d).sum()
    assert r.rho == pytest.approx(min(max(rho, 0.0), 0.95))


def test_se_covers_the_true_scatter_of_the_mean_with_serial_correlation():
    rng = np.random.default_rng(7)
    rho, sigma, n = 0.5, 1.0, 120
    xs = ar1(rng, n, rho, sigma, size=3000)
    true_sd = sigma * math.sqrt(ar1_mean_variance_factor(rho, n) / n)
    assert xs.mean(axis=1).std() == pytest.approx(true_sd, rel=0.05)    # the generator is right
    ses, naive = [], []
    for x in xs[:600]:
        r = RunningSE()
        r.extend(x)
        ses.append(r.se)
        naive.append(math.sqrt(r.variance / n))
    # the corrected SE is close to the truth (the lag-1 estimate is biased low by ~(1+4rho)/n)
    assert np.mean(ses) == pytest.approx(true_sd, rel=0.12)
    # an SE that took the wingbeats as independent would be ~sqrt(3) too small at rho 0.5
    assert np.mean(naive) < 0.65 * true_sd


def test_negative_correlation_never_shrinks_the_se():
    x = np.array([1.0, -1.0] * 20)
    r = RunningSE()
    r.extend(x)
    assert r.rho == 0.0
    assert r.se == pytest.approx(math.sqrt(r.variance / r.n))


def test_rule_stops_at_the_first_wingbeat_meeting_the_target():
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 1.0, 1000)
    rule = StopRule(se_target=0.15, min_wingbeats=30, max_wingbeats=500)
    n, why, r = rule.run(x)
    assert why == REASON_SE and 30 <= n < 500
    # the same wingbeats one short did not meet the target (unless held by the minimum)
    prev = RunningSE()
    prev.extend(x[:n - 1])
    assert n == 30 or prev.se > 0.15
    assert r.se <= 0.15


def test_rule_min_and_max():
    rule = StopRule(se_target=1e-9, min_wingbeats=5, max_wingbeats=40)
    n, why, _ = rule.run(np.random.default_rng(0).normal(size=100))
    assert (n, why) == (40, REASON_MAX)
    easy = StopRule(se_target=10.0, min_wingbeats=12, max_wingbeats=40)
    assert easy.run(np.random.default_rng(0).normal(size=100))[:2] == (12, REASON_SE)
    with pytest.raises(ValueError, match='min_wingbeats'):
        StopRule(se_target=0.1, min_wingbeats=50, max_wingbeats=40)
    with pytest.raises(ValueError, match='finite'):
        RunningSE().add(math.nan)


def test_expected_wingbeats():
    rule = StopRule(se_target=0.1, min_wingbeats=30, max_wingbeats=180)
    assert expected_wingbeats(1.0, 0.0, rule, 180) == 100.0        # 1/sqrt(n) <= 0.1
    assert expected_wingbeats(0.1, 0.0, rule, 180) == 30.0         # held by the minimum
    assert expected_wingbeats(5.0, 0.0, rule, 180) == 180.0        # never reached
    assert expected_wingbeats(1.0, 0.5, rule, 180) > 290 / 2       # rho 0.5: about 3x as many, capped


def test_live_window_averages_whole_wingbeats_and_stops_where_the_offline_rule_does():
    from flap_analysis.stopping import LiveWindow
    rng = np.random.default_rng(5)
    f, fs, n_beats = 4.0, 1000, 200
    per = int(fs / f)
    beat_moment = rng.normal(0.01, 0.002, n_beats)          # one mean pitch moment per wingbeat
    t = np.arange(n_beats * per) * 1_000_000                 # 1 kHz in ns
    w = np.zeros((t.size, 6))
    ripple = 0.05 * np.sin(2 * np.pi * np.arange(per) / per)   # phase-locked: averages away per beat
    w[:, 4] = -(np.repeat(beat_moment, per) + np.tile(ripple, n_beats))
    rule = StopRule(se_target=3e-4, min_wingbeats=30, max_wingbeats=180)
    n_off, why_off, _ = rule.run(beat_moment)
    live = LiveWindow(rule, le_offset_m=0.0)
    got = None
    for k in range(0, t.size, 50):                         # 20 Hz blocks, marks as the motor sends them
        for b in range(k // per, (k + 50) // per + 1):
            if b * per >= k and b * per < k + 50:
                live.add_mark(int(t[b * per]))
        live.add_samples(t[k:k + 50], w[k:k + 50])
        got = live.poll()
        if got:
            break
    assert (live.running.n, got) == (n_off, why_off)
    assert live.end_ns == t[n_off * per]
    assert live.running.mean == pytest.approx(beat_moment[:n_off].mean(), abs=1e-12)
