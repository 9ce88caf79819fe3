"""motor_node (sim backend) as a real process over DDS."""
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_common.timeutil import stamp_to_ns
from flap_common.kinematics import TWO_PI, extrapolate_phase
from diagnostic_msgs.msg import DiagnosticArray
from flap_msgs.msg import WingState, Wingbeat
from flap_msgs.srv import SetPitch, SetWingbeat
from std_msgs.msg import Header
from std_srvs.srv import Trigger

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope='module')
def probe():
    with Probe('motor_test_probe') as p:
        yield p


def collect(probe):
    return (probe.collect(WingState, '/motor/state', qos.STATE),
            probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS))


def latest(states):
    wait_for(lambda: states, 30, '/motor/state')
    return states[-1]


def test_wingbeat_rate_matches_setpoint_and_phase_agrees(probe):
    params = {'watchdog_timeout_s': 0.0, 'acceleration_hzps': 6.0, 'kinematics': 'fourbar'}
    with NodeProcess('flap_motor', 'motor_node', params):
        states, beats = collect(probe)
        latest(states)
        resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=3.0))
        assert resp.success, resp.message
        wait_for(lambda: states[-1].mode == WingState.RUNNING and states[-1].at_setpoint, 30,
                 'RUNNING at the setpoint')
        n0 = len(beats)
        wait_for(lambda: len(beats) >= n0 + 8, 30, '8 wingbeats at 3 Hz')
        steady = beats[n0:]
        stamps = [stamp_to_ns(b.header.stamp) for b in steady]
        mean_period = (stamps[-1] - stamps[0]) / (len(stamps) - 1) / 1e9
        assert mean_period == pytest.approx(1 / 3.0, rel=0.005)
        assert [b.index for b in steady] == list(range(steady[0].index, steady[0].index + len(steady)))
        # phase agreement (what the DAQ sim relies on): extrapolating any state to the next
        # wingbeat stamp gives phase 0 (mod 2 pi)
        s = next(s for s in reversed(states) if stamp_to_ns(s.header.stamp) < stamps[-1])
        dt = (stamps[-1] - stamp_to_ns(s.header.stamp)) / 1e9
        ph = extrapolate_phase(s.phase_rad, s.frequency_hz, s.frequency_rate_hzps, dt)
        assert math.remainder(ph, TWO_PI) == pytest.approx(0.0, abs=1e-6)
        assert s.kinematics == 'fourbar' and s.amplitude_rad == pytest.approx(math.pi / 6)
        # state rate >= 100 Hz (loosely: the machine is shared)
        t_a = stamp_to_ns(states[-200].header.stamp)
        t_b = stamp_to_ns(states[-1].header.stamp)
        assert 199 / ((t_b - t_a) / 1e9) > 80
        resp = probe.call(Trigger, '/motor/stop', Trigger.Request())
        assert resp.success
        wait_for(lambda: states[-1].mode == WingState.IDLE, 30, 'IDLE after /motor/stop')
        assert states[-1].frequency_hz == 0 and abs(states[-1].theta_rad) < 1e-6, 'parked at midstroke'


def test_refused_requests_move_nothing_and_estop_latches(probe):
    with NodeProcess('flap_motor', 'motor_node', {'watchdog_timeout_s': 0.0}) as node:
        states, beats = collect(probe)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        latest(states)
        for f, words in ((math.nan, 'finite'), (5.5, 'max_frequency_hz'), (-0.5, 'below 0')):
            resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=f))
            assert not resp.success and words in resp.message, resp.message
        for p in (math.radians(20), math.nan):
            resp = probe.call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=p))
            assert not resp.success and ('pitch range' in resp.message or 'finite' in resp.message)
        n = len(states)
        wait_for(lambda: len(states) > n + 50, 30, 'more states')
        assert all(s.frequency_hz == 0 and s.frequency_setpoint_hz == 0 and s.pitch_setpoint_rad == 0
                   and s.mode == WingState.IDLE for s in states)
        assert not beats
        assert 'max_frequency_hz' in node.log(), 'refusals are logged'
        wait_for(lambda: any(st.level == b'\x01' and 'watchdog disabled' in st.message
                             for d in diags for st in d.status), 30, 'disabled watchdog is a WARN')
        # e-stop while flapping: latched, commands refused, reset once stopped
        assert probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=2.0)).success
        wait_for(lambda: states[-1].frequency_hz > 1.0, 30, 'flapping')
        assert probe.call(Trigger, '/motor/estop', Trigger.Request()).success
        wait_for(lambda: states[-1].mode == WingState.ESTOP, 30, 'ESTOP')
        resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=1.0))
        assert not resp.success and '/motor/reset' in resp.message
        wait_for(lambda: states[-1].frequency_hz == 0, 30, 'stopped by the e-stop')
        assert states[-1].mode == WingState.ESTOP and 'e-stop' in states[-1].fault
        wait_for(lambda: any(st.name == 'motor_node: wingbeat motor' and st.level == b'\x02'
                             and 'ESTOP' in st.message for d in diags for st in d.status),
                 30, '/diagnostics ERROR while in ESTOP')
        assert probe.call(Trigger, '/motor/reset', Trigger.Request()).success
        wait_for(lambda: states[-1].mode == WingState.IDLE, 30, 'IDLE after reset')


def test_killed_client_stops_the_wings_by_the_watchdog(probe):
    """The lease holds the wings while the client lives; once it is killed the watchdog (and
    nothing else) stops them and says so. Checked on the stamps the nodes produce (states and
    heartbeats), never on the test's clock: a loaded machine only delays the events."""
    timeout = 2.0
    with NodeProcess('flap_motor', 'motor_node',
                     {'watchdog_timeout_s': timeout, 'acceleration_hzps': 8.0}) as node:
        states, _ = collect(probe)
        heartbeats = probe.collect(Header, '/motor/heartbeat', qos.STATE)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        latest(states)
        client = subprocess.Popen([sys.executable, str(HERE / 'motor_heartbeat_client.py'), '2.0'],
                                  stdout=subprocess.PIPE, text=True)
        try:
            assert client.stdout.readline().strip() == 'READY'
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING')
            # held: every state over two lease timeouts of motor stamps is RUNNING at 2 Hz
            i0 = len(states) - 1
            t_run = stamp_to_ns(states[i0].header.stamp)
            wait_for(lambda: stamp_to_ns(states[-1].header.stamp) >= t_run + int(2 * timeout * 1e9), 60,
                     'states over two lease timeouts')
            held = states[i0:]
            assert all(s.mode == WingState.RUNNING and s.frequency_setpoint_hz == 2.0 for s in held)
            assert 'watchdog: no heartbeat' not in node.log()
            client.send_signal(signal.SIGKILL)
            client.wait(10)
            wait_for(lambda: states[-1].frequency_setpoint_hz == 0.0, 60, 'watchdog stop')
            wait_for(lambda: states[-1].frequency_hz == 0.0, 60, 'wings stopped')
        finally:
            if client.poll() is None:
                client.kill()
        # the stop came from the lease lapsing: its first state is stamped after the last
        # heartbeat by at least (about) the timeout (a lost heartbeat or two aside), not earlier
        last_hb = max(stamp_to_ns(h.stamp) for h in heartbeats)
        first_stop = next(s for s in states if s.frequency_setpoint_hz == 0.0
                          and stamp_to_ns(s.header.stamp) > t_run)
        assert stamp_to_ns(first_stop.header.stamp) - last_hb >= 0.5 * timeout * 1e9
        assert 'watchdog: no heartbeat' in node.log()
        wait_for(lambda: any(st.name == 'motor_node: wingbeat motor' and st.level == b'\x01'
                             and 'watchdog stopped the wings 1 time(s)' in st.message
                             for d in list(diags) for st in d.status), 30, '/diagnostics names the watchdog stop')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_wings_before_exit(probe, sig):
    node = NodeProcess('flap_motor', 'motor_node', {'watchdog_timeout_s': 0.0, 'acceleration_hzps': 4.0})
    node.start()
    try:
        states, _ = collect(probe)
        latest(states)
        assert probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=4.0)).success
        wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING')
        n = len(states)
        node.proc.send_signal(sig)
        assert node.wait(20) == 0
        after = states[n:]
        assert after and after[-1].frequency_hz == 0.0, 'last state: wings at rest'
        freqs = [s.frequency_hz for s in after]
        assert max(freqs) <= 4.0 + 1e-9 and any(0 < f < 4.0 for f in freqs), 'ramped, not cut'
        log = node.log()
        assert 'shutdown: stopping' in log and 'shutdown: wings stopped' in log
    finally:
        node.stop()


def test_inconsistent_parameters_refused_at_start():
    node = NodeProcess('flap_motor', 'motor_node', {'pitch_min_deg': 10.0, 'pitch_max_deg': -10.0})
    node.start()
    try:
        assert node.wait(30) == 2
        assert 'pitch_min_rad < pitch_max_rad' in node.log()
    finally:
        node.stop()
