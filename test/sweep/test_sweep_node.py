"""sweep_node driving the real motor_node, tunnel_node and daq_node (sim backends) over DDS.

Tiny plans, fast sim ramps. Checked: the events bracket each window with >= n wingbeats inside,
status and feedback progress, the rig description; cancel stops the wings; kill -9 of the sweep
node mid-trial: the motor watchdog stops the wings, the journal keeps the completed trials and a
rerun with resume completes the plan.
"""
import signal
import textwrap
import time

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from flap_msgs.action import RunSweep  # noqa: E402
from flap_msgs.msg import RigDescription, SweepStatus, TrialEvent, WingState, Wingbeat  # noqa: E402

from flap_common.ros import qos  # noqa: E402
from flap_common.timeutil import stamp_to_ns  # noqa: E402
from flap_sweep.journal import completed_ids, read_journal  # noqa: E402
from flap_sweep.ros.sweep_client import run_sweep  # noqa: E402

WATCHDOG_S = 1.0


def plan_yaml(name, wings='[true, false]', freqs='[0, 4.0]', angles='[2]', n=4, post_trial='true'):
    return textwrap.dedent(f"""
        name: {name}
        body_configs: [half]
        wings: {wings}
        wind_speeds_mps: [4.0]
        frequencies_hz: {freqs}
        angles_deg: {angles}
        n_wingbeats: {n}
        gliding_window_s: 0.5
        settle: {{wind_s: 0.1, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.1}}
        tare: {{when: new_angle, post_trial: {post_trial}}}
        estimate: {{wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
                    tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}}
        """)


@pytest.fixture(scope='module')
def rig():
    procs = [
        NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}),
        NodeProcess('flap_motor', 'motor_node', {'acceleration_hzps': 10.0, 'pitch_rate_degps': 30.0,
                                                 'pitch_settle_s': 0.1, 'watchdog_timeout_s': WATCHDOG_S}),
        NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                             'tare_samples': 200}),
    ]
    for p in procs:
        p.start()
    probe = Probe('sweep_test_probe', events_executor=False)
    got = {
        'events': probe.collect(TrialEvent, '/sweep/events', qos.EVENTS),
        'beats': probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS),
        'motor': probe.collect(WingState, '/motor/state', qos.STATE),
    }
    try:
        wait_for(lambda: len(got['motor']) > 5, 30, '/motor/state from motor_node')
        yield probe, got, procs
    finally:
        probe.close()
        for p in reversed(procs):
            p.stop(timeout=20)


def sweep_node(journal_dir):
    """An (unstarted) sweep_node process: use as a context manager, or .start() it."""
    return NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(journal_dir), 'startup_timeout_s': 30.0})


class Goal:
    """A RunSweep goal sent from the probe, with its feedback."""

    def __init__(self, probe, text, sweep_id='', resume=False):
        from rclpy.action import ActionClient
        self.client = ActionClient(probe.node, RunSweep, '/sweep/run')
        # A long-lived probe may still list a stopped sweep node's endpoints (its goodbye is a UDP
        # datagram a loaded machine can drop): then server_is_ready() is true at once and a goal
        # sent to the dead server's reader is lost. A latched status reaching a fresh subscription
        # can only come from a live node, so wait for that first.
        live = probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
        wait_for(lambda: live, 30, 'latched /sweep/status from a live sweep node')
        wait_for(self.client.server_is_ready, 30, 'the /sweep/run action server')
        # /sweep/events is volatile: see the new sweep node's publisher before anything happens
        wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 30, 'the /sweep/events publisher')
        time.sleep(0.5)
        self.feedback = []
        goal = RunSweep.Goal(plan_yaml=text, sweep_id=sweep_id, resume=resume)
        sent = []
        # one resend if the first goal is not answered: the sweep node refuses a second goal while
        # it runs one, so whichever is accepted is the one followed
        for attempt in (1, 2):
            sent.append(self.client.send_goal_async(goal, feedback_callback=lambda m: self.feedback.append(m.feedback)))
            try:
                wait_for(lambda: any(f.done() for f in sent), 15, f'the goal to be answered (attempt {attempt})')
                break
            except AssertionError:
                if attempt == 2:
                    raise
        if not any(f.done() and f.result().accepted for f in sent):
            # a refused resend may mean the first goal arrived late and runs: wait for its answer
            wait_for(lambda: all(f.done() for f in sent), 15, 'the first goal to be answered')
        accepted = [f.result() for f in sent if f.done() and f.result().accepted]
        assert accepted, 'the sweep node rejected the goal'
        self.handle = accepted[0]
        self.result_future = self.handle.get_result_async()

    def result(self, timeout):
        wait_for(self.result_future.done, timeout, 'the sweep result')
        return self.result_future.result().result

    def close(self):
        self.client.destroy()

    def cancel(self):
        fut = self.handle.cancel_goal_async()
        wait_for(fut.done, 20, 'the cancel answer')


def latest_status(probe):
    got = probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
    wait_for(lambda: got, 30, 'latched /sweep/status')
    return got


def sweep_diags(diags, sweep_id=None):
    """The sweep_node 'sweep' statuses received: (level, message, {key: value})."""
    out = [(st.level, st.message, {kv.key: kv.value for kv in st.values})
           for d in list(diags) for st in d.status if st.name == 'sweep_node: sweep']
    return [x for x in out if sweep_id is None or x[2]['sweep_id'] == sweep_id]


def wait_diag(diags, what, predicate, timeout=30):
    """Wait for the newest sweep status to satisfy ``predicate(level, message, values)``."""
    wait_for(lambda: sweep_diags(diags) and predicate(*sweep_diags(diags)[-1]), timeout,
             f'/diagnostics: {what} (last: {sweep_diags(diags)[-1:]})')
    return sweep_diags(diags)[-1]


def events_of(events, since_ns):
    return [e for e in events if stamp_to_ns(e.header.stamp) >= since_ns]


def test_sweep_runs_a_tiny_plan_with_windows_bracketing_the_wingbeats(rig, tmp_path):
    probe, got, _ = rig
    t0 = probe.node.get_clock().now().nanoseconds
    plan_file = tmp_path / 'tiny.yaml'
    plan_file.write_text(plan_yaml('tiny'))
    feedback = []
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.EVENTS)
    with sweep_node(tmp_path) as sweep:
        wait_for(lambda: probe.node.count_publishers('/sweep/events') >= 1, 30, 'the /sweep/events publisher')
        time.sleep(0.5)
        # the helper the demo uses; the node reads the plan file itself
        result = run_sweep(plan_path=str(plan_file), on_feedback=feedback.append, timeout_s=150)
        assert result.success, result.message + '\n' + sweep.log()[-3000:]
        assert (result.n_trials, result.n_completed, result.n_skipped, result.n_failed) == (4, 4, 0, 0)
        status = latest_status(probe)
        rigdesc = probe.collect(RigDescription, '/rig/description', qos.LATCHED)
        wait_for(lambda: rigdesc, 10, 'latched /rig/description')
        # after the sweep: idle, the lease released, the last sweep's result kept
        level, message, values = wait_diag(diags, 'idle after the sweep',
                                           lambda lv, m, v: v['state'] == 'idle' and v['sweep_id'] == 'tiny')
        assert level == DiagnosticStatus.OK and 'sweep done: 4 trials completed' in message, message
        assert (values['lease'], values['trials_done'], values['trials_failed']) == ('released', '4', '0')
    # while it ran (1 Hz; the sweep takes several seconds): OK, trial i/4, the lease held by
    # the sweep and listened to by motor_node and tunnel_node
    running = [x for x in sweep_diags(diags, 'tiny') if x[2]['state'] == 'running']
    assert running, sweep_diags(diags)
    assert all(lv == DiagnosticStatus.OK for lv, _, _ in running), running
    assert {v['trial'] for _, _, v in running} <= {'1/4', '2/4', '3/4', '4/4'}
    assert all(v['lease'] == 'held' and int(v['heartbeat_subscribers']) >= 2 and float(v['eta_s']) >= 0
               for _, _, v in running), running
    assert status[-1].state == 'DONE' and status[-1].n_completed == 4 and status[-1].sweep_id == 'tiny'
    assert rigdesc[-1].chord_m == pytest.approx(0.10) and rigdesc[-1].sensor_serial == 'SIM-GAMMA'
    assert list(rigdesc[-1].sensor_rpy_rad) == [0.0, 0.0, 0.0]        # the plan left the mounting aligned

    events = [e for e in events_of(got['events'], t0) if e.sweep_id == 'tiny']
    assert [e.event for e in events] == [TrialEvent.START, TrialEvent.END] * 4
    beats = sorted(stamp_to_ns(b.header.stamp) for b in got['beats'])
    for start, end in zip(events[::2], events[1::2]):
        assert start.spec.trial_id == end.spec.trial_id
        s, e = stamp_to_ns(start.header.stamp), stamp_to_ns(end.header.stamp)
        if start.spec.frequency_hz == 0.0:
            assert (e - s) / 1e9 == pytest.approx(0.5, abs=1e-6)
            assert start.spec.n_wingbeats == 0 and start.spec.duration_s == 0.5
        else:
            inside = [b for b in beats if s < b <= e]
            assert len(inside) >= start.spec.n_wingbeats + 1       # n complete wingbeats in [START, END]
            assert e > inside[start.spec.n_wingbeats]              # END after the (n+1)-th stamp
            periods = [(b - a) / 1e9 for a, b in zip(inside, inside[1:])]
            assert periods and all(p == pytest.approx(0.25, rel=0.02) for p in periods)
    assert {e.spec.wings_attached for e in events} == {True, False}

    states = {f.state for f in feedback}
    assert {'SET_WIND', 'TARE', 'SPIN_UP', 'RECORD', 'POST_TARE'} <= states
    assert sorted({f.trial_index for f in feedback}) == [0, 1, 2, 3]
    assert all(f.n_trials == 4 for f in feedback)
    etas = [f.eta_s for f in feedback]
    assert etas[0] > etas[-1] >= 0.0

    records, warnings = read_journal(result.journal_path)
    assert not warnings and len(completed_ids(records)) == 4
    outcomes = [r['outcome'] for r in records if r['event'] == 'trial_completed']
    assert all('drift_force_n' in o for o in outcomes)      # post-trial offsets came from the DAQ


def test_cancel_stops_the_wings(rig, tmp_path):
    probe, got, _ = rig
    t0 = probe.node.get_clock().now().nanoseconds
    with sweep_node(tmp_path) as sweep:
        goal = Goal(probe, plan_yaml('cancelme', wings='[true]', freqs='[4.0]', n=200, post_trial='false'))
        wait_for(lambda: any(f.state == 'RECORD' for f in goal.feedback), 60, 'the window to open')
        wait_for(lambda: got['motor'][-1].frequency_hz > 3.9, 10, 'the wings to flap')
        wait_for(lambda: any(e.sweep_id == 'cancelme' for e in got['events']), 10, 'the START event')
        goal.cancel()
        result = goal.result(60)
        goal.close()
        assert not result.success and 'cancel' in result.message, sweep.log()[-2000:]
        last = got['motor'][-1]
        assert last.frequency_hz == 0.0 and last.mode == WingState.IDLE
        status = latest_status(probe)
        wait_for(lambda: status[-1].state == 'CANCELLED', 30,
                 f'the latched CANCELLED status (got {[(m.sweep_id, m.state) for m in status]})')
    events = [e for e in events_of(got['events'], t0) if e.sweep_id == 'cancelme']
    assert [e.event for e in events] == [TrialEvent.START, TrialEvent.ABORT]


def test_a_stop_signal_mid_trial_stops_the_wings_and_leaves_a_final_status(rig, tmp_path):
    """SIGINT (Ctrl+C, ros2 launch) during a trial: the wings are stopped by the sweep itself, the
    open window is ABORTed, and the last status says the sweep no longer runs, with how far it got."""
    probe, got, procs = rig
    watchdog_stops = procs[1].log().count('watchdog: no heartbeat')
    t0 = probe.node.get_clock().now().nanoseconds
    sweep = sweep_node(tmp_path).start()
    try:
        goal = Goal(probe, plan_yaml('sigint', wings='[true]', freqs='[4.0]', n=200, post_trial='false'))
        status = probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
        wait_for(lambda: any(f.state == 'RECORD' for f in goal.feedback), 60, 'the window to open')
        wait_for(lambda: got['motor'][-1].frequency_hz > 3.9, 10, 'the wings to flap')
        wait_for(lambda: any(e.sweep_id == 'sigint' for e in got['events']), 10, 'the START event')
        sweep.send_signal(signal.SIGINT)
        assert sweep.wait(30) == 0, sweep.log()[-2000:]
        goal.close()
        wait_for(lambda: status and status[-1].state == 'CANCELLED', 10,
                 f'the final status (got {[(m.sweep_id, m.state) for m in status][-3:]})')
        final = status[-1]
        assert final.sweep_id == 'sigint' and (final.n_completed, final.n_trials) == (0, 1)
        assert 'shut down' in final.suspend_reason and 'the wings were stopped' in final.suspend_reason
        assert 'resume' in final.suspend_reason
        wait_for(lambda: got['motor'][-1].frequency_hz == 0.0, 30, 'the wings at rest')
        assert procs[1].log().count('watchdog: no heartbeat') == watchdog_stops, 'stopped by the lease'
    finally:
        sweep.stop()
    events = [e for e in events_of(got['events'], t0) if e.sweep_id == 'sigint']
    assert [e.event for e in events] == [TrialEvent.START, TrialEvent.ABORT]


def test_operator_rig_change_estop_suspends_and_redoes_then_pause_and_resume(rig, tmp_path):
    from std_srvs.srv import Trigger
    probe, got, _ = rig
    t0 = probe.node.get_clock().now().nanoseconds
    status = probe.collect(SweepStatus, '/sweep/status', qos.LATCHED)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.EVENTS)
    text = plan_yaml('ops', wings='[true, false]', freqs='[4.0]', n=8, post_trial='false')
    proc = NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path), 'rig_mode': 'operator',
                                                    'diag_period_s': 0.2})
    mine = lambda: [e for e in events_of(got['events'], t0) if e.sweep_id == 'ops']  # noqa: E731

    def call(name):
        return probe.call(Trigger, name, Trigger.Request(), timeout=20)

    with proc:
        goal = Goal(probe, text)
        # the operator is asked to fit the wings; nothing moves until they confirm
        wait_for(lambda: status and status[-1].state == 'RIG_CHANGE', 30, 'the rig change request')
        # the sweep waits for the operator as long as it takes: /diagnostics WARNs and says what;
        # three of those WARNs in a row = the node went on running while nothing moved
        waiting = lambda: [x for x in sweep_diags(diags, 'ops') if 'operator' in x[1]]  # noqa: E731
        wait_for(lambda: len(waiting()) >= 3, 30, f'3 WARNs waiting for the operator {sweep_diags(diags)[-1:]}')
        level, message, values = waiting()[-1]
        assert level == DiagnosticStatus.WARN and '/sweep/confirm_rig_change' in message, message
        assert 'wings ON' in values['rig_change_pending'], values
        assert status[-1].state == 'RIG_CHANGE' and not mine()
        assert call('/sweep/confirm_rig_change').success
        assert not call('/sweep/confirm_rig_change').success        # nothing pending any more

        # e-stop in the window: suspended, window aborted, wings still; reset clears it
        wait_for(lambda: [e.event for e in mine()] == [TrialEvent.START], 60, 'the first window')
        assert call('/motor/estop').success
        wait_for(lambda: status[-1].state == 'SUSPENDED', 20, 'the sweep to suspend')
        assert 'ESTOP' in status[-1].suspend_reason
        wait_for(lambda: [e.event for e in mine()] == [TrialEvent.START, TrialEvent.ABORT], 10, 'the ABORT')
        wait_for(lambda: got['motor'][-1].frequency_hz == 0.0, 20, 'the wings to stop')
        # held until the motor is reset: WARN suspended, with the reason
        wait_diag(diags, 'WARN suspended (ESTOP)',
                  lambda lv, m, v: lv == DiagnosticStatus.WARN and v['state'] == 'paused' and 'ESTOP' in m)
        wait_for(lambda: call('/motor/reset').success, 20, 'the motor reset')

        # the trial is redone; a pause during it takes effect after it
        wait_for(lambda: len(mine()) == 3, 60, 'the redone window to open')
        assert mine()[2].event == TrialEvent.START and mine()[2].spec.trial_id == mine()[0].spec.trial_id
        resp = call('/sweep/pause')
        assert resp.success and 'next safe point' in resp.message
        wait_for(lambda: status[-1].state == 'PAUSED', 60, 'the pause at the end of the trial')
        assert status[-1].paused
        wait_for(lambda: [e.event for e in mine()][-1] == TrialEvent.END, 10, 'the END of the redone trial')
        # paused until resumed: WARN (three in a row while nothing else starts); the trial redone
        # after the e-stop is counted
        paused = lambda: [x for x in sweep_diags(diags, 'ops') if '/sweep/resume' in x[1]]  # noqa: E731
        wait_for(lambda: len(paused()) >= 3, 30, f'3 WARNs while paused {sweep_diags(diags)[-1:]}')
        level, message, values = paused()[-1]
        assert level == DiagnosticStatus.WARN and values['state'] == 'paused', message
        assert (values['trials_redone'], values['trials_done'], values['trial']) == ('1', '1', '2/2'), values
        assert status[-1].state == 'PAUSED' and len(mine()) == 4
        assert call('/sweep/resume').success
        wait_for(lambda: status[-1].state == 'RIG_CHANGE', 30, 'the wings-off request')
        assert call('/sweep/confirm_rig_change').success
        result = goal.result(90)
        goal.close()
        assert result.success, result.message + proc.log()[-2000:]
    expected = [TrialEvent.START, TrialEvent.ABORT, TrialEvent.START, TrialEvent.END, TrialEvent.START,
                TrialEvent.END]
    wait_for(lambda: len(mine()) == len(expected), 10, 'the last END')
    assert [e.event for e in mine()] == expected
    assert [e.spec.wings_attached for e in mine()[-2:]] == [False, False]
    records, _ = read_journal(result.journal_path)
    aborted = [r for r in records if r['event'] == 'trial_aborted']
    assert len(aborted) == 1 and 'ESTOP' in aborted[0]['reason'] and not aborted[0]['final']


def test_a_bad_plan_is_refused_with_every_problem_and_nothing_moves(rig, tmp_path):
    probe, got, _ = rig
    n_events = len(got['events'])
    bad = 'name: bad\nwind_speeds_mps: [9]\nfrequencies_hz: [1, 1]\nangles_deg: [-30]\nsettle: {wind_s: -1}\n'
    with sweep_node(tmp_path):
        goal = Goal(probe, bad)
        result = goal.result(30)
        goal.close()
    assert not result.success and 'nothing was moved' in result.message
    for path in ('wind_speeds_mps[0]', 'frequencies_hz', 'angles_deg[0]', 'settle.wind_s'):
        assert path in result.message
    assert len(got['events']) == n_events and got['motor'][-1].frequency_hz == 0.0
    assert not list(tmp_path.glob('*.journal.jsonl'))


def test_kill_9_mid_trial_then_resume_completes_the_plan(rig, tmp_path):
    from std_msgs.msg import Header
    probe, got, procs = rig
    motor_log = procs[1].log
    stops_before = motor_log().count('watchdog: no heartbeat')
    heartbeats = probe.collect(Header, '/motor/heartbeat', qos.STATE)
    # 16 wingbeats (4 s) at 4 Hz: the kill lands inside the window even on a loaded machine
    text = plan_yaml('crash', wings='[true]', freqs='[0, 4.0]', angles='[-2, 2]', n=16, post_trial='false')
    sweep = sweep_node(tmp_path).start()
    try:
        goal = Goal(probe, text)
        wait_for(lambda: any(f.state == 'RECORD' and f.trial_index == 1 for f in goal.feedback), 90,
                 'the second trial to record')
        wait_for(lambda: got['motor'][-1].frequency_hz > 3.9, 10, 'the wings to flap')
        n_states = len(got['motor'])
        sweep.send_signal(signal.SIGKILL)
        sweep.wait(10)
        assert got['motor'][n_states - 1].frequency_setpoint_hz == 4.0, 'killed after the window ended'
        wait_for(lambda: got['motor'][-1].frequency_hz == 0.0, 60, 'the motor watchdog to stop the wings')
        # stopped by the lease, not by us: the motor says so, and its first stopped state is
        # stamped (by the motor) at least about the lease timeout after the last heartbeat
        wait_for(lambda: motor_log().count('watchdog: no heartbeat') == stops_before + 1, 30,
                 'the motor to log the watchdog stop')
        last_hb = max(stamp_to_ns(h.stamp) for h in heartbeats if h.frame_id.startswith('/sweep_node#'))
        first_stop = next(s for s in got['motor'][n_states:] if s.frequency_setpoint_hz == 0.0)
        assert stamp_to_ns(first_stop.header.stamp) - last_hb >= 0.5 * WATCHDOG_S * 1e9
    finally:
        sweep.stop()
    journal = tmp_path / 'crash.journal.jsonl'
    records, _ = read_journal(journal)
    done_before = completed_ids(records)
    assert len(done_before) == 1                               # trial 0 done, trial 1 interrupted
    assert [r['event'] for r in records][-1] == 'trial_started'

    # a fresh participant: the old one still lists the killed node's endpoints until their lease ends
    with sweep_node(tmp_path) as sweep2, Probe('sweep_test_probe2', events_executor=False) as probe2:
        goal = Goal(probe2, text, resume=True)
        result = goal.result(120)
        assert result.success, result.message + sweep2.log()[-2000:]
    assert (result.n_trials, result.n_skipped, result.n_completed) == (4, 1, 3)
    records, _ = read_journal(journal)
    assert len(completed_ids(records)) == 4
