"""The recorder's wait between a stop signal and closing the bag (flap_sweep.recorder_drain), on an
injected clock: it closes once the rig is at rest or silent and the sweep is done, at the bound,
or at a second signal; with nothing of the rig seen it closes at once."""
import pytest

from flap_sweep import recorder_drain as D
from flap_sweep.recorder_drain import MOTOR, SWEEP, TUNNEL, Latest, ShutdownDrain

RUNNING, RAMPING, IDLE, ESTOP = 2, 1, 0, 4


def motor(t, f, mode):
    return Latest(t, D.wings_at_rest(f, mode), f'mode {mode} at {f} Hz')


def tunnel(t, u, setpoint):
    return Latest(t, D.fan_at_rest(u, setpoint), f'{u} m/s')


def sweep(t, state):
    return Latest(t, D.sweep_at_rest(state), state)


def test_nothing_of_the_rig_seen_closes_at_once():
    d = ShutdownDrain(30.0)
    d.signal(100.0, 'SIGINT')
    v = d.verdict(100.0, {SWEEP: sweep(90.0, 'RECORD')}, {})
    assert v.close and 'nothing to wait for' in v.reason


@pytest.mark.parametrize('f, mode, rest', [(0.0, IDLE, True), (0.0, ESTOP, True), (0.0, RAMPING, False),
                                           (0.3, RAMPING, False), (4.0, RUNNING, False),
                                           (float('nan'), IDLE, False)])
def test_wings_at_rest_means_frequency_zero_and_not_moving(f, mode, rest):
    assert D.wings_at_rest(f, mode) is rest


@pytest.mark.parametrize('u, sp, rest', [(0.05, 0.0, True), (0.5, 0.0, False), (0.0, 3.0, False),
                                         (float('nan'), 0.0, False)])
def test_fan_at_rest_means_setpoint_zero_and_slow(u, sp, rest):
    assert D.fan_at_rest(u, sp) is rest


def test_waits_for_the_ramp_down_then_closes_at_rest():
    d = ShutdownDrain(30.0)
    d.signal(0.0, 'SIGINT')
    for t, f, mode in [(0.0, 4.0, RUNNING), (1.0, 3.0, RAMPING), (3.9, 0.1, RAMPING)]:
        v = d.verdict(t, {MOTOR: motor(t, f, mode), TUNNEL: tunnel(t, 0.0, 0.0)}, {})
        assert not v.close and '/motor/state' in v.reason and '/tunnel/state' not in v.reason
    v = d.verdict(4.0, {MOTOR: motor(4.0, 0.0, IDLE), TUNNEL: tunnel(4.0, 0.0, 0.0)}, {})
    assert v.close and 'at rest after 4.0 s' in v.reason and '/motor/state at rest' in v.reason


def test_a_silent_topic_counts_as_its_node_gone_after_silent_s():
    d = ShutdownDrain(30.0)
    d.signal(0.0, 'SIGTERM')
    latest = {MOTOR: motor(0.0, 0.0, IDLE), TUNNEL: tunnel(0.5, 2.0, 0.0)}   # fan still spinning down
    assert not d.verdict(2.5, latest, {}).close          # 2.0 s silent: not yet
    v = d.verdict(2.6, latest, {})
    assert v.close and '/tunnel/state silent for 2.1 s' in v.reason


def test_no_publisher_left_counts_as_gone_once_what_it_sent_is_in():
    d = ShutdownDrain(30.0)
    d.signal(0.0, 'SIGINT')
    latest = {MOTOR: motor(0.9, 2.0, RAMPING)}
    assert not d.verdict(1.3, latest, {MOTOR: False}).close
    assert not d.verdict(1.0, latest, {MOTOR: True}).close    # its last messages may still be queued
    v = d.verdict(1.3, latest, {MOTOR: True})
    assert v.close and '/motor/state gone' in v.reason


def test_the_sweep_is_waited_for_until_terminal_or_gone_never_by_silence():
    d = ShutdownDrain(30.0)
    d.signal(0.0, 'SIGINT')
    rig = {MOTOR: motor(10.0, 0.0, IDLE), TUNNEL: tunnel(10.0, 0.0, 0.0)}
    # its status is latched, published on change: 10 s without one says nothing
    assert not d.verdict(10.0, {**rig, SWEEP: sweep(-5.0, 'RECORD')}, {SWEEP: False}).close
    assert d.verdict(10.0, {**rig, SWEEP: sweep(-5.0, 'RECORD')}, {SWEEP: True}).close
    assert not d.verdict(10.0, {**rig, SWEEP: Latest(9.9, False, 'ABORT of t1')}, {SWEEP: True}).close
    assert d.verdict(10.0, {**rig, SWEEP: sweep(9.0, 'CANCELLED')}, {SWEEP: False}).close


def test_the_bound_ends_the_wait_and_says_what_was_still_awaited():
    d = ShutdownDrain(30.0)
    d.signal(50.0, 'SIGINT')
    latest = {MOTOR: motor(79.9, 1.0, RAMPING)}
    assert not d.verdict(79.9, latest, {}).close
    v = d.verdict(80.0, {MOTOR: motor(80.0, 1.0, RAMPING)}, {})
    assert v.close and 'shutdown_drain_s (30 s) reached' in v.reason and '/motor/state' in v.reason


def test_a_second_signal_closes_at_once_but_a_duplicate_delivery_does_not():
    d = ShutdownDrain(30.0)
    d.signal(0.0, 'SIGINT')
    d.signal(0.1, 'SIGINT')           # the process group's SIGINT and launch's: one stop
    latest = {MOTOR: motor(1.0, 3.0, RAMPING)}
    assert not d.verdict(1.0, latest, {}).close
    d.signal(1.5, 'SIGTERM')
    v = d.verdict(1.5, latest, {})
    assert v.close and 'a second signal (SIGTERM)' in v.reason


def test_without_a_signal_the_wait_starts_at_the_first_question():
    d = ShutdownDrain(5.0)            # an exception or the lifecycle shutdown: no signal
    latest = {MOTOR: motor(10.0, 3.0, RUNNING)}
    assert not d.verdict(10.0, latest, {}).close
    assert d.verdict(15.0, {MOTOR: motor(15.0, 1.0, RAMPING)}, {}).close


def test_a_bad_bound_is_refused():
    with pytest.raises(ValueError, match='finite number of seconds'):
        ShutdownDrain(float('nan'))
