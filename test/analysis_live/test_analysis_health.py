"""The live analysis' /diagnostics (flap_analysis.analysis_health): counts and lag derived by hand
from a sequence of stamped events and results, and the levels at the thresholds."""
import pytest

from flap_analysis.analysis_health import (ABORT, END, ERROR, NS, OK, START, WARN, AnalysisLimits,
                                           AnalysisStats, AnalysisTracker, assess)


def ended(tr, sweep, trial, t_s):
    tr.on_event(START, sweep, trial, int((t_s - 2) * NS))
    tr.on_event(END, sweep, trial, int(t_s * NS))


def test_lag_in_trials_and_seconds_of_stamp_and_late_trials():
    tr = AnalysisTracker()
    ended(tr, 's1', 'a', 10.0)
    s = tr.stats
    assert (s.trials_ended, s.lag_trials, s.lag_s) == (1, 1, 0.0)    # one pending, nothing newer
    ended(tr, 's1', 'b', 25.0)
    ended(tr, 's1', 'c', 42.5)
    s = tr.stats
    assert (s.lag_trials, s.lag_s) == (3, 32.5)                       # 42.5 - 10.0
    tr.on_result('s1', 'a', int(10.0 * NS), True, '')
    s = tr.stats
    assert (s.trials_analysed, s.lag_trials, s.lag_s, s.trials_late) == (1, 2, 17.5, 1)  # 42.5 - 25
    tr.on_result('s1', 'b', int(25.0 * NS), False, 'too few wingbeats (2 < 3)')
    tr.on_result('s1', 'c', int(42.5 * NS), True, '')
    s = tr.stats
    assert (s.trials_analysed, s.lag_trials, s.lag_s) == (3, 0, 0.0)
    assert (s.trials_late, s.trials_invalid, s.last_invalid_reason) == (2, 1, 'too few wingbeats (2 < 3)')
    assert s.newest_end_ns == int(42.5 * NS)


def test_an_aborted_or_redone_window_is_no_longer_pending_and_a_new_sweep_starts_over():
    tr = AnalysisTracker()
    ended(tr, 's1', 'a', 10.0)
    tr.on_event(ABORT, 's1', 'a', int(11 * NS))          # the data was incomplete: redone
    assert tr.stats.lag_trials == 0
    ended(tr, 's1', 'a', 20.0)
    assert (tr.stats.trials_ended, tr.stats.lag_trials) == (2, 1)
    tr.on_result('s1', 'a', int(20.0 * NS), False, 'x')
    ended(tr, 's2', 'a', 100.0)
    s = tr.stats
    assert (s.sweep_id, s.trials_ended, s.trials_analysed, s.trials_invalid, s.lag_trials) == ('s2', 1, 0, 0, 1)


LIMITS = AnalysisLimits(lag_warn_trials=2, lag_error_trials=5, lag_warn_s=60.0, lag_error_s=300.0,
                        late_warn=3, invalid_warn=1, invalid_error=4)


@pytest.mark.parametrize('stats, level, words', [
    (AnalysisStats(), OK, 'waiting for trials'),
    (AnalysisStats(trials_ended=4, trials_analysed=3, lag_trials=1), OK, '3 trial(s) analysed, 1 pending'),
    (AnalysisStats(lag_trials=2, lag_s=12.0), WARN, '2 trial(s), 12.0 s of stamp'),
    (AnalysisStats(lag_trials=1, lag_s=59.9), OK, ''),
    (AnalysisStats(lag_trials=1, lag_s=60.0), WARN, 'analysis lags'),
    (AnalysisStats(lag_trials=5, lag_s=10.0), ERROR, 'analysis lags: 5 trial(s)'),
    (AnalysisStats(lag_trials=3, lag_s=300.0), ERROR, '300.0 s'),
    (AnalysisStats(trials_invalid=1, last_invalid_reason='no wind'), WARN, '1 invalid trial(s), last: no wind'),
    (AnalysisStats(trials_invalid=4, last_invalid_reason='no wind'), ERROR, '4 invalid'),
    (AnalysisStats(trials_late=2), OK, ''),
    (AnalysisStats(trials_late=3), WARN, '3 trial(s) reduced only after the next'),
])
def test_levels_at_the_thresholds(stats, level, words):
    h = assess(stats, LIMITS)
    assert h.level == level and words in h.message, h.message
    assert h.values['lag_trials'] == stats.lag_trials and h.values['trials_invalid'] == stats.trials_invalid


def test_zero_turns_a_threshold_off_and_a_warn_above_its_error_is_refused():
    off = AnalysisLimits(lag_warn_trials=0, lag_error_trials=0, lag_warn_s=0.0, lag_error_s=0.0,
                         late_warn=0, invalid_warn=0, invalid_error=0)
    assert assess(AnalysisStats(lag_trials=99, lag_s=1e4, trials_late=9, trials_invalid=9), off).level == OK
    with pytest.raises(ValueError, match='lag_\\*_trials.*WARN threshold \\(6\\).*ERROR threshold \\(5\\)'):
        AnalysisLimits(lag_warn_trials=6, lag_error_trials=5).check()
    AnalysisLimits(lag_warn_trials=6, lag_error_trials=0).check()     # ERROR off: any WARN is fine
