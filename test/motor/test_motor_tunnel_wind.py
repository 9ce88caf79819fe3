"""Wind speed, air density, fan calibration and the tunnel controller's rules, without ROS."""
import math

import pytest

from flap_motor.air import AirState
from flap_motor.fan_calibration import CalibrationError, FanCalibration
from flap_motor.limits import TunnelLimits
from flap_motor.pitot import PitotWind
from flap_motor.tunnel import ManualTunnel, SimTunnel
from flap_motor.tunnel_controller import TunnelController
from flap_motor.watchdog import Watchdog
from flap_common.wind_unsteadiness import WindUnsteadiness
from flap_sweep.plan import Suspenders
from flap_sweep.suspenders import RigSnapshot, tripped

NS = 1_000_000_000
RHO = 101325.0 / (287.05 * 293.15)


def test_calibration_interpolates_and_refuses_outside_the_table(tmp_path):
    f = tmp_path / 'fan.yaml'
    f.write_text('points: [[1.0, 100.0], [3.0, 250.0], [5.0, 450.0]]\n')
    cal = FanCalibration.load(f)
    assert cal.rpm_for(2.0) == pytest.approx(175.0)
    assert cal.rpm_for(4.5) == pytest.approx(400.0)
    assert cal.rpm_for(5.0) == 450.0 and cal.rpm_for(0.0) == 0.0
    assert cal.speed_for(175.0) == pytest.approx(2.0) and math.isnan(cal.speed_for(50.0))
    for u in (0.5, 5.01):
        with pytest.raises(CalibrationError, match=r'fan\.yaml.*1\.\.5 m/s'):
            cal.rpm_for(u)


@pytest.mark.parametrize('text, words', [
    ('points: [[1, 100], [2, 90]]', 'not strictly increasing'),
    ('points: [[2, 100], [1, 150]]', 'not strictly increasing'),
    ('points: [[1, 100]]', 'at least 2'),
    ('points: [[1, 100, 3], [2, 200]]', 'pairs'),
    ('speeds: []', 'points:'),
    ('points: [[1, .nan], [2, 200]]', 'finite'),
    ('points: [[1, 100], [2, 200]', 'not valid YAML'),
])
def test_calibration_refuses_bad_tables(tmp_path, text, words):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    with pytest.raises(CalibrationError, match=words) as info:
        FanCalibration.load(f)
    assert 'bad.yaml' in str(info.value)
    with pytest.raises(CalibrationError, match='cannot read'):
        FanCalibration.load(tmp_path / 'missing.yaml')


def test_pitot_speed_staleness_and_bad_zero():
    p = PitotWind(timeout_s=2.0, negative_limit_pa=20.0)
    u, fault = p.speed(0, RHO)
    assert math.isnan(u) and 'no wind measurement yet' in fault
    q = 0.5 * RHO * 4.0 ** 2
    p.on_dynamic_pressure(1 * NS, q)
    assert p.speed(2 * NS, RHO) == (pytest.approx(4.0), '')
    assert p.speed(2 * NS, 1.0)[0] == pytest.approx(math.sqrt(2 * q / 1.0))
    u, fault = p.speed(3 * NS + 1, RHO)
    assert math.isnan(u) and 'stale' in fault and '2 s' in fault
    p.on_dynamic_pressure(4 * NS, -3.0)            # zero offset at rest
    assert p.speed(4 * NS, RHO) == (0.0, '')
    p.on_dynamic_pressure(5 * NS, -25.0)
    u, fault = p.speed(5 * NS, RHO)
    assert math.isnan(u) and 'swapped' in fault


def test_air_density_sources():
    a = AirState(293.15, 101325.0, timeout_s=5.0)
    r = a.read(0)
    assert r.source == 'parameters' and r.density_kgpm3 == pytest.approx(RHO)
    assert a.on_temperature_celsius(1 * NS, 25.0) is None
    r = a.read(1 * NS)
    assert r.source == 'measured_temperature' and r.temperature_k == pytest.approx(298.15)
    assert a.on_pressure_pa(2 * NS, 95000.0) is None
    r = a.read(2 * NS)
    assert r.source == 'measured' and r.density_kgpm3 == pytest.approx(95000.0 / (287.05 * 298.15))
    assert 'degC' in a.on_temperature_celsius(3 * NS, 298.15)   # kelvin sent as celsius: refused
    r = a.read(6.5 * NS)                                       # temperature stale, pressure fresh
    assert r.source == 'measured_pressure' and r.temperature_k == 293.15
    assert a.stale_sensors(6.5 * NS) == ['/tunnel/temperature']


def sim_controller(watchdog_s=2.0, source='sim'):
    return TunnelController('sim', source, SimTunnel(0, 0.2, 0.05), TunnelLimits(6.0),
                            AirState(293.15, 101325.0, 10.0), Watchdog(watchdog_s), 0.05,
                            PitotWind(2.0) if source == 'pitot' else None)


def test_fan_lease_ramps_the_fan_down_when_the_heartbeat_lapses():
    c = sim_controller(2.0)
    assert c.set_wind_speed(0, 4.0)[0]
    for t in (1, 2, 3, 3.9):
        c.heartbeat(int(t * NS))
        assert c.tick(int(t * NS)).setpoint_mps == 4.0
    r = c.tick(int(6.0 * NS))                  # 2.1 s without a heartbeat
    assert r.setpoint_mps == 0.0 and c.watchdog_stops == 1
    assert any(level == 'error' and 'watchdog' in text for level, text in r.logs)
    r = c.tick(int(9.0 * NS))
    assert r.wind_speed_mps < 0.05 and r.at_setpoint
    off = sim_controller(0.0)
    assert off.set_wind_speed(0, 4.0)[0]
    assert off.tick(int(100 * NS)).setpoint_mps == 4.0 and off.watchdog_stops == 0


def test_sim_source_at_setpoint_is_the_fans_state_not_a_gust_of_its_air():
    """Backend and source sim at 15 m/s: the air wanders beyond the 0.05 m/s band (1 % here),
    the reading says so, and at_setpoint still follows the fan, as a drive's would."""
    gusty = WindUnsteadiness(0.01, seed=3)
    c = TunnelController('sim', 'sim', SimTunnel(0, 0.2, 0.05, unsteadiness=gusty),
                         TunnelLimits(15.0), AirState(293.15, 101325.0, 10.0), Watchdog(0.0), 0.05)
    assert c.set_wind_speed(0, 15.0)[0]
    assert not c.tick(int(0.1 * NS)).at_setpoint                       # spinning up
    ticks = [c.tick(int((5 + k) * NS)) for k in range(0, 3600, 10)]
    assert max(abs(r.wind_speed_mps - 15.0) for r in ticks) > 0.05
    assert all(r.at_setpoint for r in ticks)


def test_max_wind_speed_applies_at_once_and_refuses_below_the_setpoint():
    c = sim_controller()
    assert c.set_wind_speed(0, 4.0)[0]
    ok, why = c.set_max_wind_speed(3.0)
    assert not ok and '4 m/s' in why and c.limits.max_wind_speed_mps == 6.0
    assert c.set_wind_speed(0, 2.0)[0]
    assert c.set_max_wind_speed(3.0)[0]
    ok, why = c.set_wind_speed(0, 3.5)
    assert not ok and 'max_wind_speed_mps = 3.0' in why


def test_operator_source_needs_a_confirmed_value():
    c = TunnelController('manual', 'operator', ManualTunnel(), TunnelLimits(6.0),
                         AirState(293.15, 101325.0, 10.0), Watchdog(0.0), 0.05)
    ok, msg = c.set_wind_speed(0, 3.0)
    assert ok and '/tunnel/confirm' in msg and 'confirm_wind_speed' in msg
    r = c.tick(1)
    assert math.isnan(r.wind_speed_mps) and not r.at_setpoint and r.waiting_for_operator
    ok, msg = c.confirm(2, 2.93)
    assert ok and '2.93' in msg
    r = c.tick(3)
    assert r.wind_speed_mps == 2.93 and r.at_setpoint and r.source == 'operator'
    assert not c.confirm(4, math.nan)[0]


def test_sim_source_only_with_the_sim_fan():
    with pytest.raises(ValueError, match='needs backend sim'):
        TunnelController('manual', 'sim', ManualTunnel(), TunnelLimits(6.0),
                         AirState(293.15, 101325.0, 10.0), Watchdog(0.0), 0.05)


def test_wind_suspender_trips_on_an_unknown_wind_speed():
    limits = Suspenders()
    base = dict(ft_status_age_s=0.1, motor_age_s=0.1, tunnel_age_s=0.1, wind_hold_mps=4.0)
    assert not [r for r in tripped(RigSnapshot(wind_speed_mps=4.0, **base), limits) if 'wind' in r]
    reasons = tripped(RigSnapshot(wind_speed_mps=math.nan, **base), limits)
    assert any(r.startswith('wind out of band') and 'no valid wind speed' in r for r in reasons)
