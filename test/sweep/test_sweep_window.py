"""The averaging window: END after the (n+1)-th wingbeat plus a margin; gliding by duration."""
from flap_common.window import window_margin_s
from flap_sweep.trials import TrialSpec
from flap_sweep.window import NS, Window


def spec(f, n=3, duration=0.0):
    return TrialSpec('t', 'half', True, 4.0, f, 0.0, n if f else 0, duration)


def test_flapping_window_holds_n_complete_wingbeats():
    w = Window(spec(2.0, n=3), start_ns=10 * NS)
    w.add_wingbeat(int(9.9 * NS))       # before START: not inside
    stamps = [10.0, 10.5, 11.0, 11.5]   # 4 = n + 1 stamps in [START, END] (closed: START counts)
    for t in stamps[:-1]:
        w.add_wingbeat(int(t * NS))
        assert w.end_ns is None and not w.closed(100 * NS)
    w.add_wingbeat(int(stamps[-1] * NS))
    margin = window_margin_s(2.0)
    assert margin > 0 and w.end_ns == int(11.5 * NS) + int(round(margin * NS))
    assert not w.closed(w.end_ns - 1) and w.closed(w.end_ns)
    assert w.n_complete_wingbeats == 3
    w.add_wingbeat(int(12.0 * NS))     # after the window is complete: ignored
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



def test_sample_counter_wants_the_daq_streaming_through_the_window():
    from flap_sweep.window import SampleCounter
    rate = 1000.0

    def counter(points):
        c = SampleCounter()
        for k, (total, eff) in enumerate(points):      # one status a second, stamps 10, 11, ... s
            c.add_status((10 + k) * NS, total, rate, eff)
        return c
    start, end = int(11.5 * NS), int(13.2 * NS)
    steady = counter([(1000 * k, rate) for k in range(6)])
    assert steady.check(start, end) == ''
    assert steady.check(start, int(20 * NS)).startswith('no /ft/status after END')
    assert steady.check(int(5 * NS), end).startswith('no /ft/status from before START')
    # a loaded machine: the DAQ publishes at 40 % of its rate (late, not lost): still whole
    assert counter([(400 * k, 400.0) for k in range(6)]).check(start, end) == ''
    # ... but a stall around the window is not
    why = counter([(0, rate), (1000, rate), (1050, 50.0), (1100, 50.0), (2100, rate)]).check(start, end)
    assert why.startswith('the DAQ stalled around the window') and '50 Hz of 1000 Hz' in why
    # almost nothing published across the window
    assert counter([(0, rate), (1000, rate), (1100, 100.0), (1200, 100.0), (1300, 100.0), (2300, rate)]
                   ).check(start, end).startswith('only 300 of ~3000')
    # a DAQ killed and restarted inside the window: its counter starts again
    assert 'restarted' in counter([(0, rate), (1000, rate), (2000, rate), (400, rate), (1400, rate)]
                                  ).check(start, end)
    c = counter([(0, rate), (1000, rate)])
    assert c.streaming_since(11 * NS) and not c.streaming_since(int(11.5 * NS))
    c.add_status(12 * NS, 1050, rate, 50.0)
    assert not c.streaming_since(11 * NS)
