"""tunnel_node as a managed (lifecycle) node, against the sim fan and the ABB drive emulator,
driven through the lifecycle services as `ros2 lifecycle set` would: activate -> deactivate
leaves the fan at 0 on its ramp, a failed configure connects nothing, shutdown from active
ramps the fan down before the process leaves."""
from diagnostic_msgs.msg import DiagnosticArray
from flap_common.ros import qos
from flap_msgs.msg import TunnelState
from flap_msgs.srv import SetWindSpeed
from std_msgs.msg import Header

from abb_emulator import AbbDriveEmulator, free_port
from lifecycle_client import change_state, get_state, latest_status, configure_fails
from rosproc import NodeProcess, Probe, wait_for

DIAG = 'tunnel_node: tunnel fan'
CW_RAMP_STOP = 0x047E


def wind(probe, u):
    return probe.call(SetWindSpeed, '/tunnel/set_wind_speed', SetWindSpeed.Request(wind_speed_mps=u), timeout=30)


def test_sim_activate_deactivate_brings_the_fan_to_zero_and_shutdown_from_active():
    params = {'backend': 'sim', 'autostart': False, 'watchdog_timeout_s': 0.0, 'sim.tau_s': 0.5}
    with NodeProcess('flap_motor', 'tunnel_node', params) as node, Probe('tunnel_lc') as probe:
        states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        assert get_state(probe, '/tunnel_node') == 'unconfigured'
        wait_for(lambda: latest_status(diags, DIAG) is not None, 30, 'diagnostics while unconfigured')
        assert latest_status(diags, DIAG).message.startswith('unconfigured: not connected')
        resp = wind(probe, 2.0)
        assert not resp.success and 'unconfigured' in resp.message

        assert change_state(probe, '/tunnel_node', 'configure')
        resp = wind(probe, 2.0)
        assert not resp.success and 'inactive' in resp.message, 'no wind before activate'
        assert change_state(probe, '/tunnel_node', 'activate')
        assert wind(probe, 2.0).success
        wait_for(lambda: states and states[-1].wind_speed_mps > 1.8, 60, 'the sim fan at 2 m/s')

        assert change_state(probe, '/tunnel_node', 'deactivate')
        wait_for(lambda: states[-1].wind_speed_setpoint_mps == 0.0, 30, 'setpoint 0 after deactivate')
        wait_for(lambda: states[-1].wind_speed_mps < 0.05 and states[-1].at_setpoint, 60,
                 'the fan ramped to 0 after deactivate')
        assert not wind(probe, 1.0).success, 'an inactive tunnel_node refuses wind speeds'
        assert change_state(probe, '/tunnel_node', 'cleanup')
        assert get_state(probe, '/tunnel_node') == 'unconfigured'

        assert change_state(probe, '/tunnel_node', 'configure')
        assert change_state(probe, '/tunnel_node', 'activate')
        assert wind(probe, 2.0).success
        wait_for(lambda: states[-1].wind_speed_mps > 1.8, 60, 'the sim fan at 2 m/s again')
        assert change_state(probe, '/tunnel_node', 'shutdown')
        assert node.wait(60) == 0
        assert 'shutdown: fan at 0.0' in node.log(), node.log()[-2000:]


def test_abb_unreachable_drive_fails_configure_and_stays_unconfigured(tmp_path):
    table = tmp_path / 'fan.yaml'
    table.write_text('points: [[0.5, 60.0], [2.0, 150.0], [5.0, 400.0]]\n')
    params = {'backend': 'abb', 'wind_source': 'setpoint', 'abb.host': '127.0.0.1',
              'abb.port': free_port(), 'abb.calibration_file': str(table), 'autostart': False}
    with NodeProcess('flap_motor', 'tunnel_node', params) as node, Probe('tunnel_lc_abb') as probe:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        st = configure_fails(probe, node, '/tunnel_node', diags, DIAG)
        assert 'cannot connect' in st.message and 'abb.host' in st.message
        assert not wind(probe, 1.0).success


def test_abb_activate_deactivate_ramp_stops_the_drive_and_shutdown_from_active(tmp_path):
    table = tmp_path / 'fan.yaml'
    table.write_text('points: [[0.5, 60.0], [2.0, 150.0], [5.0, 400.0]]\n')
    with AbbDriveEmulator() as drive:
        params = {'backend': 'abb', 'wind_source': 'setpoint', 'abb.host': '127.0.0.1',
                  'abb.port': drive.port, 'abb.calibration_file': str(table),
                  'abb.accel_time_s': 1.0, 'abb.decel_time_s': 1.0, 'abb.step_s': 0.1,
                  'abb.start_timeout_s': 20.0, 'autostart': False}
        with NodeProcess('flap_motor', 'tunnel_node', params) as node, Probe('tunnel_lc_abb2') as probe:
            hb = probe.node.create_publisher(Header, '/motor/heartbeat', qos.STATE)
            wait_for(lambda: probe.node.count_publishers('/diagnostics') > 0, 30, 'tunnel_node up')
            assert drive.history == [], 'unconfigured: nothing written to the drive'
            assert change_state(probe, '/tunnel_node', 'configure')
            assert (drive.acc, drive.dec) == (10, 10) and drive.history[-1] == CW_RAMP_STOP, \
                'configure writes the ramps and a ramp stop'
            assert change_state(probe, '/tunnel_node', 'activate')
            assert wind(probe, 2.0).success
            def running():
                hb.publish(Header(frame_id='test'))
                return drive.speed > 50
            wait_for(running, 60, 'the fan running')
            assert change_state(probe, '/tunnel_node', 'deactivate')
            assert drive.history[-1] == CW_RAMP_STOP and drive.ref1 == 0, 'deactivate: ramp stop, REF1 0'
            wait_for(lambda: drive.speed == 0.0, 60, 'the drive ramped the fan to rest')
            assert change_state(probe, '/tunnel_node', 'activate')
            assert wind(probe, 2.0).success
            wait_for(running, 60, 'the fan running again')
            assert change_state(probe, '/tunnel_node', 'shutdown')
            assert node.wait(60) == 0
            assert drive.history[-1] == CW_RAMP_STOP and drive.ref1 == 0
            assert 'confirms the ramp stop' in node.log()
