"""flap-sweep says what a suspended sweep waits for: every suspender's reason has its own words."""
import math

from flap_sweep.plan import Suspenders
from flap_sweep.progress_display import suspension_lines, waiting_for
from flap_sweep.suspenders import RigSnapshot, tripped

LIM = Suspenders(wind_band_mps=0.3, sensor_stale_s=3.0)
OK = RigSnapshot(ft_status_age_s=0.5, tunnel_age_s=0.1, motor_age_s=0.1, wind_speed_mps=4.0)
DEFAULT = waiting_for('something nobody knows')


def reasons(**kw):
    return tripped(RigSnapshot(**{**OK.__dict__, **kw}), LIM)


CASES = {
    'status stale': (dict(ft_status_age_s=None), '/ft/status from daq_node'),
    'status old': (dict(ft_status_age_s=3.5), '/ft/status from daq_node'),
    'daq fault': (dict(ft_ok=False, ft_message='effective rate 2000 Hz is below 50% of 9000 Hz'),
                  'back at full rate'),
    'saturated': (dict(ft_saturated=True), 'saturation fraction'),
    'motor fault': (dict(motor_mode=3, motor_fault='stall'), '/motor/reset'),
    'motor estop': (dict(motor_mode=4), 'e-stop'),
    'motor stale': (dict(motor_age_s=5.0), '/motor/state'),
    'wind band': (dict(wind_hold_mps=3.0), 'band'),
    'no tunnel': (dict(wind_hold_mps=4.0, tunnel_age_s=None), 'band'),
    'wind nan': (dict(wind_hold_mps=4.0, wind_speed_mps=math.nan), 'band'),
    'wingbeats': (dict(wingbeat_gap_s=2.0, wingbeat_period_s=0.25), '/motor/wingbeat'),
}


def test_every_suspender_reason_says_what_it_waits_for():
    for name, (kw, words) in CASES.items():
        (reason,) = reasons(**kw)
        said = waiting_for(reason)
        assert said != DEFAULT and words in said, (name, reason, said)
    assert 're-tare' in waiting_for('daq_node restarted: re-commanding the rig and re-taring')


def test_the_lines_name_the_cause_each_wait_once_and_that_it_resumes_by_itself():
    reason = '; '.join(reasons(ft_saturated=True, motor_mode=3, wind_hold_mps=1.0))
    lines = suspension_lines(reason)
    assert lines[0] == f'SUSPENDED: {reason}'
    waits = [line for line in lines if line.startswith('  waiting for ')]
    assert len(waits) == 3 and len(set(waits)) == 3
    assert 'resumes by itself' in lines[-1]
