"""The sweep's /diagnostics level (flap_sweep.sweep_health) from numbers and from a real
SweepMachine driven through its phases: OK running, WARN redone / held / lease gap, ERROR failed."""
from flap_sweep import state_machine as sm
from flap_sweep.sweep_health import (ERROR, OK, WARN, GapMeter, SweepLimits, SweepSnapshot, assess,
                                     category, snapshot)
from test_sweep_state_machine import make_plan, start

RUNNING = dict(phase='TRIAL', running=True, sweep_id='s', state='RECORD', trial_index=2, n_trials=10,
               n_done=2, attempt=1, eta_s=123.4, heartbeat_gap_s=0.1, heartbeat_subscribers=2)


def test_categories_of_every_phase():
    assert [category(p) for p in ('IDLE', 'DONE', 'CANCELLED')] == ['idle'] * 3
    assert [category(p) for p in ('TRIAL', 'FINAL', 'RESUME_SETTLE')] == ['running'] * 3
    assert [category(p) for p in ('PAUSED', 'SUSPENDED')] == ['paused'] * 2
    assert {category(p) for p in ('SAFING', 'STOPPING', 'STOPPING_FAILED', 'FAILING')} == {'make-safe'}
    assert category('FAILED') == 'failed'


def test_idle_and_a_normal_run_are_ok_with_trial_and_eta():
    h = assess(SweepSnapshot())
    assert (h.level, h.message, h.values['state'], h.values['lease']) == (OK, 'idle', 'idle', 'released')
    h = assess(SweepSnapshot(**RUNNING))
    assert h.level == OK and 'trial 3/10 (RECORD)' in h.message
    assert (h.values['trial'], h.values['eta_s'], h.values['trials_redone'], h.values['lease']) == \
        ('3/10', '123', 0, 'held')


def test_a_redo_and_given_up_trials_warn():
    h = assess(SweepSnapshot(**{**RUNNING, 'attempt': 2, 'n_redone': 1}))
    assert h.level == WARN and 'trial 3 is being redone (attempt 2)' in h.message
    assert h.values['trials_redone'] == 1
    h = assess(SweepSnapshot(**{**RUNNING, 'n_failed': 2}))
    assert h.level == WARN and '2 trial(s) given up' in h.message


def test_held_sweeps_warn_with_what_they_wait_for():
    h = assess(SweepSnapshot(**{**RUNNING, 'phase': 'PAUSED', 'state': 'PAUSED'}))
    assert h.level == WARN and '/sweep/resume' in h.message and h.values['state'] == 'paused'
    h = assess(SweepSnapshot(**{**RUNNING, 'rig_change_pending': 'tail, wings off'}))
    assert h.level == WARN and 'tail, wings off' in h.message and '/sweep/confirm_rig_change' in h.message
    h = assess(SweepSnapshot(**{**RUNNING, 'phase': 'SUSPENDED', 'suspend_reasons': ('sensor stale',)}))
    assert h.level == WARN and 'suspended: sensor stale' in h.message


def test_lease_gap_warns_above_its_threshold_only():
    limits = SweepLimits(heartbeat_gap_warn_s=0.5)
    assert assess(SweepSnapshot(**{**RUNNING, 'heartbeat_gap_s': 0.49}), limits).level == OK
    h = assess(SweepSnapshot(**{**RUNNING, 'heartbeat_gap_s': 0.51}), limits)
    assert h.level == WARN and 'lease at risk: 0.51 s' in h.message
    h = assess(SweepSnapshot(**{**RUNNING, 'heartbeat_subscribers': 0}))
    assert h.level == WARN and 'lease heartbeat' in h.message
    # idle: no lease is held, so neither is checked
    assert assess(SweepSnapshot(heartbeat_gap_s=9.0, heartbeat_subscribers=0)).level == OK


def test_failures_are_errors_and_make_safe_is_named():
    h = assess(SweepSnapshot(phase='FAILED', result_message='3 failures in a row, last: x; rig safe'))
    assert h.level == ERROR and h.message.startswith('sweep failed: 3 failures') and h.values['state'] == 'failed'
    h = assess(SweepSnapshot(phase='FAILED', n_failed=1, result_message='could not make the rig safe (MAKE_SAFE): '
                             'MAKE_SAFE not confirmed after 60 s'))
    assert h.level == ERROR and h.message.startswith('MAKE_SAFE could not confirm') and 'given up' in h.message
    h = assess(SweepSnapshot(phase='FAILED', result_message='x', fan_unconfirmed=True))
    assert h.level == ERROR and 'CHECK THE FAN' in h.message


def test_gap_meter_reports_the_longest_gap_including_the_open_one():
    assert GapMeter().take(5.0) is None
    g2 = GapMeter()
    for t in (0.0, 0.1, 0.2, 0.9, 1.0):
        g2.beat(t)
    assert abs(g2.take(1.05) - 0.7) < 1e-12       # the 0.2 -> 0.9 gap
    g2.beat(1.1)
    assert abs(g2.take(3.1) - 2.0) < 1e-12        # no beat since 1.1: the open gap counts
    g2.reset()
    assert g2.take(10.0) is None


def test_snapshot_of_a_machine_through_redo_and_a_failed_make_safe():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    rig.run_until(lambda: rig.m.state == 'RECORD' and rig.m.current == trials[1])
    s = snapshot(rig.m, 'sw', True, heartbeat_gap_s=0.1, heartbeat_subscribers=1)
    assert (s.trial_index, s.n_trials, s.n_done, s.attempt, s.n_redone) == (1, 2, 1, 1, 0)
    assert assess(s).level == OK and s.eta_s > 0
    rig.feed(sm.Suspend(('sensor stale: no /ft/status',)))
    h = assess(snapshot(rig.m, 'sw', True, heartbeat_gap_s=0.1, heartbeat_subscribers=1))
    assert h.level == WARN and h.values['state'] == 'make-safe' and 'sensor stale' in h.message
    rig.complete()
    rig.feed(sm.Clear())
    rig.complete()                                 # resume settle: the trial starts again
    rig.run_until(lambda: rig.m.state == 'RECORD')
    s = snapshot(rig.m, 'sw', True, heartbeat_gap_s=0.1, heartbeat_subscribers=1)
    assert (s.attempt, s.n_redone) == (2, 1)
    assert assess(s).level == WARN and 'being redone (attempt 2)' in assess(s).message
    # cancel, and the stop is never confirmed: the state machine's message gives the ERROR
    rig.feed(sm.Cancel())
    rig.fail('no answer from /motor/stop')
    h = assess(snapshot(rig.m, 'sw', False))
    assert h.level == ERROR and h.message.startswith('MAKE_SAFE could not confirm the rig safe')
    assert h.values['state'] == 'failed' and h.values['lease'] == 'released'


def test_a_completed_sweep_with_a_given_up_trial_stays_warn_when_idle():
    rig, _ = start(make_plan(frequencies_hz=[1.0, 2.0]))
    for _ in range(2):                   # the trial and its one redo
        rig.run_until(lambda: rig.m.state == 'SPIN_UP')
        rig.fail('the motor refused 1 Hz')
    rig.run_to_end()
    h = assess(snapshot(rig.m, 'sw', False))
    assert h.level == WARN and h.values['state'] == 'idle' and h.values['trials_failed'] == 1
    assert 'sweep done' in h.values['result']
