"""tunnel_node backend:=abb wind_source:=pitot as a real process over DDS, against the ABB emulator.

The test publishes the pitot's dynamic pressure (the flow the emulated fan makes), the fan's
lease (/motor/heartbeat) and an air temperature; it drives the node through its services.
"""
import math
import signal
import threading
import time

import pytest

from abb_emulator import AbbDriveEmulator, S_FAULT
from rosproc import NodeProcess, Probe, wait_for

from diagnostic_msgs.msg import DiagnosticArray
from flap_common.ros import qos
from flap_msgs.msg import TunnelState
from flap_msgs.srv import SetWindSpeed
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure, Temperature
from std_msgs.msg import Header
from std_srvs.srv import Trigger

TABLE = [[0.5, 60.0], [2.0, 150.0], [5.0, 400.0]]
RHO = 101325.0 / (287.05 * 293.15)


def rpm_for(u):
    (u0, r0), (u1, r1) = (TABLE[1], TABLE[2]) if u >= 2.0 else (TABLE[0], TABLE[1])
    return r0 + (r1 - r0) * (u - u0) / (u1 - u0)


class Rig:
    """The pitot (q from the emulated fan's speed, via the table) and the lease, at 20 Hz."""

    def __init__(self, probe, drive):
        self.drive, self.probe = drive, probe
        self.pub_q = probe.node.create_publisher(FluidPressure, '/tunnel/dynamic_pressure', qos_profile_sensor_data)
        self.pub_hb = probe.node.create_publisher(Header, '/motor/heartbeat', qos.STATE)
        self.pitot, self.lease = True, True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def flow(self):
        rpm = self.drive.speed                         # the emulated fan's rpm
        # invert the table: the tunnel's flow at this fan speed
        for (u0, r0), (u1, r1) in zip(TABLE, TABLE[1:]):
            if rpm <= r1:
                return max(0.0, u0 + (u1 - u0) * (rpm - r0) / (r1 - r0)) if rpm >= r0 else u0 * rpm / r0
        return TABLE[-1][0]

    def _run(self):
        while not self._stop.is_set():
            if self.pitot:
                u = self.flow()
                self.pub_q.publish(FluidPressure(fluid_pressure=0.5 * RHO * u * u))
            if self.lease:
                self.pub_hb.publish(Header(frame_id='test'))
            time.sleep(0.05)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)


def set_param(probe, name, value):
    if isinstance(value, float):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    resp = probe.call(SetParameters, '/tunnel_node/set_parameters',
                      SetParameters.Request(parameters=[Parameter(name=name, value=v)]), timeout=30)
    return resp.results[0]


def at(states, u):
    return states[-1].wind_speed_setpoint_mps == u and states[-1].at_setpoint


def wind(probe, u):
    return probe.call(SetWindSpeed, '/tunnel/set_wind_speed', SetWindSpeed.Request(wind_speed_mps=u), timeout=30)


@pytest.fixture
def rig(tmp_path):
    table = tmp_path / 'fan.yaml'
    table.write_text('points: ' + str(TABLE) + '\n')
    with AbbDriveEmulator() as drive:
        params = {'backend': 'abb', 'wind_source': 'pitot', 'abb.host': '127.0.0.1',
                  'abb.port': drive.port, 'abb.calibration_file': str(table),
                  'abb.accel_time_s': 1.0, 'abb.decel_time_s': 1.0, 'abb.step_s': 0.1,
                  'abb.start_timeout_s': 20.0, 'at_setpoint_band_mps': 0.1,
                  'watchdog_timeout_s': 3.0, 'wind_timeout_s': 2.0}
        with NodeProcess('flap_motor', 'tunnel_node', params) as node, Probe('tunnel_abb_probe') as probe:
            r = Rig(probe, drive)
            try:
                yield node, probe, drive, r
            finally:
                r.close()


def test_abb_pitot_sweep_step_faults_lease_and_shutdown(rig):
    node, probe, drive, r = rig
    states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.EVENTS)
    wait_for(lambda: states and states[-1].fault == '', 60, 'a healthy /tunnel/state')
    assert (drive.acc, drive.dec) == (10, 10) and drive.history[0] == 0x047E
    s = states[-1]
    assert s.wind_speed_source == 'pitot' and s.air_density_source == 'parameters'
    assert s.air_density_kgpm3 == pytest.approx(RHO)

    resp = wind(probe, 5.5)
    assert not resp.success and 'fan.yaml' in resp.message and '0.5..5 m/s' in resp.message
    resp = wind(probe, 3.0)
    assert resp.success, resp.message
    assert drive.ref1 == round(rpm_for(3.0) * 16.8)
    wait_for(lambda: at(states, 3.0), 60, 'at_setpoint on the measured speed')
    assert states[-1].wind_speed_mps == pytest.approx(3.0, abs=0.1)
    assert drive.history[-3:] == [0x047E, 0x0406, 0x047F]
    wait_for(lambda: any('fan.speed_rpm' in {kv.key for kv in st.values}
                         for d in diags for st in d.status if 'tunnel fan' in st.name), 30, 'drive diagnostics')

    # air temperature published: density from it, and the state says so
    pub_t = probe.node.create_publisher(Temperature, '/tunnel/temperature', qos_profile_sensor_data)
    def temp_published():
        pub_t.publish(Temperature(temperature=30.0))
        return states[-1].air_density_source == 'measured_temperature'
    wait_for(temp_published, 30, 'density from /tunnel/temperature', interval=0.2)
    assert states[-1].temperature_k == pytest.approx(303.15)
    assert states[-1].air_density_kgpm3 == pytest.approx(101325.0 / (287.05 * 303.15))

    # parameters: read-only ones refused, the limit applied or refused at once
    res = set_param(probe, 'abb.max_rpm', 900.0)
    assert not res.successful and 'read-only' in res.reason.lower()
    res = set_param(probe, 'max_wind_speed_mps', 2.0)
    assert not res.successful and '3 m/s' in res.reason

    # the pitot goes quiet: NaN, a fault, not at setpoint
    r.pitot = False
    wait_for(lambda: states[-1].fault != '', 30, 'stale pitot fault')
    assert math.isnan(states[-1].wind_speed_mps) and not states[-1].at_setpoint
    assert 'stale' in states[-1].fault or 'dynamic_pressure' in states[-1].fault
    r.pitot = True
    wait_for(lambda: states[-1].fault == '' and at(states, 3.0), 30, 'valid again')

    # set 0: ramp stop
    assert wind(probe, 0.0).success
    assert drive.history[-1] == 0x047E and drive.ref1 == 0
    wait_for(lambda: drive.speed == 0.0, 60, 'fan ramped to rest')
    res = set_param(probe, 'max_wind_speed_mps', 4.0)
    assert res.successful
    resp = wind(probe, 4.5)
    assert not resp.success and 'max_wind_speed_mps = 4.0' in resp.message

    # the lease lapses: the fan is ramped down
    assert wind(probe, 2.0).success
    wait_for(lambda: drive.speed > 0, 30, 'fan starting')
    r.lease = False
    wait_for(lambda: drive.ref1 == 0 and drive.history[-1] == 0x047E, 60, 'watchdog ramp stop')
    wait_for(lambda: 'watchdog' in node.log(), 30, 'watchdog logged')
    r.lease = True

    # a drive trip: fault, NaN wind, refused commands until /tunnel/reset
    assert wind(probe, 2.0).success
    wait_for(lambda: at(states, 2.0), 60, 'running again')
    drive.trip(16)
    wait_for(lambda: 'tripped' in states[-1].fault, 30, 'drive fault in the state')
    assert math.isnan(states[-1].wind_speed_mps) and drive.history[-1] == 0x047E
    resp = wind(probe, 2.0)
    assert not resp.success and '/tunnel/reset' in resp.message
    resp = probe.call(Trigger, '/tunnel/reset', Trigger.Request(), timeout=30)
    assert resp.success, resp.message
    assert drive.snapshot()['state'] != S_FAULT

    # SIGTERM while running: ramp stop, exit 0
    assert wind(probe, 2.0).success
    wait_for(lambda: drive.speed > 50, 60, 'fan running before SIGTERM')
    node.proc.send_signal(signal.SIGTERM)
    assert node.wait(30) == 0
    assert drive.history[-1] == 0x047E and drive.ref1 == 0
    assert 'confirms the ramp stop' in node.log()


def test_abb_needs_a_wind_source_and_a_table(tmp_path):
    with NodeProcess('flap_motor', 'tunnel_node', {'backend': 'abb'}) as node:
        assert node.wait(60) == 2
        assert 'needs wind_source' in node.log()
    with NodeProcess('flap_motor', 'tunnel_node', {'backend': 'abb', 'wind_source': 'pitot'}) as node:
        assert node.wait(60) == 2
        assert 'abb.calibration_file' in node.log()
    bad = tmp_path / 'bad.yaml'
    bad.write_text('points: [[1, 100], [2, 90]]\n')
    with NodeProcess('flap_motor', 'tunnel_node', {'backend': 'abb', 'wind_source': 'pitot',
                                                   'abb.calibration_file': str(bad)}) as node:
        assert node.wait(60) == 2
        assert 'not strictly increasing' in node.log() and 'bad.yaml' in node.log()


def test_killed_node_the_drive_trips_on_its_own_and_the_restart_reports_it(tmp_path):
    """kill -9 of tunnel_node: no lease can help, the drive's comm-loss function must."""
    table = tmp_path / 'fan.yaml'
    table.write_text('points: ' + str(TABLE) + '\n')
    with AbbDriveEmulator() as drive:
        params = {'backend': 'abb', 'wind_source': 'setpoint', 'abb.host': '127.0.0.1',
                  'abb.port': drive.port, 'abb.calibration_file': str(table),
                  'abb.accel_time_s': 1.0, 'abb.decel_time_s': 1.0, 'abb.step_s': 0.1,
                  'abb.start_timeout_s': 20.0, 'abb.comm_fault_time_s': 1.0, 'watchdog_timeout_s': 0.0}
        with Probe('tunnel_kill_probe') as probe:
            states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
            with NodeProcess('flap_motor', 'tunnel_node', params) as node:
                wait_for(lambda: states and 'FAN WATCHDOG DISABLED' in node.log(), 60, 'node up')
                assert (drive.comm_func, drive.comm_time) == (1, 10)
                assert wind(probe, 2.0).success
                wait_for(lambda: drive.speed > 100, 60, 'fan running')
                node.proc.send_signal(signal.SIGKILL)
                node.wait(30)
                wait_for(lambda: drive.snapshot()['state'] == S_FAULT, 30, 'the drive trips on comm loss')
                assert drive.fault_code == 28
            states.clear()
            with NodeProcess('flap_motor', 'tunnel_node', params) as node:
                wait_for(lambda: states and 'tripped' in states[-1].fault, 60, 'restart reports the trip')
                assert math.isnan(states[-1].wind_speed_mps)
                resp = probe.call(Trigger, '/tunnel/reset', Trigger.Request(), timeout=30)
                assert resp.success, resp.message
                wait_for(lambda: states[-1].fault == '', 30, 'fault cleared')


def test_lab_rig_params_file_configures_the_drive_as_the_lab_does(tmp_path):
    """config/lab_rig.yaml loads; only the address and the table are overridden for the emulator."""
    from rosproc import ROOT
    table = tmp_path / 'fan.yaml'
    table.write_text('points: ' + str(TABLE) + '\n')
    with AbbDriveEmulator() as drive:
        args = ['--ros-args', '--params-file', str(ROOT / 'config' / 'lab_rig.yaml'),   # then overrides
                '-p', 'abb.host:=127.0.0.1', '-p', f'abb.port:={drive.port}',
                '-p', f'abb.calibration_file:={table}']
        with NodeProcess('flap_motor', 'tunnel_node', extra_args=args) as node, \
                Probe('tunnel_lab_probe') as probe:
            states = probe.collect(TunnelState, '/tunnel/state', qos.STATE)
            wait_for(lambda: states and 'connected' in node.log(), 60, 'connected')
            assert (drive.acc, drive.dec) == (200, 200), 'the lab writes 20 s accel/decel at connect'
            assert states[-1].wind_speed_source == 'pitot'
            assert 'REF1 MAX 1190' in node.log() and 'REF1 MAX =' not in node.log()
            resp = wind(probe, 4.9)          # 392 rpm: under the lab's 500 rpm
            assert resp.success, resp.message
            assert drive.ref1 == round(rpm_for(4.9) * 16.8)
