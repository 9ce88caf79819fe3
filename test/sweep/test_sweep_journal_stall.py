"""A journal fsync stalled 3 s (a disk busy with a 4 GB/h bag) costs no motor lease: the sweep
node's journal writes run off the thread that sends /motor/heartbeat. Real motor_node (watchdog
1 s), tunnel_node and daq_node (sim); sweep_node with an os.fsync spy that stalls 3 s on its
journal's trial_completed records of the first two trials (the wings keep flapping into the
next trial), injected through sitecustomize."""
import os
import textwrap

import pytest

from rosproc import NodeProcess, Probe

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from flap_common.ros import qos  # noqa: E402
from flap_sweep.journal import read_journal  # noqa: E402

from test_sweep_node import Goal, WATCHDOG_S  # noqa: E402

STALL = textwrap.dedent(r'''
    import os, time
    _real = os.fsync
    _left = [2]

    def _last_event(path):
        with open(path, 'rb') as fh:
            fh.seek(max(0, os.path.getsize(path) - 4096))
            line = fh.read().rstrip(b'\n').rsplit(b'\n', 1)[-1]
        return line[:40]

    def _stalled_fsync(fd):
        try:
            path = os.readlink(f'/proc/self/fd/{fd}')
        except OSError:
            path = ''
        # a trial completed with more to come: the wings are flapping, the lease is armed
        if (path.endswith('.journal.jsonl') and _left[0] > 0
                and b'"trial_completed"' in _last_event(path)):
            _left[0] -= 1
            with open(path + '.stalls', 'a') as fh:
                fh.write('stall\n')
            time.sleep(3.0)
        return _real(fd)
    os.fsync = _stalled_fsync
    ''')

PLAN = textwrap.dedent("""
    name: stall
    body_configs: [half]
    wings: [true]
    wind_speeds_mps: [4.0]
    frequencies_hz: [4.0]
    angles_deg: [2, 4, 6]
    n_wingbeats: 6
    gliding_window_s: 0.5
    settle: {wind_s: 0.1, pitch_s: 0.1, wingbeat_s: 0.2, tare_s: 0.1, resume_s: 0.5, rig_change_s: 0.1}
    tare: {when: once, post_trial: false}
    estimate: {wind_ramp_mps_per_s: 4.0, pitch_rate_deg_per_s: 30, wingbeat_ramp_hz_per_s: 10,
               tare_s: 0.3, rig_change_s: 0.1, overhead_s: 0.1}
    """)


def test_a_journal_fsync_stalled_3_s_keeps_the_motor_lease(tmp_path):
    site = tmp_path / 'site'
    site.mkdir()
    (site / 'sitecustomize.py').write_text(STALL)
    env = {'PYTHONPATH': os.pathsep.join([str(site), os.environ.get('PYTHONPATH', '')])}
    procs = [
        NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.2}),
        NodeProcess('flap_motor', 'motor_node', {'acceleration_hzps': 10.0, 'pitch_rate_degps': 30.0,
                                                 'pitch_settle_s': 0.1, 'watchdog_timeout_s': WATCHDOG_S}),
        NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 1000.0, 'block_rate_hz': 20.0,
                                             'tare_samples': 200}),
        NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path), 'startup_timeout_s': 30.0},
                    env=env),
    ]
    probe = Probe('stall_probe', events_executor=False)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
    beats = probe.collect(Header, '/motor/heartbeat', qos.STATE)
    try:
        for p in procs:
            p.start()
        goal = Goal(probe, PLAN, sweep_id='stall')
        result = goal.result(180)
        goal.close()
        stalls = (tmp_path / 'stall.journal.jsonl.stalls')
        assert stalls.exists() and len(stalls.read_text().split()) == 2, 'the fsync spy never stalled'
        motor = [st for d in list(diags) for st in d.status if st.name.startswith('motor_node')]
        stopped = [st.message for st in motor if 'watchdog stopped' in st.message]
        stamps = [b.stamp.sec + b.stamp.nanosec * 1e-9 for b in list(beats)]
        gap = max(b - a for a, b in zip(stamps, stamps[1:]))
        assert gap < WATCHDOG_S, f'the heartbeat paused {gap:.2f} s: the lease lapsed'
        assert not stopped, f'the lease lapsed: {stopped[0]}'
        assert result.success, result.message
        assert result.n_completed == 3
        records, warnings = read_journal(tmp_path / 'stall.journal.jsonl')
        assert not warnings
        assert [r['event'] for r in records].count('trial_completed') == 3
        assert records[-1]['event'] == 'sweep_finished'
    finally:
        probe.close()
        for p in reversed(procs):
            p.stop(timeout=30)
