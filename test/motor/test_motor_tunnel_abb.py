"""The ABB fan driver and the tunnel controller against the ABB Drives profile emulator."""
import math
import time

import pytest

from abb_emulator import S_FAULT, S_INHIBITED, S_READY_ON, AbbDriveEmulator
from flap_motor.air import AirState
from flap_motor.backends.abb_fan import AbbConfig, AbbFan, FanError
from flap_motor.backends.abb_profile import StatusWord
from flap_motor.fan_calibration import FanCalibration
from flap_motor.limits import TunnelLimits
from flap_motor.pitot import PitotWind
from flap_motor.tunnel_controller import TunnelController
from flap_motor.watchdog import Watchdog

RPM = 300.0


def now() -> int:
    return time.monotonic_ns()


def poll_until(fan, pred, what, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        st = fan.poll(now())
        if pred(st):
            return st
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


def config(drive, **kw) -> AbbConfig:
    base = dict(host='127.0.0.1', port=drive.port, unit_id=1, accel_time_s=1.0, decel_time_s=1.0,
                max_rpm=500.0, step_s=0.1, start_timeout_s=10.0, timeout_s=0.5)
    base.update(kw)
    return AbbConfig(**base)


@pytest.fixture
def drive():
    with AbbDriveEmulator() as d:
        yield d


def test_emulator_refuses_what_the_profile_refuses(drive):
    from pymodbus.client import ModbusTcpClient
    c = ModbusTcpClient('127.0.0.1', port=drive.port, timeout=1.0, retries=0)
    assert c.connect()
    try:
        c.write_register(0, 0x047F, device_id=1)           # run straight from SWITCH-ON INHIBITED
        assert drive.snapshot()['state'] == S_INHIBITED
        assert c.write_register(1, 30000, device_id=1).exception_code == 3   # REF1 beyond 20000
        assert c.write_register(3, 1, device_id=1).exception_code == 2       # status word read-only
        assert c.read_holding_registers(50, count=1, device_id=1).exception_code == 2
        c.write_register(0, 0x047E, device_id=1)
        assert drive.snapshot()['state'] == S_READY_ON
    finally:
        c.close()


def test_start_sequence_ref1_and_ramp_stop(drive):
    fan = AbbFan(config(drive))
    logs = fan.connect(now())
    assert (drive.acc, drive.dec) == (10, 10), 'accel/decel time 1 written at connect (0.1 s)'
    assert any('connected' in t for _, t in logs)
    assert drive.history == [0x047E]
    fan.set_rpm(now(), RPM)
    assert drive.ref1 == round(RPM * 16.8)
    st = poll_until(fan, lambda s: s.at_reference, 'at reference')
    assert drive.history == [0x047E, 0x047E, 0x0406, 0x047F], 'the lab\'s start sequence, in order'
    assert st.status.state == 'OPERATING' and st.status.remote
    expected = round(RPM * 16.8) / 20000 * 1190       # REF1 / 20000 x REF1 MAX
    st = poll_until(fan, lambda s: abs(s.actuals.speed_rpm - expected) <= 1.0, 'the ramp to end')
    assert st.actuals.power_kw > 0 and st.actuals.current_a > 0
    fan.stop(now())
    assert drive.history[-1] == 0x047E and drive.ref1 == 0
    st = fan.poll(now())
    assert not st.status.ready_run, 'OFF1 active: ramping down'
    assert st.actuals.speed_rpm > 0, 'a ramp stop, not a coast to an instant zero'
    poll_until(fan, lambda s: s.phase == 'stopped', 'stopped')
    assert drive.snapshot()['state'] == S_READY_ON and drive.speed == 0.0
    fan.close()


def test_refusals_before_sending(drive):
    fan = AbbFan(config(drive, max_rpm=400.0))
    fan.connect(now())
    n = len(drive.history)
    with pytest.raises(FanError, match='abb.max_rpm'):
        fan.set_rpm(now(), 401.0)
    with pytest.raises(FanError, match='abb.max_rpm'):
        fan.set_rpm(now(), math.nan)
    assert len(drive.history) == n and drive.ref1 == 0
    with pytest.raises(ValueError, match='REF1'):
        AbbConfig(max_rpm=1500.0, ref1_per_rpm=16.8)
    fan.close()


def test_connect_stops_a_fan_found_running(drive):
    fan = AbbFan(config(drive))
    fan.connect(now())
    fan.set_rpm(now(), RPM)
    poll_until(fan, lambda s: s.at_reference, 'at reference')
    fan.close()                                     # the old tunnel_node dies here
    again = AbbFan(config(drive))
    logs = again.connect(now())
    assert any('found the fan running' in t for _, t in logs)
    assert drive.history[-1] == 0x047E or drive.ref1 == 0
    assert not StatusWord(drive.snapshot()['sw']).ready_ref
    again.close()


def test_ref1_max_mismatch_is_reported():
    with AbbDriveEmulator(ref1_max_rpm=1500) as drive:
        fan = AbbFan(config(drive))
        logs = fan.connect(now())
        assert any(level == 'warn' and '1105 REF1 MAX = 1500' in t for level, t in logs)
        fan.close()


def test_local_control_start_fails_as_a_fault(drive):
    drive.set_local(True)
    fan = AbbFan(config(drive, start_timeout_s=1.0))
    logs = fan.connect(now())
    assert any('LOCAL' in t for _, t in logs)
    fan.set_rpm(now(), RPM)
    st = poll_until(fan, lambda s: s.fault, 'a fault')
    assert 'LOCAL' in st.fault
    fan.close()


# -- the controller: faults end in a stopped fan and a NaN wind speed -----------------------------
def controller(drive, source='pitot', **kw):
    fan = AbbFan(config(drive, **kw))
    cal = FanCalibration([[0.5, 60.0], [2.0, 150.0], [5.0, 400.0]], 'test-table')
    pitot = PitotWind(timeout_s=2.0)
    ctl = TunnelController('abb', source, fan, TunnelLimits(6.0), AirState(293.15, 101325.0, 10.0),
                           Watchdog(0.0), 0.1, pitot, cal)
    return ctl, pitot


def q_for(u, rho=101325.0 / (287.05 * 293.15)):
    return 0.5 * rho * u * u


def tick_until(ctl, pitot, pred, what, u_fn=None, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        t = now()
        if u_fn is not None:
            pitot.on_dynamic_pressure(t, q_for(u_fn()))
        r = ctl.tick(t)
        if pred(r):
            return r
        time.sleep(0.02)
    raise AssertionError(f'timed out waiting for {what}')


def test_controller_runs_the_fan_from_the_table_and_reports_the_pitot(drive):
    ctl, pitot = controller(drive)
    ctl.tick(now())                                 # connects
    ok, msg = ctl.set_wind_speed(now(), 3.0)
    assert ok, msg
    rpm = 150.0 + (3.0 - 2.0) / 3.0 * 250.0         # linear between [2, 150] and [5, 400]
    assert drive.ref1 == round(rpm * 16.8)
    ok, msg = ctl.set_wind_speed(now(), 5.5)
    assert not ok and 'test-table' in msg and '0.5..5 m/s' in msg
    # the pitot sees the flow the emulated fan makes (3 m/s at reference)
    flow = lambda: drive.speed / (round(rpm * 16.8) / 20000 * 1190) * 3.0  # noqa: E731
    r = tick_until(ctl, pitot, lambda r: r.at_setpoint, 'at_setpoint', flow)
    assert r.source == 'pitot' and r.wind_speed_mps == pytest.approx(3.0, abs=0.1)
    assert r.fan['at_reference'] is True and float(r.fan['speed_rpm']) > 0
    assert r.fault == ''
    # the pitot goes quiet: unknown wind (NaN), a fault, not at setpoint; the fan keeps running
    time.sleep(2.2)
    r = ctl.tick(now())
    assert math.isnan(r.wind_speed_mps) and not r.at_setpoint and 'stale' in r.fault
    assert not ctl.latched
    r = tick_until(ctl, pitot, lambda r: r.at_setpoint, 'valid again', flow)
    assert r.fault == ''
    ctl.stop(now(), 'test')
    ctl.fan.close()


def test_drive_fault_latches_stops_and_needs_a_reset(drive):
    ctl, pitot = controller(drive)
    ctl.tick(now())
    assert ctl.set_wind_speed(now(), 3.0)[0]
    tick_until(ctl, pitot, lambda r: r.fan.get('at_reference'), 'running', lambda: 3.0)
    drive.trip(16, persistent=True)
    r = tick_until(ctl, pitot, lambda r: r.fault, 'the fault', lambda: 3.0)
    assert 'tripped' in r.fault and math.isnan(r.wind_speed_mps) and not r.at_setpoint
    assert drive.history[-1] == 0x047E, 'ramp stop sent on the fault'
    assert ctl.setpoint == 0.0
    ok, msg = ctl.set_wind_speed(now(), 3.0)
    assert not ok and '/tunnel/reset' in msg
    ok, msg = ctl.reset(now())
    assert not ok and 'still tripped' in msg
    drive.clear_fault_cause()
    ok, msg = ctl.reset(now())
    assert ok, msg
    assert drive.snapshot()['state'] != S_FAULT
    assert ctl.set_wind_speed(now(), 2.0)[0]
    tick_until(ctl, pitot, lambda r: r.fan.get('at_reference'), 'running after reset', lambda: 2.0)
    ctl.stop(now(), 'test')
    ctl.fan.close()


def test_comms_timeout_is_a_fault_then_reconnects_and_stops(drive):
    ctl, pitot = controller(drive, timeout_s=0.3)
    ctl.tick(now())
    assert ctl.set_wind_speed(now(), 3.0)[0]
    tick_until(ctl, pitot, lambda r: r.fan.get('at_reference'), 'running', lambda: 3.0)
    drive.hang(True)
    r = tick_until(ctl, pitot, lambda r: r.fault, 'the comms fault', lambda: 3.0)
    assert 'failed' in r.fault and math.isnan(r.wind_speed_mps)
    assert ctl.latched and not ctl.fan.connected
    n = len(drive.history)
    drive.hang(False)
    tick_until(ctl, pitot, lambda r: ctl.fan.connected, 'the reconnect', lambda: 3.0)
    assert 0x047E in drive.history[n:], 'ramp stop after reconnecting'
    assert ctl.latched, 'the fault stays until /tunnel/reset'
    assert ctl.reset(now())[0]
    ctl.fan.close()


def test_setpoint_source_is_never_at_setpoint(drive):
    ctl, pitot = controller(drive, source='setpoint')
    ctl.tick(now())
    assert ctl.set_wind_speed(now(), 2.0)[0]
    r = tick_until(ctl, pitot, lambda r: r.fan.get('at_reference'), 'running')
    assert r.source == 'setpoint' and r.wind_speed_mps == 2.0 and not r.at_setpoint
    assert any('NOT MEASURED' in w for w in r.warnings)
    ctl.stop(now(), 'test')
    ctl.fan.close()


def test_no_drive_on_the_network_is_reported_and_nothing_is_claimed():
    from abb_emulator import free_port

    class Nobody:
        port = free_port()                          # nothing listens here
    ctl, _ = controller(Nobody, timeout_s=0.2)
    r = ctl.tick(now())
    assert 'cannot connect' in r.fault and math.isnan(r.wind_speed_mps) and not r.at_setpoint
    ok, msg = ctl.set_wind_speed(now(), 3.0)
    assert not ok and 'not connected' in msg
    ok, msg = ctl.set_wind_speed(now(), 0.0)
    assert not ok and 'not connected' in msg, 'a stop that cannot be sent is not reported as done'


def test_comm_loss_supervision_written_read_back_and_the_drive_trips_on_silence(drive):
    fan = AbbFan(config(drive, comm_fault_time_s=1.0))
    logs = fan.connect(now())
    assert (drive.comm_func, drive.comm_time) == (1, 10)
    assert fan.comm_supervised and 'read back' in fan.comm_supervision
    assert not any(level == 'warn' and '3018' in text for level, text in logs)
    fan.set_rpm(now(), RPM)
    poll_until(fan, lambda st: st.phase == 'running', 'running')
    time.sleep(1.6)                       # the node is gone: nothing on the fieldbus
    assert drive.snapshot()['state'] == S_FAULT and drive.fault_code == 28
    fan.close()


def test_default_is_a_few_seconds_of_supervision():
    assert 1.0 <= AbbConfig().comm_fault_time_s <= 5.0


def test_a_drive_that_refuses_3018_3019_is_a_warning_naming_the_risk():
    with AbbDriveEmulator(comm_params=False) as drive:
        fan = AbbFan(config(drive, comm_fault_time_s=3.0))
        logs = fan.connect(now())          # connects: the fan is still usable
        warns = [text for level, text in logs if level == 'warn']
        assert any('3018' in w and 'runs on at its last speed' in w for w in warns), logs
        assert not fan.comm_supervised and 'NO comm-loss supervision' in fan.comm_supervision
        assert fan.set_rpm(now(), RPM)
        fan.stop(now())
        fan.close()
