"""sweep_node with the lab's drift protocol over DDS (sim rig): wind-on offsets before and after
each trial from /ft/wrench_block, one /sweep/drift_offsets record per completed trial whose
offsets bracket the trial's window, a wind-off (U = 0) trial that never turns the fan on, and
the recorder's bag through flap-analyze: the wind-on trials come out drift-corrected."""
import textwrap
import time

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('rclpy')

from flap_msgs.msg import DriftOffsets, TrialEvent, TunnelState, WingState  # noqa: E402

from flap_common.ros import qos  # noqa: E402
from flap_common.timeutil import stamp_to_ns  # noqa: E402
from flap_sweep.journal import read_journal  # noqa: E402
from flap_sweep.ros.sweep_client import run_sweep  # noqa: E402

PLAN = textwrap.dedent("""
    name: windon
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [0, 4.0]
    frequencies_hz: [0, 4.0]
    angles_deg: [2]
    n_wingbeats: 4
    gliding_window_s: 0.5
    settle: {wind_s: 0.1, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.3, resume_s: 0.5, rig_change_s: 0.1}
    tare: {when: new_angle, drift_offsets: wind_on}
    drift: {max_force_n: 100.0, max_torque_nm: 10.0, max_dcm: 100.0, policy: mark, correct: linear}
    estimate: {wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
               tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}
    """)


@pytest.fixture(scope='module')
def rig():
    procs = [
        NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}),
        NodeProcess('flap_motor', 'motor_node', {'acceleration_hzps': 10.0, 'pitch_rate_degps': 30.0,
                                                 'pitch_settle_s': 0.1}),
        NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                             'tare_samples': 200}),
    ]
    for p in procs:
        p.start()
    probe = Probe('sweep_drift_probe', events_executor=False)
    got = {'events': probe.collect(TrialEvent, '/sweep/events', qos.EVENTS),
           'drift': probe.collect(DriftOffsets, '/sweep/drift_offsets', qos.EVENTS),
           'tunnel': probe.collect(TunnelState, '/tunnel/state', qos.STATE),
           'motor': probe.collect(WingState, '/motor/state', qos.STATE)}
    try:
        wait_for(lambda: len(got['motor']) > 5, 30, '/motor/state from motor_node')
        yield probe, got
    finally:
        probe.close()
        for p in reversed(procs):
            p.stop(timeout=20)


def completed_windows(events):
    """{trial_id: (START, END) stamps} of each trial's last window that was not ABORTed.

    Paired by event, not by position: under load the recorder may find a window incomplete and
    the sweep redoes it (START, END, ABORT, START, END), with new before-offsets for the redo.
    """
    open_at, out = {}, {}
    for e in events:
        tid, t = e.spec.trial_id, stamp_to_ns(e.header.stamp)
        if e.event == TrialEvent.START:
            open_at[tid] = t
        elif e.event == TrialEvent.END and tid in open_at:
            out[tid] = (open_at.pop(tid), t)
        elif e.event == TrialEvent.ABORT:
            open_at.pop(tid, None)
            out.pop(tid, None)
    return out


def test_wind_on_offsets_bracket_every_window_and_reach_the_bag_topic(rig, tmp_path):
    probe, got = rig
    t0 = probe.node.get_clock().now().nanoseconds
    plan_file = tmp_path / 'windon.yaml'
    plan_file.write_text(PLAN)
    feedback = []
    recorder = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(tmp_path / 'bag')},
                           log_dir=tmp_path)
    try:
        recorder.start()
        wait_for(lambda: 'recording ' in recorder.log() or not recorder.alive(), 60, 'the recorder ready line')
        assert recorder.alive(), recorder.log()
        with NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path),
                                                      'startup_timeout_s': 30.0}) as sweep:
            wait_for(lambda: probe.node.count_publishers('/sweep/drift_offsets') >= 1, 30,
                     'the /sweep/drift_offsets publisher')
            time.sleep(0.5)
            result = run_sweep(plan_path=str(plan_file), on_feedback=feedback.append, timeout_s=150)
            assert result.success, result.message + '\n' + sweep.log()[-3000:]
            wait_for(lambda: len([d for d in got['drift'] if d.sweep_id == 'windon']) >= 4, 10,
                     'four drift records')
    finally:
        recorder.stop(timeout=30)
    assert result.n_completed == 4
    assert {'OFFSETS_BEFORE', 'OFFSETS_AFTER'} <= {f.state for f in feedback}
    events = [e for e in got['events'] if e.sweep_id == 'windon' and stamp_to_ns(e.header.stamp) >= t0]
    windows = completed_windows(events)
    drift = {d.trial_id: d for d in got['drift'] if d.sweep_id == 'windon'}
    assert drift.keys() == windows.keys()
    for tid, (start, end) in windows.items():
        d = drift[tid]
        assert d.method == 'wind_on' and d.correct == 'linear' and d.accepted
        assert 0 < d.before_ns <= start and end <= d.after_ns, tid
        assert all(abs(x) < 50 for x in list(d.before) + list(d.after))
    # the U = 0 trials run first: the fan stays off until their last after-offsets are taken
    off_done = max(drift[tid].after_ns for tid in windows if '-U0.00-' in tid)
    early = [m for m in got['tunnel'] if t0 <= stamp_to_ns(m.header.stamp) <= off_done]
    assert early and max(m.wind_speed_setpoint_mps for m in early) == 0.0
    assert max(m.wind_speed_setpoint_mps for m in got['tunnel'] if stamp_to_ns(m.header.stamp) > off_done) == 4.0
    records, _ = read_journal(result.journal_path)
    outcomes = [r['outcome'] for r in records if r['event'] == 'trial_completed']
    assert len(outcomes) == 4 and all(o['offsets']['method'] == 'wind_on' for o in outcomes)
    assert all('drift_dcm' in o for o in outcomes if o.get('drift_q_pa')) and \
        sum('drift_dcm' in o for o in outcomes) == 2          # coefficient check only with wind

    from flap_analysis.cli.analyze import run
    out = run([str(tmp_path / 'bag')], tmp_path / 'out', figures=False)
    rows = {r.trial_id: r for r in out['rows']}
    wind_on = [tid for tid in windows if '-U4.00-' in tid]
    assert all(rows[tid].valid and rows[tid].drift_corrected for tid in wind_on), \
        [(tid, rows.get(tid)) for tid in wind_on]
