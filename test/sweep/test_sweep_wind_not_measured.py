"""No wind measurement (wind_source pitot/speed, nothing publishing): the sweep holds, saying why."""
import math

from flap_sweep import suspenders as sus
from flap_sweep.plan import Suspenders
from flap_sweep.progress_display import suspension_lines

LIM = sus.Limits(Suspenders(), 2.0)
NAN = math.nan


def snap(**kw) -> sus.RigSnapshot:
    base = dict(ft_status_age_s=0.5, tunnel_age_s=0.1, motor_age_s=0.1, wind_speed_mps=NAN)
    return sus.RigSnapshot(**{**base, **kw})


def test_no_pitot_holds_even_a_wind_off_trial_naming_the_topic_and_what_to_do():
    (trip,) = sus.check(snap(tunnel_fault='no wind measurement yet: nothing on /rig1/tunnel/dynamic_pressure'), LIM)
    assert trip.suspender is sus.WIND_NOT_MEASURED and not trip.suspender.wind_off
    assert '/rig1/tunnel/dynamic_pressure' in trip and 'pitot.channel' in trip
    assert 'wind_source:=operator' in trip
    lines = suspension_lines(str(trip))
    assert lines[0].startswith('SUSPENDED: wind not measured') and 'waiting for the wind measurement' in lines[1]


def test_the_speed_bridge_and_a_stale_measurement_hold_too():
    fault = ("no wind measurement yet: nothing on /tunnel/measured_speed (the tunnel program's bridge, "
             'docs/rig.md)')
    (trip,) = sus.check(snap(tunnel_fault=fault), LIM)
    assert '/tunnel/measured_speed' in trip and 'bridge' in trip and '; ' not in trip
    (trip,) = sus.check(snap(tunnel_fault='wind measurement stale: last /tunnel/dynamic_pressure 3.1 s ago '
                                          '(wind_timeout_s = 2 s)'), LIM)
    assert trip.startswith('wind not measured: wind measurement stale')


def test_a_measured_wind_a_fan_fault_or_a_stale_tunnel_state_is_not_this_hold():
    assert sus.check(snap(wind_speed_mps=0.0, tunnel_fault=''), LIM) == ()
    assert sus.check(snap(tunnel_fault='drive trip: fault 28'), LIM) == ()
    assert all(t.suspender is not sus.WIND_NOT_MEASURED for t in
               sus.check(snap(tunnel_age_s=9.0, tunnel_fault='no wind measurement yet: nothing on /x'), LIM))
