"""The averaging window: END after the (n+1)-th wingbeat plus a margin; gliding by duration."""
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
