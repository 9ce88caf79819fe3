"""The averaging window: END after the (n+1)-th wingbeat plus a margin; gliding by duration."""
import pytest
from flap_sweep.steps import window_margin_s
from flap_sweep.trials import TrialSpec
from flap_sweep.window import NS, Window


def spec(f, n=3, duration=0.0):
    return TrialSpec('t', 'half', True, 4.0, f, 0.0, n if f else 0, duration)


def test_flapping_window_holds_n_complete_wingbeats():
    w = Window(spec(2.0, n=3), start_ns=10 * NS)
    for t in (9.9, 10.0):              # at or before START: not inside
        w.add_wingbeat(int(t * NS))
    stamps = [10.2, 10.7, 11.2, 11.7]   # 4 = n + 1 stamps -> 3 complete wingbeats
    for t in stamps[:-1]:
        w.add_wingbeat(int(t * NS))
        assert w.end_ns is None and not w.closed(100 * NS)
    w.add_wingbeat(int(stamps[-1] * NS))
    margin = window_margin_s(2.0)
    assert margin > 0 and w.end_ns == int(11.7 * NS) + int(round(margin * NS))
    assert not w.closed(w.end_ns - 1) and w.closed(w.end_ns)
    assert w.n_complete_wingbeats == 3
    w.add_wingbeat(int(12.2 * NS))     # after the window is complete: ignored
    assert w.n_complete_wingbeats == 3


def test_repeated_or_backward_stamps_are_ignored():
    w = Window(spec(1.0, n=2), start_ns=0)
    for t in (1, 1, 0.5, 2):
        w.add_wingbeat(int(t * NS))
    assert w.stamps == [1 * NS, 2 * NS] and w.end_ns is None


def test_gliding_window_is_its_duration():
    w = Window(spec(0.0, duration=1.5), start_ns=5 * NS)
    w.add_wingbeat(6 * NS)
    assert w.end_ns == int(6.5 * NS) and w.stamps == []
    assert w.closed(int(6.5 * NS)) and not w.closed(int(6.4 * NS))


def test_sample_coverage_finds_the_gaps_inside_a_window():
    from flap_sweep.window import SampleCoverage
    cov = SampleCoverage()
    rate, n = 1000.0, 100                     # blocks of 0.1 s
    t0 = 10 * NS
    for k in range(30):                       # 3 s of samples, block 12..19 missing (0.8 s)
        if not 12 <= k < 20:
            cov.add_block(t0 + k * n * NS // 1000, n, rate)
    assert cov.latest_ns == t0 + 3 * NS - NS // 1000
    assert cov.gaps(t0 + NS // 10, t0 + NS) == []                       # before the hole
    gaps = cov.gaps(t0, t0 + int(2.5 * NS))
    assert len(gaps) == 1
    a, b = gaps[0]
    assert (b - a) / NS == pytest.approx(0.801, abs=1e-6)               # last sample to next sample
    # a window reaching past the newest sample is not covered
    assert cov.gaps(t0 + 2 * NS, t0 + 4 * NS)[-1][1] == t0 + 4 * NS
    # a window before any sample: all of it is a gap
    assert cov.gaps(0, NS) == [(0, NS)]
    # the tolerance is in sample periods: a hole of 4 periods passes at 5, fails at 3
    cov2 = SampleCoverage()
    cov2.add_block(0, 10, rate)
    cov2.add_block(13 * NS // 1000, 10, rate)    # samples 10, 11, 12 missing: 4 periods apart
    assert cov2.gaps(0, 22 * NS // 1000, 5.0) == []
    assert len(cov2.gaps(0, 22 * NS // 1000, 3.0)) == 1
