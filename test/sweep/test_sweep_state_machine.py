"""The sweep state machine without ROS: every transition, pause/resume, suspenders, cancel,
drift repeat, failures, early stop and crash-resume from a journal."""
import math

import pytest

from flap_sweep import state_machine as sm
from flap_sweep import steps as st
from flap_sweep.journal import Journal, completed_ids, read_journal
from flap_sweep.plan import parse_plan
from flap_sweep.trials import expand
from sweep_driver import FakeRig


def make_plan(**over):
    data = {'name': 't', 'body_configs': ['half'], 'wings': [True], 'wind_speeds_mps': [4.0],
            'frequencies_hz': [2.0], 'angles_deg': [0.0], 'n_wingbeats': 5, 'gliding_window_s': 1.0,
            'settle': {'wind_s': 1.0, 'pitch_s': 1.0, 'wingbeat_s': 1.0, 'tare_s': 1.0,
                       'resume_s': 2.0, 'rig_change_s': 1.0}}
    data.update(over)
    return parse_plan(data)


def start(plan, completed=(), **kw):
    trials = expand(plan)
    rig = FakeRig(sm.SweepMachine(plan, trials, completed), **kw)
    rig.feed(sm.Start())
    return rig, trials


def test_one_trial_walks_every_step_in_protocol_order():
    rig, trials = start(make_plan())
    rig.run_to_end()
    # the protocol of the issue: set wind -> set pitch -> tare -> spin up -> settle -> record ->
    # spin down -> post-tare; a tare always has the wind off and the wings still
    assert rig.states == [
        'SPIN_DOWN', 'RIG_CHANGE', 'SETTLE_RIG',
        'SET_WIND', 'SETTLE_WIND', 'SET_PITCH', 'SETTLE_PITCH', 'SETTLE_TARE', 'TARE',
        'SET_WIND', 'SETTLE_WIND', 'SPIN_UP', 'SETTLE_WINGBEAT', 'RECORD',
        'SPIN_DOWN', 'SET_WIND', 'SETTLE_WIND', 'SETTLE_TARE', 'POST_TARE', 'DONE']
    winds = [s.wind_speed_mps for s in rig.steps_of(st.SetWind)]
    assert winds == [0.0, 4.0, 0.0]
    assert rig.steps_of(st.SetRig) == [st.SetRig('half', True)]
    assert [type(e) for e in rig.effects if not isinstance(e, sm.Do)] == \
        [sm.TrialStarted, sm.TrialCompleted, sm.Finished]
    assert rig.m.result.success and rig.m.counts.completed == 1
    assert rig.m.eta_s() == 0.0


def test_tare_at_each_new_angle_only():
    rig, trials = start(make_plan(angles_deg=[-2.0, 2.0], frequencies_hz=[0.0, 2.0],
                                  tare={'when': 'new_angle', 'post_trial': False}))
    rig.run_to_end()
    assert len(trials) == 4 and rig.m.counts.completed == 4
    # tares happen before the first trial of each angle, with the pitch already there
    tare_pitches = []
    pitch = None
    for e in rig.of(sm.Do):
        if isinstance(e.step, st.SetPitch):
            pitch = e.step.pitch_rad
        if isinstance(e.step, st.Tare):
            tare_pitches.append(pitch)
    assert tare_pitches == [math.radians(-2.0), math.radians(2.0)]
    # the last trial ends flapping: the sweep leaves the wings still and the wind off
    final = [e.step for e in rig.of(sm.Do)][-2:]
    assert final == [st.SetWingbeat(0.0), st.SetWind(0.0)]


def test_tare_every_trial_and_never():
    rig, _ = start(make_plan(frequencies_hz=[0.0, 1.0, 2.0], tare={'when': 'every_trial', 'post_trial': False}))
    rig.run_to_end()
    assert len(rig.steps_of(st.Tare)) == 3
    rig, _ = start(make_plan(frequencies_hz=[0.0, 1.0, 2.0], tare={'when': 'never'}))
    rig.run_to_end()
    assert rig.steps_of(st.Tare) == [] and rig.m.counts.completed == 3


def test_rig_change_between_wings_on_and_body_only():
    rig, trials = start(make_plan(wings=[True, False], body_configs=['half', 'tail']))
    rig.run_to_end()
    assert rig.steps_of(st.SetRig) == [st.SetRig('half', True), st.SetRig('half', False),
                                       st.SetRig('tail', True), st.SetRig('tail', False)]
    # wings always still before a rig change
    dos = [e.step for e in rig.of(sm.Do)]
    for i, s in enumerate(dos):
        if isinstance(s, st.SetRig) and i > 0:
            before = [x for x in dos[:i] if isinstance(x, st.SetWingbeat)]
            assert before[-1].frequency_hz == 0.0


def test_stale_step_answers_are_ignored():
    rig, _ = start(make_plan())
    old = rig.pending
    rig.complete()
    state = rig.m.state
    assert rig.feed(sm.StepDone(old.seq)) == [] and rig.m.state == state
    assert rig.feed(sm.StepFailed(old.seq, 'late')) == [] and rig.m.state == state


def test_pause_waits_for_the_safe_point_and_resume_continues():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    rig.run_until(lambda: rig.m.state == 'RECORD')
    rig.feed(sm.Pause())
    assert rig.m.state == 'RECORD' and rig.m.pause_requested
    rig.run_until(lambda: rig.m.state == 'PAUSED')
    assert rig.m.counts.completed == 1 and len(rig.of(sm.TrialStarted)) == 1
    assert rig.step is None                        # nothing moves while paused
    rig.feed(sm.Pause())                           # idempotent
    assert rig.m.state == 'PAUSED'
    rig.feed(sm.Resume())
    assert rig.m.state != 'PAUSED' and rig.of(sm.TrialStarted)[-1].spec == trials[1]
    rig.run_to_end()
    assert rig.m.counts.completed == 2


def test_resume_without_pause_is_harmless_and_pause_after_last_trial_pauses():
    rig, _ = start(make_plan())
    rig.feed(sm.Resume())
    rig.run_until(lambda: rig.m.state == 'POST_TARE')
    rig.feed(sm.Pause())
    rig.complete()
    assert rig.m.state == 'PAUSED'
    rig.feed(sm.Resume())
    rig.run_to_end()
    assert rig.m.state == 'DONE'


@pytest.mark.parametrize('reason, wind_off', [
    ('sensor stale: last /ft/status 4.0 s ago', False),
    ('sensor saturated: an axis is above its saturation fraction', True),
    ('wind out of band: 3.10 m/s vs the trial\'s 4.00 m/s (band 0.3 m/s)', False),
    ('motor FAULT: driver overcurrent (clear it with /motor/reset)', False),
])
def test_each_suspender_makes_safe_waits_and_redoes_the_trial(reason, wind_off):
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    rig.run_until(lambda: rig.m.state == 'RECORD' and rig.m.current == trials[1])
    out = rig.feed(sm.Suspend((reason,)))
    kinds = [type(e) for e in out]
    assert kinds == [sm.AbortWindow, sm.TrialAborted, sm.Do]
    assert out[1].final is False and reason in out[1].reason
    assert out[2].step == st.MakeSafe(wind_off, reason)
    assert rig.m.state == 'MAKE_SAFE' and rig.m.suspend_reasons == (reason,)
    rig.complete()
    assert rig.m.state == 'SUSPENDED' and rig.step is None
    rig.feed(sm.Suspend((reason, 'sensor stale: x')))       # more reasons while held: still held
    assert rig.m.state == 'SUSPENDED' and rig.step is None
    rig.feed(sm.Clear())
    assert rig.m.state == 'RESUME_SETTLE' and rig.step == st.Settle(2.0, 'resume')
    rig.complete()
    restarted = rig.of(sm.TrialStarted)[-1]
    assert restarted.spec == trials[1] and restarted.attempt == 2
    # the redo re-establishes everything: a fresh wind-off tare, then wind, then spin-up
    redo = []
    while rig.m.state != 'RECORD':
        redo.append(rig.step)
        rig.complete()
    assert st.Tare('pre') in redo and st.SetWind(4.0) in redo and st.SetWingbeat(2.0) in redo
    rig.run_to_end()
    done = [e.spec.trial_id for e in rig.of(sm.TrialCompleted)]
    assert done == [t.trial_id for t in trials] and rig.m.result.success


def test_suspend_between_steps_and_clear_during_make_safe():
    rig, trials = start(make_plan())
    rig.run_until(lambda: rig.m.state == 'SETTLE_PITCH')
    out = rig.feed(sm.Suspend(('motor state stale: no /motor/state',)))
    assert not any(isinstance(e, sm.AbortWindow) for e in out)        # no window was open
    rig.feed(sm.Clear())                                              # cleared before safe
    assert rig.m.state == 'MAKE_SAFE'
    rig.complete()
    assert rig.m.state == 'RESUME_SETTLE'
    rig.run_to_end()
    assert rig.m.counts.completed == 1


def test_a_trial_that_keeps_tripping_is_given_up():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0], suspenders={'max_trips_per_trial': 2}))
    for _ in range(2):
        rig.run_until(lambda: rig.m.state == 'RECORD')
        rig.feed(sm.Suspend(('sensor saturated',)))
        rig.complete()
        rig.feed(sm.Clear())
        rig.complete()
    aborted = rig.of(sm.TrialAborted)
    assert [a.final for a in aborted] == [False, True]
    rig.run_to_end()
    assert rig.m.counts.failed == 1 and rig.m.counts.completed == 1
    assert not rig.m.result.success


def test_suspend_while_paused_holds_then_returns_to_paused():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    rig.feed(sm.Pause())
    rig.run_until(lambda: rig.m.state == 'PAUSED')
    rig.feed(sm.Suspend(('sensor stale: x',)))
    rig.complete()
    assert rig.m.state == 'SUSPENDED'
    rig.feed(sm.Clear())
    rig.complete()
    assert rig.m.state == 'PAUSED'
    rig.feed(sm.Resume())
    rig.run_to_end()
    assert rig.m.counts.completed == 2


@pytest.mark.parametrize('where', ['RECORD', 'SETTLE_WIND', 'PAUSED', 'SUSPENDED'])
def test_cancel_is_a_safe_stop_from_anywhere(where):
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    if where == 'PAUSED':
        rig.feed(sm.Pause())
    if where == 'SUSPENDED':
        rig.run_until(lambda: rig.m.state == 'RECORD')
        rig.feed(sm.Suspend(('sensor stale: x',)))
        rig.complete()
    rig.run_until(lambda: rig.m.state == where)
    out = rig.feed(sm.Cancel())
    assert out[-1] == sm.Do(rig.m.seq, st.MakeSafe(True, 'cancel'))
    if where == 'RECORD':
        assert isinstance(out[0], sm.AbortWindow) and isinstance(out[1], sm.TrialAborted)
    assert rig.m.state == 'STOPPING'
    assert rig.feed(sm.Cancel()) == []           # a second cancel changes nothing
    assert rig.feed(sm.Suspend(('sensor stale: y',))) == []   # nor does a suspender now
    rig.complete()
    assert rig.m.state == 'CANCELLED' and isinstance(rig.effects[-1], sm.Finished)
    assert not rig.m.result.success and rig.step is None
    assert rig.feed(sm.Resume()) == []


def test_drift_beyond_threshold_repeats_the_trial_once():
    # tare 1 = pre, tare 2 = post: a step of 0.2 N > 0.05 N on Fx; the repeat starts from tare 2's
    # offsets and its post-tare (3) agrees with them
    rig, trials = start(make_plan(drift={'max_force_n': 0.05, 'policy': 'repeat', 'max_repeats': 1}),
                        offsets=lambda n: [0.2 if n >= 2 else 0.0, 0, 0, 0, 0, 0])
    rig.run_to_end()
    completed = rig.of(sm.TrialCompleted)
    assert [c.outcome['accepted'] for c in completed] == [False, True]
    assert completed[0].outcome['drift_exceeded'] and completed[0].outcome['drift_force_n'] == pytest.approx(0.2)
    # the first window is withdrawn with an ABORT, the repeat is the same trial id
    assert [a.spec.trial_id for a in rig.of(sm.AbortWindow)] == [trials[0].trial_id]
    assert [s.attempt for s in rig.of(sm.TrialStarted)] == [1, 2]
    assert rig.m.counts.repeats == 1 and rig.m.counts.completed == 1 and rig.m.counts.marked == 0


def test_drift_policy_mark_and_exhausted_repeats_mark_the_trial():
    rig, _ = start(make_plan(drift={'max_torque_nm': 0.001, 'policy': 'mark'}),
                   offsets=lambda n: [0, 0, 0, 0, 0.01 * n, 0])
    rig.run_to_end()
    (c,) = rig.of(sm.TrialCompleted)
    assert c.outcome['accepted'] and c.outcome['drift_exceeded']
    assert c.outcome['drift_torque_nm'] == pytest.approx(0.01)
    assert rig.m.counts.marked == 1 and not rig.of(sm.AbortWindow)
    # every tare drifts: one repeat, then accepted with a mark
    rig, _ = start(make_plan(drift={'policy': 'repeat', 'max_repeats': 1}),
                   offsets=lambda n: [0.1 * n, 0, 0, 0, 0, 0])
    rig.run_to_end()
    assert [c.outcome['accepted'] for c in rig.of(sm.TrialCompleted)] == [False, True]
    assert rig.m.counts.marked == 1


def test_drift_within_threshold_is_accepted_with_its_numbers():
    rig, _ = start(make_plan(), offsets=lambda n: [0.01 * n, 0, 0, 0.001 * n, 0, 0])
    rig.run_to_end()
    (c,) = rig.of(sm.TrialCompleted)
    assert not c.outcome['drift_exceeded']
    assert c.outcome['drift_force_n'] == pytest.approx(0.01)
    assert c.outcome['drift_torque_nm'] == pytest.approx(0.001)


def test_unknown_offsets_do_not_block_the_trial():
    rig, _ = start(make_plan(), offsets=lambda n: None)
    rig.run_to_end()
    (c,) = rig.of(sm.TrialCompleted)
    assert c.outcome['accepted'] and 'unknown' in c.outcome['drift']


def test_a_failed_step_makes_safe_and_redoes_the_trial_once():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    rig.run_until(lambda: rig.m.state == 'SPIN_UP')
    first = rig.m.current
    out = rig.fail('the motor refused 1 Hz')
    assert isinstance(out[0], sm.TrialAborted) and not out[0].final
    assert 'SPIN_UP failed: the motor refused 1 Hz; redoing the trial' in out[0].reason
    assert out[-1].step == st.MakeSafe(False, 'SPIN_UP failed')
    out = rig.complete()                                   # the rig is safe: the same trial again
    started = [e for e in out if isinstance(e, sm.TrialStarted)]
    assert [(e.spec, e.attempt) for e in started] == [(first, 2)]
    rig.run_to_end()
    assert rig.m.counts.failed == 0 and rig.m.counts.completed == 2
    assert rig.m.result.success, rig.m.result.message


def test_a_step_that_fails_again_fails_the_trial_and_the_sweep_goes_on():
    rig, trials = start(make_plan(frequencies_hz=[1.0, 2.0]))
    for attempt in (1, 2):
        rig.run_until(lambda: rig.m.state == 'SPIN_UP')
        assert rig.m.current.frequency_hz == 1.0 and rig.m.attempts[rig.m.current.trial_id] == attempt
        out = rig.fail('the motor refused 1 Hz')
    assert out[0].final and out[0].reason.endswith('failed again, given up')
    rig.run_to_end()
    assert rig.m.counts.failed == 1 and rig.m.counts.completed == 1
    assert [c.spec.frequency_hz for c in rig.of(sm.TrialCompleted)] == [2.0]
    assert not rig.m.result.success and '1 failed' in rig.m.result.message


def test_a_completed_trial_between_two_failures_resets_the_count():
    rig, _ = start(make_plan(frequencies_hz=[0.5, 1.0, 2.0, 3.0]))
    for _ in range(2):                           # 0.5 Hz fails twice: given up (2 in a row)
        rig.run_until(lambda: rig.m.state == 'SPIN_UP')
        rig.fail('refused')
    rig.run_until(lambda: rig.m.counts.completed == 1)       # 1 Hz completes
    for _ in range(2):                           # 2 Hz fails twice: 2 in a row again, not 4
        rig.run_until(lambda: rig.m.state == 'SPIN_UP')
        rig.fail('refused')
    rig.run_to_end()
    assert rig.m.state == 'DONE' and (rig.m.counts.failed, rig.m.counts.completed) == (2, 2)


def test_three_failures_in_a_row_stop_the_sweep_safely():
    rig, trials = start(make_plan(frequencies_hz=[0.5, 1.0, 2.0, 3.0]))
    for _ in range(3):                 # the first trial and its redo, then the second trial
        rig.run_until(lambda: rig.m.state == 'SPIN_UP')
        rig.fail('refused')
    assert rig.m.state == 'STOPPING' and rig.step == st.MakeSafe(True, 'sweep failed')
    rig.complete()
    assert rig.m.state == 'FAILED' and '3 failures in a row' in rig.m.result.message
    # the first trial failed for good; the second, stopped before its redo, is left for --resume
    assert rig.m.counts.failed == 1 and rig.m.counts.completed == 0
    aborted = rig.of(sm.TrialAborted)
    assert [a.final for a in aborted] == [False, True, False]


def test_failing_to_make_safe_ends_the_sweep_and_says_so():
    rig, _ = start(make_plan())
    rig.run_until(lambda: rig.m.state == 'RECORD')
    rig.feed(sm.Cancel())
    rig.fail('no answer from /motor/stop')
    assert rig.m.state == 'FAILED' and 'could not make the rig safe' in rig.m.result.message


def test_early_stop_skips_the_remaining_angles_of_a_set():
    plan = make_plan(early_stop=True, wings=[True, False], angles_deg=[-4, -2, 0, 2, 4],
                     order=['body_config', 'wings', 'wind_speed', 'frequency', 'angle'])
    rig, trials = start(plan)
    rig.run_until(lambda: rig.m.counts.completed == 2 and rig.m.current is not None)
    running = rig.m.current
    out = rig.feed(sm.EarlyStop('half', 4.03, 2.0))           # a measured mean U
    skipped = [e.spec for e in out if isinstance(e, sm.TrialSkipped)]
    # wings-on angles after the running one, and the body-only angles never measured with wings
    assert [t.pitch_deg for t in skipped] == pytest.approx([2.0, 4.0, 2.0, 4.0])
    assert [t.wings_attached for t in skipped] == [True, True, False, False]
    rig.run_to_end()
    measured = [e.spec for e in rig.of(sm.TrialCompleted)]
    assert running in measured and len(measured) == 6
    assert rig.m.counts.early_stopped == 4 and rig.m.n_done == 10


def test_early_stop_ignored_unless_the_plan_asks_for_it():
    rig, trials = start(make_plan(angles_deg=[-2, 2]))
    assert rig.feed(sm.EarlyStop('half', 4.0, 2.0)) == []
    rig, trials = start(make_plan(angles_deg=[-2, 2], early_stop=True))
    assert rig.feed(sm.EarlyStop('half', 5.0, 2.0)) == [] and rig.feed(sm.EarlyStop('tail', 4.0, 2.0)) == []
    rig.run_to_end()
    assert rig.m.counts.completed == 2


def test_crash_resume_from_the_journal_completes_the_plan(tmp_path):
    plan = make_plan(frequencies_hz=[0.0, 2.0], angles_deg=[-2, 0, 2])
    trials = expand(plan)
    path = tmp_path / 'crash.journal.jsonl'
    with Journal(path) as j:
        j.sweep_started('crash', plan.name, plan.digest, len(trials), False, 0)
        rig = FakeRig(sm.SweepMachine(plan, trials), journal=j)
        rig.feed(sm.Start())
        rig.run_until(lambda: rig.m.counts.completed == 3 and rig.m.state == 'RECORD')
    # the process dies here: trial 4 started, never completed; a torn half line follows
    with open(path, 'a') as fh:
        fh.write('{"event": "trial_comp')
    records, warnings = read_journal(path)
    assert len(warnings) == 1
    done = completed_ids(records, trials)
    assert done == {t.trial_id for t in trials[:3]}
    with Journal(path) as j:
        j.sweep_started('crash', plan.name, plan.digest, len(trials), True, len(done))
        rig2 = FakeRig(sm.SweepMachine(plan, trials, done), journal=j)
        rig2.feed(sm.Start())
        assert rig2.of(sm.TrialStarted)[0].spec == trials[3]     # the interrupted trial is redone
        rig2.run_to_end()
    assert rig2.m.counts.skipped == 3 and rig2.m.counts.completed == 3
    records, _ = read_journal(path)
    assert completed_ids(records, trials) == {t.trial_id for t in trials}
    # a fresh (non-resume) run starts a new epoch: nothing counts as done any more
    with Journal(path) as j:
        j.sweep_started('crash', plan.name, plan.digest, len(trials), False, 0)
    assert completed_ids(read_journal(path)[0], trials) == set()


def test_eta_starts_at_the_estimate_and_falls_to_zero():
    plan = make_plan(frequencies_hz=[0.0, 2.0], angles_deg=[-2, 2])
    trials = expand(plan)
    m = sm.SweepMachine(plan, trials)
    assert m.eta_s() == pytest.approx(st.estimate_duration_s(plan, trials))
    rig = FakeRig(m)
    rig.feed(sm.Start())
    etas = []
    while not m.done:
        etas.append(m.eta_s())
        rig.complete()
    assert etas[0] == pytest.approx(st.estimate_duration_s(plan, trials))
    assert all(b <= a + 1e-9 for a, b in zip(etas, etas[1:]))
    assert m.eta_s() == 0.0


def test_wind_hold_only_while_a_trial_holds_the_wind():
    rig, _ = start(make_plan())
    holds = {}
    while not rig.m.done:
        holds.setdefault(rig.m.state, set()).add(rig.m.wind_hold_mps)
        rig.complete()
    assert holds['RECORD'] == {4.0}
    assert holds['SET_WIND'] == {None}
    assert holds['TARE'] == {0.0}


class IncompleteRig(FakeRig):
    """Answers Record with ``complete: False`` the first ``n_bad`` times (samples or bag missing)."""

    def __init__(self, machine, n_bad):
        super().__init__(machine)
        self.n_bad = n_bad

    def done_data(self, step):
        data = super().done_data(step)
        if isinstance(step, st.Record) and self.n_bad > 0:
            self.n_bad -= 1
            data = {**data, 'complete': False, 'incomplete': 'no F/T samples for 0.8 s of the window'}
        return data


def test_a_window_without_its_data_is_redone_never_completed():
    plan = make_plan(angles_deg=[0.0, 2.0])
    trials = expand(plan)
    rig = IncompleteRig(sm.SweepMachine(plan, trials), n_bad=2)
    rig.feed(sm.Start())
    rig.run_to_end()
    aborted = rig.of(sm.TrialAborted)
    assert [a.final for a in aborted] == [False, False]
    assert all('data incomplete: no F/T samples' in a.reason for a in aborted)
    assert [a.spec for a in rig.of(sm.AbortWindow)] == [trials[0], trials[0]]
    completed = rig.of(sm.TrialCompleted)
    assert [c.spec for c in completed] == trials              # each completed exactly once
    assert [s.attempt for s in rig.of(sm.TrialStarted)] == [1, 2, 3, 1]
    assert rig.states.count('RESUME_SETTLE') == 2          # a pause before each redo
    assert rig.m.result.success and rig.m.counts.completed == 2 and rig.m.counts.failed == 0


def test_a_window_that_never_gets_its_data_is_given_up_after_the_redos():
    plan = make_plan()
    trials = expand(plan)
    rig = IncompleteRig(sm.SweepMachine(plan, trials), n_bad=100)
    rig.feed(sm.Start())
    rig.run_to_end()
    aborted = rig.of(sm.TrialAborted)
    assert len(aborted) == sm.MAX_DATA_REDOS + 1 and aborted[-1].final
    assert 'given up' in aborted[-1].reason
    assert not rig.of(sm.TrialCompleted) and rig.m.counts.failed == 1 and not rig.m.result.success


def test_after_make_safe_the_pitch_and_wind_are_recommanded():
    # a suspend may be a restarted motor (pitch back at 0) or tunnel: the redo must command
    # both again even though the sweep had set them before
    rig, trials = start(make_plan(tare={'when': 'never', 'post_trial': False}, frequencies_hz=[1.0, 2.0]))
    rig.run_until(lambda: rig.m.state == 'RECORD' and rig.m.current == trials[1])
    rig.feed(sm.Suspend(('motor_node restarted: re-commanding the rig and re-taring',)))
    rig.complete()
    rig.feed(sm.Clear())
    rig.complete()
    redo = []
    while rig.m.state != 'RECORD':
        redo.append(rig.step)
        rig.complete()
    assert st.SetPitch(0.0) in redo and st.SetWind(4.0) in redo and st.SetWingbeat(2.0) in redo
