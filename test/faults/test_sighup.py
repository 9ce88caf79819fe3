"""SIGHUP (the SSH session or terminal a node was started from closed) brings the hardware to
its safe state like SIGINT and SIGTERM: the wings ramp down, the recorder closes its bag, and
the node exits 0 (issue 24: SIGHUP killed a node without either)."""
import signal

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('flap_msgs.msg')
from flap_common.ros import qos  # noqa: E402
from flap_common.ros.main import STOP_SIGNALS  # noqa: E402
from flap_msgs.msg import WingState  # noqa: E402
from flap_msgs.srv import SetWingbeat  # noqa: E402


def test_sighup_is_a_stop_signal():
    assert signal.SIGHUP in STOP_SIGNALS


def test_sighup_ramps_the_wings_down_before_exit(tmp_path):
    node = NodeProcess('flap_motor', 'motor_node', {'watchdog_timeout_s': 0.0, 'acceleration_hzps': 4.0},
                       log_dir=tmp_path).start()
    probe = Probe('sighup_probe')
    try:
        states = probe.collect(WingState, '/motor/state', qos.STATE)
        wait_for(lambda: states, 30, '/motor/state')
        assert probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=4.0)).success
        wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING')
        n = len(states)
        node.proc.send_signal(signal.SIGHUP)
        assert node.wait(20) == 0, node.log()
        after = states[n:]
        assert after and after[-1].frequency_hz == 0.0, 'last state: wings at rest'
        assert any(0 < s.frequency_hz < 4.0 for s in after), 'ramped, not cut'
        assert 'shutdown: wings stopped' in node.log()
    finally:
        probe.close()
        node.stop()


def test_sighup_closes_the_recorders_bag(tmp_path):
    bag = tmp_path / 'bag'
    rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(bag)}, log_dir=tmp_path).start()
    try:
        wait_for(lambda: 'recording ' in rec.log() or not rec.alive(), 60, 'the recorder ready line')
        rec.proc.send_signal(signal.SIGHUP)
        assert rec.wait(30) == 0, rec.log()
        assert f'bag {bag} closed' in rec.log()
        assert not (bag / '.writing').exists() or not any((bag / '.writing').iterdir())
    finally:
        rec.stop()
