"""The recorder outlives the rig when every node is signalled at once (as ``ros2 launch`` does):
the bag holds the wings' ramp-down to rest after the signal, and the recorder exits 0 once the
rig is at rest, within shutdown_drain_s. Before, it closed the bag within 3 s of the signal,
with the wings still flapping in its last /motor/state."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bagtools import read_bag
from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_common.timeutil import stamp_to_ns
from flap_msgs.msg import TunnelState, WingState
from flap_msgs.srv import SetWindSpeed

CLIENT = str(Path(__file__).resolve().parents[1] / 'motor' / 'motor_heartbeat_client.py')
F_HZ, ACCEL_HZPS = 4.0, 1.0      # a 4 s ramp-down: longer than the recorder's old 3 s drain
DRAIN_S = 30.0


@pytest.mark.parametrize('second_signal', [False, True], ids=['one-signal', 'second-signal'])
def test_sigint_to_every_node_at_once_keeps_the_ramp_down_in_the_bag(tmp_path, second_signal):
    """A second signal (here SIGTERM, as launch escalates) closes the bag at once, mid-ramp."""
    bag = tmp_path / 'bag'
    procs = []
    client = None
    try:
        rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(bag), 'shutdown_drain_s': DRAIN_S},
                          log_dir=tmp_path).start()
        procs.append(rec)
        motor = NodeProcess('flap_motor', 'motor_node', {'acceleration_hzps': ACCEL_HZPS},
                            log_dir=tmp_path).start()
        tunnel = NodeProcess('flap_motor', 'tunnel_node', {'sim.tau_s': 0.5}, log_dir=tmp_path).start()
        procs += [motor, tunnel]
        wait_for(lambda: 'recording ' in rec.log() or not rec.alive(), 60, 'the recorder ready line')
        with Probe('drain_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            winds = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
            # the sweep's part: a lease holder that commands the wingbeat (and feeds the fan's lease)
            client_log = open(tmp_path / 'client.log', 'w')
            client = subprocess.Popen([sys.executable, '-u', CLIENT, str(F_HZ)], stdout=client_log,
                                      stderr=subprocess.STDOUT, start_new_session=True)
            wait_for(lambda: 'READY' in (tmp_path / 'client.log').read_text() or client.poll() is not None,
                     60, 'the wingbeat accepted')
            assert client.poll() is None, (tmp_path / 'client.log').read_text()
            # the fan's lease too (it trips 2 s after a wind speed if no heartbeat reached it)
            wait_for(lambda: 'lease taken by /heartbeat_client' in tunnel.log(), 60, 'the fan lease held')
            assert probe.call(SetWindSpeed, '/tunnel/set_wind_speed',
                              SetWindSpeed.Request(wind_speed_mps=2.0)).success
            wait_for(lambda: states and states[-1].mode == WingState.RUNNING and states[-1].at_setpoint,
                     60, f'the wings running at {F_HZ} Hz')
            wait_for(lambda: winds and winds[-1].at_setpoint and winds[-1].wind_speed_mps > 1.9, 60,
                     'the fan at 2 m/s')
            t_signal = time.time_ns()
            for p in (rec, motor, tunnel):          # as launch does: everyone at once
                p.send_signal(signal.SIGINT)
            client.send_signal(signal.SIGINT)
            if second_signal:
                wait_for(lambda: 'recording on until the rig is at rest' in rec.log() or not rec.alive(),
                         30, 'the recorder waiting for the rig')
                # a later signal, not the same delivery twice (> REPEAT_S): 1 Hz into the ramp is 1 s
                wait_for(lambda: states[-1].frequency_hz < F_HZ - 1.0, 30, 'the ramp-down under way')
                rec.send_signal(signal.SIGTERM)
            assert rec.wait(DRAIN_S + 30) == 0, rec.log()
            assert motor.wait(30) == 0, motor.log()
            assert tunnel.wait(30) == 0, tunnel.log()
    finally:
        for p in procs:
            p.stop(signal.SIGKILL, timeout=10)
        if client is not None:
            client.kill()
            client.wait(timeout=10)
    after = [m for _, m in read_bag(bag)['/motor/state'] if stamp_to_ns(m.header.stamp) > t_signal]
    freqs = [m.frequency_hz for m in after]
    log = rec.log()
    if second_signal:
        assert 'closing the bag: a second signal (SIGTERM)' in log and 'not waiting for /motor/state' in log, log
        assert after and after[-1].frequency_hz > 0.0, 'closed at once: the wings were still ramping'
        return
    assert any(0.0 < f < 1.0 for f in freqs), f'the last Hz of the ramp-down are in the bag: {freqs[-5:]}'
    assert after[-1].frequency_hz == 0.0 and after[-1].mode == WingState.IDLE, 'the bag ends with the wings at rest'
    assert 'recording on until the rig is at rest' in log, log
    assert 'closing the bag: the rig is at rest' in log and '/motor/state at rest' in log, log
