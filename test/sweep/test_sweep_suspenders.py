"""Suspender rules on rig snapshots."""
from flap_sweep.plan import Suspenders
from flap_sweep.suspenders import RigSnapshot, tripped

LIM = Suspenders(wind_band_mps=0.3, sensor_stale_s=3.0)
OK = RigSnapshot(ft_status_age_s=0.5, tunnel_age_s=0.1, motor_age_s=0.1, wind_speed_mps=4.0)


def test_all_clear():
    assert tripped(OK, LIM) == ()
    assert tripped(RigSnapshot(**{**OK.__dict__, 'wind_hold_mps': 4.2}), LIM) == ()


def reasons(**kw):
    return tripped(RigSnapshot(**{**OK.__dict__, **kw}), LIM)


def test_each_condition_names_itself():
    assert reasons(ft_status_age_s=None)[0].startswith('sensor stale')
    assert reasons(ft_status_age_s=3.5)[0].startswith('sensor stale')
    assert 'overload' in reasons(ft_ok=False, ft_message='overload')[0]
    assert reasons(ft_saturated=True)[0].startswith('sensor saturated')
    assert reasons(motor_mode=3, motor_fault='stall')[0] == 'motor FAULT: stall (clear it with /motor/reset)'
    assert reasons(motor_mode=4)[0].startswith('motor ESTOP')
    assert reasons(motor_age_s=5.0)[0].startswith('motor state stale')
    assert reasons(wind_hold_mps=3.0)[0].startswith('wind out of band: 4.00 m/s')
    assert reasons(wind_hold_mps=4.0, tunnel_age_s=None)[0].startswith('wind out of band')
    # no measurement: the tunnel's own words say which (issue 22: flap-sweep says why)
    why = reasons(wind_hold_mps=4.0, wind_speed_mps=float('nan'),
                  tunnel_fault='nothing on /tunnel/measured_speed for 2 s')[0]
    assert why.startswith('wind out of band') and 'nothing on /tunnel/measured_speed' in why
    assert reasons(wingbeat_gap_s=2.0, wingbeat_period_s=0.25)[0].startswith('wingbeats stopped')
    assert reasons(wingbeat_gap_s=0.5, wingbeat_period_s=0.25) == ()
    assert len(reasons(ft_saturated=True, motor_mode=3, wind_hold_mps=1.0)) == 3
