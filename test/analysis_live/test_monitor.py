"""flap-monitor: the pure view, the PNG, and the real CLI over DDS (--once)."""
import math
import subprocess
import time
from pathlib import Path

import pytest

from rosproc import Probe

from flap_analysis import qsbe
from flap_analysis.monitor_plot import a0_by_config, write_slope_plot
from flap_analysis.monitor_state import MonitorState
from flap_common import topics

ROOT = Path(__file__).resolve().parents[2]
MONITOR = ROOT / 'install' / 'flap_analysis' / 'bin' / 'flap-monitor'
DEG = math.pi / 180
A0 = -1.6


def slope(config='half', u=4.0, f=3.0, st=0.235, n=9, s=-2.0, se=0.01, sub=True):
    full = A0 * qsbe.slope_factor_full(st)
    return dict(body_config=config, wind_speed_mps=u, frequency_hz=f, strouhal=st, n_angles=n,
                slope_per_rad=s, slope_se_per_rad=se, intercept=-0.01, qsbe_full_per_rad=full,
                qsbe_reduced_per_rad=A0 * qsbe.slope_factor_reduced(st), x_ac_chord=0.27,
                deviation_se=(s - full) / se, body_subtracted=sub, se_target_met=se < 0.02)


def test_view_shows_progress_daq_trial_and_slopes_per_degree():
    m = MonitorState()
    text = m.render(now=0.0)
    assert 'no /sweep/status yet' in text and 'no /analysis/stability yet' in text
    m.on_sweep_status(dict(sweep_id='night-1', state='RECORD', trial_index=4, n_trials=20, n_completed=4,
                           eta_s=3725.0, paused=False, suspend_reason='',
                           spec=dict(trial_id='t5', body_config='half', wind_speed_mps=4.0, frequency_hz=3.0,
                                     pitch_rad=8 * DEG, wings_attached=True)), now=10.0)
    m.on_daq_status(dict(backend='sim', sensor_serial='FT1', sample_rate_hz=9000.0, effective_rate_hz=8990.0,
                         samples_total=123456, samples_dropped=7, saturated=False,
                         load_fraction=[0.1, 0.2, 0.35, 0, 0, 0], ok=True, message=''), now=10.0)
    m.on_trial_result(dict(spec=dict(trial_id='t4'), strouhal=0.235, cl=0.5, cd=0.1, cm_le=-0.12345,
                           cl_std=0.01, cd_std=0.002, cm_le_std=0.003, n_wingbeats_used=180, valid=True,
                           body_subtracted=False, message=''), now=10.0)
    m.on_stability(slope(), now=10.0)
    m.on_stability(slope(s=-2.2), now=11.0)            # same set: replaces
    m.on_stability(slope(f=0.0, st=0.0, s=A0), now=11.0)
    text = m.render(now=12.0)
    assert 'trial 5/20' in text and 'done 4 (20%)' in text and 'ETA 1h02m' in text
    assert 'alpha +8.0 deg' in text
    assert 'rate 8990/9000 Hz' in text and 'dropped 7' in text and 'load max 35%' in text
    assert 'CM_LE -0.12345' in text and '180 wingbeats' in text
    rows = [line for line in text.splitlines() if line.startswith('  half')]
    assert len(rows) == 2
    assert f'{-2.2 * DEG:.5f}' in rows[1] and f'{A0 * qsbe.slope_factor_full(0.235) * DEG:.5f}' in rows[1]
    m.on_trial_result(dict(spec=dict(trial_id='t6'), valid=False, message='only 3 complete wingbeats'), now=13.0)
    text = m.render(now=14.0)
    assert 'INVALID: only 3 complete wingbeats' in text and '(2 seen, 1 invalid)' in text


def test_plot_recovers_a0_and_writes_a_png(tmp_path):
    rows = [slope(st=s, f=s * 4 / 0.313, s=A0 * qsbe.slope_factor_full(s)) for s in (0.1, 0.2, 0.4)]
    rows.append(slope(st=0.0, f=0.0, s=A0))
    assert a0_by_config(rows, math.pi / 6, 0.25 / 0.313) == {'half': pytest.approx(A0)}
    out = write_slope_plot(rows, tmp_path / 'res' / 'slope_vs_st.png')
    data = out.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000
    assert not list((tmp_path / 'res').glob('.*tmp*'))


def test_flap_monitor_once_over_dds(tmp_path):
    from flap_msgs.msg import DaqStatus, StabilitySlope, SweepStatus, TrialResult
    from flap_common.ros import qos
    with Probe('monitor_feed') as probe:
        node = probe.node
        pub_status = node.create_publisher(SweepStatus, topics.SWEEP_STATUS, qos.LATCHED)
        pub_daq = node.create_publisher(DaqStatus, topics.FT_STATUS, qos.STATE)
        pub_trial = node.create_publisher(TrialResult, topics.ANALYSIS_TRIAL_RESULT, qos.EVENTS)
        pub_slope = node.create_publisher(StabilitySlope, topics.ANALYSIS_STABILITY, qos.EVENTS)
        status = SweepStatus(sweep_id='dds-sweep', state='RECORD', trial_index=2, n_trials=10, n_completed=2)
        pub_status.publish(status)
        daq = DaqStatus(backend='sim', sample_rate_hz=9000.0, effective_rate_hz=9001.0, samples_total=42,
                        samples_dropped=3, ok=True)
        trial = TrialResult(strouhal=0.2, cl=0.4, cm_le=-0.0777, n_wingbeats_used=180, valid=True)
        trial.spec.trial_id = 'dds-trial'
        fields = slope(config='tail')
        msg = StabilitySlope(**{k: v for k, v in fields.items()})

        def feed():
            pub_daq.publish(daq)
            pub_trial.publish(trial)
            pub_slope.publish(msg)
        timer = node.create_timer(0.2, feed)
        try:
            out = subprocess.run([str(MONITOR), '--once', '--wait', '5', '--results', str(tmp_path)],
                                 capture_output=True, text=True, timeout=60)
        finally:
            node.destroy_timer(timer)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert 'dds-sweep' in text and 'trial 3/10' in text
    assert 'dropped 3' in text and 'dds-trial' in text and 'CM_LE -0.07770' in text
    assert any(line.startswith('  tail') and f'{-2.0 * DEG:.5f}' in line for line in text.splitlines())
    assert (tmp_path / 'slope_vs_st.png').read_bytes()[:4] == b'\x89PNG'


def test_flap_monitor_refreshes_screen_and_png_until_sigint(tmp_path):
    import signal
    from flap_msgs.msg import StabilitySlope
    from flap_common.ros import qos
    with Probe('monitor_feed2') as probe:
        pub = probe.node.create_publisher(StabilitySlope, topics.ANALYSIS_STABILITY, qos.EVENTS)
        msg = StabilitySlope(**slope(config='full'))
        timer = probe.node.create_timer(0.2, lambda: pub.publish(msg))
        proc = subprocess.Popen([str(MONITOR), '--period', '0.5', '--plot-period', '0.5', '--results',
                                 str(tmp_path), '--no-clear'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, start_new_session=True)
        try:
            png = tmp_path / 'slope_vs_st.png'
            deadline = time.monotonic() + 30
            while not png.exists() and time.monotonic() < deadline:
                time.sleep(0.2)
            first = png.stat().st_mtime_ns
            deadline = time.monotonic() + 60               # a loaded machine renders slowly: wait, don't time
            while png.stat().st_mtime_ns == first and time.monotonic() < deadline:
                time.sleep(0.2)
            assert png.stat().st_mtime_ns > first          # rewritten periodically
        finally:
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=20)
            probe.node.destroy_timer(timer)
    assert proc.returncode == 0, err
    assert out.count('flap-monitor ') >= 2 and '  full' in out


def test_flap_monitor_bad_arguments():
    out = subprocess.run([str(MONITOR), '--once', '--wait', '-1'], capture_output=True, text=True, timeout=30)
    assert out.returncode == 2 and '--wait' in out.stderr


def _stamped(fields, sec):
    return {**fields, 'header': {'stamp': {'sec': sec, 'nanosec': 0}, 'frame_id': ''}}


def test_a_late_monitor_takes_the_latched_table_and_keeps_newer_updates():
    m = MonitorState()
    m.on_stability(_stamped(slope(f=3.0, s=-2.5), 20), now=1.0)         # an update newer than the table
    m.on_stability(_stamped(slope(f=9.0), 5), now=1.0)                  # a set the table no longer has
    table = {'header': {'stamp': {'sec': 10, 'nanosec': 0}},
             'slopes': [_stamped(slope(f=3.0, s=-2.0), 8), _stamped(slope(f=4.0, s=-3.0), 9),
                        _stamped(slope(f=0.0, st=0.0, s=A0), 7)]}
    m.on_stability_table(table, now=2.0)
    got = {k[2]: r['slope_per_rad'] for k, r in m.slopes.items()}
    assert got == {3.0: -2.5, 4.0: -3.0, 0.0: A0}
    text = m.render(now=3.0)
    assert len([line for line in text.splitlines() if line.startswith('  half')]) == 3
