"""motor_node with backend galil against the DMC emulator on 127.0.0.1, over DDS."""
import pytest

from galil_emulator import GalilEmulator
from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_common.timeutil import stamp_to_ns
from flap_msgs.msg import WingState, Wingbeat
from flap_msgs.srv import SetWingbeat
from std_srvs.srv import Trigger

COUNTS, GEAR = 1600.0, 2.0


def test_galil_backend_commands_wingbeats_and_fault():
    emu = GalilEmulator()
    params = {'backend': 'galil', 'galil.host': '127.0.0.1', 'galil.port': emu.port,
              'galil.counts_per_rev': COUNTS, 'galil.gear_ratio': GEAR,
              'watchdog_timeout_s': 0.0, 'acceleration_hzps': 10.0}
    try:
        with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('galil_probe') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            beats = probe.collect(Wingbeat, '/motor/wingbeat', qos.EVENTS)
            wait_for(lambda: states, 30, '/motor/state from the galil backend')
            assert 'SHA' in emu.sent()
            resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=2.0))
            assert resp.success, resp.message
            cpw = COUNTS * GEAR
            assert emu.sent('JGA=')[-1] == f'JGA={int(2.0 * cpw)}'
            assert emu.sent('ACA=')[-1] == f'ACA={int(10.0 * cpw)}' and 'BGA' in emu.sent()
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING on the Galil')
            assert states[-1].frequency_hz == pytest.approx(2.0, rel=0.005)
            n0 = len(beats)
            wait_for(lambda: len(beats) >= n0 + 5, 30, 'wingbeats from TP read back')
            stamps = [stamp_to_ns(b.header.stamp) for b in beats[n0:]]
            period = (stamps[-1] - stamps[0]) / (len(stamps) - 1) / 1e9
            assert period == pytest.approx(0.5, rel=0.02)   # TP-poll interpolated stamps
            # an error reply: FAULT carrying the controller's TC1 text, the axis is stopped
            emu.inject_error('JGA=', 21, 'Begin not valid with axis in motion')
            resp = probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=3.0))
            assert not resp.success and '21 Begin not valid with axis in motion' in resp.message
            wait_for(lambda: states[-1].mode == WingState.FAULT, 30, 'FAULT')
            assert '21 Begin not valid with axis in motion' in states[-1].fault
            assert 'TC1' in emu.sent() and emu.sent('STA')
            wait_for(lambda: states[-1].frequency_hz == 0 and states[-1].at_setpoint, 30,
                     'axis stopped after the fault')
            assert emu.sent('MOA'), 'motor switched off after the fault stop'
            assert probe.call(Trigger, '/motor/reset', Trigger.Request()).success
            wait_for(lambda: states[-1].mode == WingState.IDLE, 30, 'IDLE after reset')
            assert 'FAULT' in node.log()
            # after the reset it runs again (re-enabled with SH), and a stop parks at midstroke
            n_sh = emu.sent().count('SHA')
            assert probe.call(SetWingbeat, '/motor/set_wingbeat',
                              SetWingbeat.Request(frequency_hz=1.0)).success
            assert emu.sent().count('SHA') == n_sh + 1
            wait_for(lambda: states[-1].mode == WingState.RUNNING, 30, 'RUNNING after reset')
            assert probe.call(Trigger, '/motor/stop', Trigger.Request()).success
            wait_for(lambda: states[-1].mode == WingState.IDLE, 30, 'IDLE (parked) after stop')
            assert emu.sent('PRA='), 'a relative park move'
            assert abs(states[-1].theta_rad) < 0.01, 'wings parked at midstroke'
    finally:
        emu.close()


def test_unreachable_galil_is_a_clear_start_error():
    emu = GalilEmulator()
    port = emu.port
    emu.close()
    node = NodeProcess('flap_motor', 'motor_node', {'backend': 'galil', 'galil.host': '127.0.0.1',
                                                    'galil.port': port})
    node.start()
    assert node.wait(30) == 2
    assert 'cannot start the Galil backend' in node.log() and 'galil.host' in node.log()
    node.stop()
