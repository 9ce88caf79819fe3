"""TrialAssembler: out-of-order feeds, late samples, ABORT, orphan events, bounded memory."""
import numpy as np
import pytest

from flap_analysis.assembler import ABORT, END, START, TrialAssembler
from flap_analysis.trialspec import TrialSpec

NS = 10 ** 9
SPEC = TrialSpec(trial_id='t1', body_config='half', wind_speed_mps=4.0, frequency_hz=2.0,
                 pitch_rad=0.1, n_wingbeats=4)


def samples(t0_s, t1_s, rate=1000):
    t = np.arange(int(t0_s * NS), int(t1_s * NS), NS // rate, dtype=np.int64)
    w = np.zeros((t.size, 6))
    w[:, 0] = t / NS                     # fx carries the time: easy to check what was kept
    return t, w


def test_window_collects_prebuffered_and_late_samples():
    asm = TrialAssembler(prebuffer_s=2.0, grace_s=5.0)
    asm.add_tunnel(int(9.0 * NS), 4.0, 1.2)
    asm.add_wrench(*samples(9.0, 10.5))           # arrives before START: pre-buffer
    for k in range(6):
        asm.add_wingbeat(int((10.2 + 0.5 * k) * NS), 100 + k)
    asm.add_event(10 * NS, START, 's', SPEC)
    asm.add_wrench(*samples(10.5, 12.0))
    asm.add_event(13 * NS, END, 's', SPEC)        # END before the last samples arrive
    assert asm.pop_complete() == []               # wrench has not reached END yet
    asm.add_wrench(*samples(12.0, 13.2))
    assert asm.pop_complete() == []               # nor has /tunnel/state: a state may still come
    asm.add_tunnel(int(13.1 * NS), 4.5, 1.2)      # after END: not averaged
    (win,) = asm.pop_complete()
    assert win.start_ns == 10 * NS and win.end_ns == 13 * NS
    assert win.t_ns[0] == 10 * NS and win.t_ns[-1] == 13 * NS
    assert win.t_ns.size == 3001 and np.all(np.diff(win.t_ns) > 0)
    np.testing.assert_allclose(win.wrench[:, 0], win.t_ns / NS)
    assert list(win.wingbeat_index) == [100, 101, 102, 103, 104, 105]
    assert win.tunnel_source == 'before-start' and win.wind_speed_mps == 4.0
    assert asm.open_windows() == 0


def test_shuffled_chunks_and_duplicates_give_sorted_unique_samples():
    asm = TrialAssembler(grace_s=100)
    asm.add_event(1 * NS, START, 's', SPEC)
    t, w = samples(1.0, 3.0)
    chunks = np.array_split(np.arange(t.size), 17)
    rng = np.random.default_rng(0)
    for k in rng.permutation(len(chunks)):
        asm.add_wrench(t[chunks[k]], w[chunks[k]])
    asm.add_wrench(t[:50], w[:50])                 # duplicate delivery
    asm.add_tunnel(int(1.5 * NS), 5.0, 1.1)
    asm.add_tunnel(int(2.5 * NS), 6.0, 1.3)
    asm.add_event(int(2.9 * NS), END, 's', SPEC)
    asm.add_wingbeat(int(3.5 * NS), 9)             # wingbeat past END: wingbeats are known
    asm.add_tunnel(int(3.0 * NS), 9.0, 9.0)        # the tunnel stream passes END
    (win,) = asm.pop_complete()
    assert np.all(np.diff(win.t_ns) > 0) and win.t_ns.size == 1901
    assert win.tunnel_source == 'window' and win.wind_speed_mps == pytest.approx(5.5)
    assert win.air_density_kgpm3 == pytest.approx(1.2)


def test_flapping_window_waits_for_wingbeats_then_grace():
    asm = TrialAssembler(grace_s=2.0)
    asm.add_event(0, START, 's', SPEC)
    asm.add_wrench(*samples(0.0, 3.5))
    asm.add_event(3 * NS, END, 's', SPEC)
    assert asm.pop_complete() == []                # wingbeats up to END not seen yet
    asm.add_tunnel(int(5.5 * NS), 4.0, 1.2)        # 2.5 s of later traffic: give up waiting
    (win,) = asm.pop_complete()
    assert win.wingbeat_ns.size == 0 and win.problem == ''


def test_abort_discards_and_orphans_are_reported():
    asm = TrialAssembler()
    asm.add_event(0, START, 's', SPEC)
    asm.add_wrench(*samples(0.0, 1.0))
    asm.add_event(1 * NS, ABORT, 's', SPEC)
    assert asm.pop_complete() == [] and asm.aborted == [('s', 't1')]
    other = TrialSpec(trial_id='t2', frequency_hz=0.0, duration_s=1.0)
    asm.add_event(2 * NS, END, 's', other)
    (win,) = asm.pop_complete()
    assert 't2' in win.problem and 'without a matching START' in win.problem
    asm.add_event(3 * NS, START, 's', other)
    (win,) = asm.flush()
    assert 'no END' in win.problem and 't2' in win.problem
    with pytest.raises(ValueError, match='unknown TrialEvent.event 7'):
        asm.add_event(4 * NS, 7, 's', other)


def test_memory_is_bounded_by_open_windows():
    asm = TrialAssembler(prebuffer_s=1.0, grace_s=1.0)
    glide = TrialSpec(trial_id='g', frequency_hz=0.0, duration_s=2.0)
    peak = 0
    for k in range(10):                           # 10 trials of 2 s at 1 kHz, 3 s apart
        t0 = 3.0 * k
        asm.add_event(int(t0 * NS), START, 's', TrialSpec(**{**glide.__dict__, 'trial_id': f'g{k}'}))
        for a in np.arange(t0, t0 + 3.0, 0.1):
            asm.add_wrench(*samples(a, a + 0.1))
            asm.add_tunnel(int(a * NS), 4.0, 1.2)
            peak = max(peak, asm.buffered_samples())
            if abs(a - (t0 + 2.0)) < 1e-9:
                asm.add_event(int((t0 + 2.0) * NS), END, 's',
                              TrialSpec(**{**glide.__dict__, 'trial_id': f'g{k}'}))
            asm.pop_complete()
    assert peak <= 2001 + 1100 + 100               # one window + pre-buffer + one chunk


def test_wrench_lagging_the_events_by_many_seconds():
    """A starved recorder logs the F/T samples ~20 s after the events: wait for them."""
    def feed(asm):
        out = []
        asm.add_tunnel(0, 4.0, 1.2)
        for k in range(3):                                   # three gliding trials, 2 s each, 3 s apart
            spec = TrialSpec(trial_id=f'g{k}', frequency_hz=0.0, duration_s=2.0)
            asm.add_event(int((3 * k + 1) * NS), START, 's', spec)
            asm.add_event(int((3 * k + 3) * NS), END, 's', spec)
            asm.add_tunnel(int((3 * k + 3.5) * NS), 4.0, 1.2)
            out += asm.pop_complete()
        for a in np.arange(0.0, 10.0, 0.5):                  # the samples, 20 s late
            asm.add_wrench(*samples(a, a + 0.5))
            out += asm.pop_complete()
        return out + asm.flush()
    wins = feed(TrialAssembler(prebuffer_s=30.0, grace_s=None))
    assert [w.trial_id for w in wins] == ['g0', 'g1', 'g2']
    assert all(w.t_ns.size == 2001 and w.problem == '' for w in wins)
    # the live node's "any stream" grace would have closed them empty: the test can fail
    early = feed(TrialAssembler(prebuffer_s=30.0, grace_s=0.4))
    assert sum(w.t_ns.size for w in early) < 3 * 2001


def test_flapping_window_closes_when_the_wrench_is_past_end_without_wingbeats():
    asm = TrialAssembler(grace_s=None, wrench_grace_s=1.0)
    asm.add_event(0, START, 's', SPEC)
    asm.add_wrench(*samples(0.0, 3.5))
    asm.add_event(3 * NS, END, 's', SPEC)
    assert asm.pop_complete() == []                # no wingbeat at/after END, wrench only 0.5 s past
    asm.add_wrench(*samples(3.5, 4.1))
    (win,) = asm.pop_complete()
    assert win.t_ns[-1] == 3 * NS


def test_a_tunnel_state_that_arrives_after_the_samples_past_end_is_still_averaged():
    """Issue 13.5: a recorder (or node) may get a /tunnel/state stamped inside the window after
    samples stamped past END; the window waits for the tunnel stream, as the live node does, so
    the bag's reduction averages the same states as the live one."""
    asm = TrialAssembler(prebuffer_s=2.0, grace_s=None)
    glide = TrialSpec(trial_id='g', body_config='half', wings_attached=False, wind_speed_mps=4.0,
                      frequency_hz=0.0, duration_s=1.0)
    asm.add_tunnel(int(0.95 * NS), 4.0, 1.2)
    asm.add_event(1 * NS, START, 's', glide)
    asm.add_tunnel(int(1.5 * NS), 4.0, 1.2)
    asm.add_wrench(*samples(1.0, 2.5))
    asm.add_event(2 * NS, END, 's', glide)
    assert asm.pop_complete() == []               # samples are past END, the tunnel is not
    asm.add_tunnel(int(1.95 * NS), 4.3, 1.21)     # late, stamped inside the window
    asm.add_tunnel(int(2.05 * NS), 9.9, 9.9)
    (win,) = asm.pop_complete()
    assert win.n_tunnel_states == 2 and win.wind_speed_mps == pytest.approx(4.15)
    assert win.air_density_kgpm3 == pytest.approx(1.205)


def test_a_dead_tunnel_stream_delays_a_window_by_the_wrench_grace_only():
    asm = TrialAssembler(prebuffer_s=2.0, grace_s=None, wrench_grace_s=2.0)
    glide = TrialSpec(trial_id='g', frequency_hz=0.0, duration_s=1.0)
    asm.add_tunnel(int(1.5 * NS), 4.0, 1.2)
    asm.add_event(1 * NS, START, 's', glide)
    asm.add_event(2 * NS, END, 's', glide)
    asm.add_wrench(*samples(1.0, 3.9))
    assert asm.pop_complete() == []
    asm.add_wrench(*samples(3.9, 4.1))            # 2 s of samples past END: close without the tunnel
    (win,) = asm.pop_complete()
    assert win.wind_speed_mps == 4.0 and win.n_tunnel_states == 1
