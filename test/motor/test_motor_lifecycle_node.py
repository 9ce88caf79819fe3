"""motor_node as a managed (lifecycle) node, against the sim and the Galil emulator, driven
through the lifecycle services as `ros2 lifecycle set` would: activate -> deactivate leaves the
wings at rest, a failed configure connects nothing, shutdown from active stops the wings."""
from diagnostic_msgs.msg import DiagnosticArray
from flap_common.ros import qos
from flap_msgs.msg import WingState
from flap_msgs.srv import SetPitch, SetWingbeat
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_srvs.srv import Trigger

from galil_emulator import GalilEmulator
from lifecycle_client import change_state, get_state, latest_status, configure_fails
from rosproc import NodeProcess, Probe, wait_for

DIAG = 'motor_node: wingbeat motor'


def flap(probe, hz):
    return probe.call(SetWingbeat, '/motor/set_wingbeat', SetWingbeat.Request(frequency_hz=hz), timeout=30)


def set_acceleration(probe, hzps):
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=hzps)
    req = SetParameters.Request(parameters=[Parameter(name='acceleration_hzps', value=value)])
    result = probe.call(SetParameters, '/motor_node/set_parameters', req, timeout=30).results[0]
    assert result.successful, result.reason


def test_sim_configure_activate_deactivate_cleanup_and_shutdown_from_active():
    params = {'backend': 'sim', 'autostart': False, 'watchdog_timeout_s': 0.0,
              'acceleration_hzps': 5.0}
    with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('motor_lc') as probe:
        states = probe.collect(WingState, '/motor/state', qos.STATE)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        assert get_state(probe, '/motor_node') == 'unconfigured'
        wait_for(lambda: latest_status(diags, DIAG) is not None, 30, 'diagnostics while unconfigured')
        assert latest_status(diags, DIAG).message.startswith('unconfigured: not connected')
        resp = flap(probe, 2.0)
        assert not resp.success and 'unconfigured' in resp.message and 'configure' in resp.message
        assert not states, 'an unconfigured motor_node publishes no /motor/state'

        assert change_state(probe, '/motor_node', 'configure')
        assert get_state(probe, '/motor_node') == 'inactive'
        wait_for(lambda: states, 30, '/motor/state once configured')
        resp = flap(probe, 2.0)
        assert not resp.success and 'inactive' in resp.message, 'no motion before activate'
        resp = probe.call(SetPitch, '/motor/set_pitch', SetPitch.Request(pitch_rad=0.1))
        assert not resp.success and 'inactive' in resp.message

        assert change_state(probe, '/motor_node', 'activate')
        assert flap(probe, 2.0).success
        wait_for(lambda: states[-1].frequency_hz > 1.5, 60, 'the wings at 2 Hz')

        # a slow ramp (40 s from 2 Hz): cleanup while the wings still move is refused
        set_acceleration(probe, 0.05)
        assert change_state(probe, '/motor_node', 'deactivate')
        assert get_state(probe, '/motor_node') == 'inactive'
        assert not change_state(probe, '/motor_node', 'cleanup'), 'no disconnect while the wings move'
        assert get_state(probe, '/motor_node') == 'inactive'
        assert 'cleanup failed: the wings are still moving' in node.log()
        assert states[-1].frequency_hz > 0.5 and states[-1].frequency_setpoint_hz == 0.0
        set_acceleration(probe, 5.0)
        wait_for(lambda: states[-1].frequency_hz == 0.0 and states[-1].frequency_setpoint_hz == 0.0
                 and states[-1].mode == 0, 60, 'the wings ramped to rest (IDLE) after deactivate')
        assert not flap(probe, 1.0).success, 'an inactive motor_node refuses motion'
        wait_for(lambda: latest_status(diags, DIAG).message.startswith('inactive'), 30,
                 '/diagnostics reporting inactive')

        assert change_state(probe, '/motor_node', 'cleanup')
        assert get_state(probe, '/motor_node') == 'unconfigured'
        # configure again (a parameter read at configure applies without a restart), run, and
        # shut down from active: the wings stop before the process leaves
        assert change_state(probe, '/motor_node', 'configure')
        assert change_state(probe, '/motor_node', 'activate')
        assert flap(probe, 2.0).success
        wait_for(lambda: states[-1].frequency_hz > 1.5, 60, 'the wings at 2 Hz again')
        assert change_state(probe, '/motor_node', 'shutdown')
        assert node.wait(60) == 0
        assert 'shutdown: wings stopped' in node.log()
        assert states[-1].frequency_hz == 0.0, 'the last /motor/state: wings at rest'


def test_galil_unreachable_fails_configure_and_stays_unconfigured():
    emu = GalilEmulator()
    port = emu.port
    emu.close()                                    # nobody listens there now
    params = {'backend': 'galil', 'pitch_backend': 'manual', 'autostart': False,
              'galil.host': '127.0.0.1', 'galil.port': port, 'watchdog_timeout_s': 0.0}
    with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('motor_lc_galil') as probe:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        st = configure_fails(probe, node, '/motor_node', diags, DIAG)
        assert 'cannot start the Galil backend' in st.message and 'galil.host' in st.message
        assert 'configure failed: motor_node: cannot start the Galil backend' in node.log()
        resp = flap(probe, 1.0)
        assert not resp.success and 'unconfigured' in resp.message
        assert probe.call(Trigger, '/motor/stop', Trigger.Request()).success, 'stop is never refused'


def test_galil_activate_deactivate_leaves_the_axis_at_rest():
    galil = GalilEmulator()
    try:
        params = {'backend': 'galil', 'pitch_backend': 'manual', 'autostart': False,
                  'galil.host': '127.0.0.1', 'galil.port': galil.port, 'watchdog_timeout_s': 0.0,
                  'acceleration_hzps': 5.0}
        with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('motor_lc_galil2') as probe:
            states = probe.collect(WingState, '/motor/state', qos.STATE)
            diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
            wait_for(lambda: latest_status(diags, DIAG) is not None, 30, 'motor_node up')
            assert galil.clients() == 0, 'unconfigured: no connection to the controller'
            assert change_state(probe, '/motor_node', 'configure')
            assert galil.clients() == 1 and 'SHB' in galil.sent(), 'configure connects and sets up the axis'
            assert not galil.axis('B').moving
            assert change_state(probe, '/motor_node', 'activate')
            assert flap(probe, 2.0).success
            wait_for(lambda: states and states[-1].frequency_hz > 1.5, 60, 'the axis at 2 Hz')
            assert galil.axis('B').moving
            assert change_state(probe, '/motor_node', 'deactivate')
            wait_for(lambda: not galil.axis('B').moving, 60, 'the Galil axis at rest after deactivate')
            wait_for(lambda: states[-1].frequency_hz == 0.0, 60, '/motor/state at rest')
            # motor_node refuses cleanup until its own reading has the moving bit clear: after
            # the stop come the parking move and the last smoothed steps (KS), so a 0 Hz state
            # may come a poll earlier; an operator asks again, and so does this test
            wait_for(lambda: change_state(probe, '/motor_node', 'cleanup'), 60,
                     'cleanup accepted once the axis is at rest', interval=0.5)
            n, seen = len(galil.sent()), len(diags)
            wait_for(lambda: sum(1 for d in diags[seen:] for st in d.status if st.name == DIAG
                                 and st.message.startswith('unconfigured: not connected')) >= 2, 30,
                     'two diagnostics periods reporting unconfigured')
            assert len(galil.sent()) == n, 'cleanup disconnected: no command reaches the controller'
            assert node.alive()
    finally:
        galil.close()
