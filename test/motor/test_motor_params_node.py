"""Accepted parameters take effect: a run-time limit change applies at once (and is refused if
the current motion violates it); every other parameter is read-only. Also the manual pitch arm
over DDS (/motor/confirm_pitch)."""
import math

from rosproc import NodeProcess, Probe, wait_for

from flap_common.ros import qos
from flap_msgs.msg import WingState
from flap_msgs.srv import SetPitch, SetWingbeat
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_srvs.srv import Trigger


def set_param(probe, name, value):
    if isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    resp = probe.call(SetParameters, '/motor_node/set_parameters',
                      SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    return resp.results[0]


def test_limits_apply_at_once_others_are_read_only_and_manual_pitch():
    params = {'backend': 'sim', 'pitch_backend': 'manual', 'watchdog_timeout_s': 0.0,
              'acceleration_hzps': 10.0, 'pitch_settle_s': 0.0}
    with NodeProcess('flap_motor', 'motor_node', params) as node, Probe('params_probe') as probe:
        states = probe.collect(WingState, '/motor/state', qos.STATE)
        wait_for(lambda: states, 60, '/motor/state')
        wing = lambda f: probe.call(SetWingbeat, '/motor/set_wingbeat',  # noqa: E731
                                    SetWingbeat.Request(frequency_hz=f))
        assert wing(3.0).success
        wait_for(lambda: states[-1].mode == WingState.RUNNING, 60, 'RUNNING at 3 Hz')
        # refused while the wings run faster than the new limit; the old limit still holds
        r = set_param(probe, 'max_frequency_hz', 2.0)
        assert not r.successful and '3.000 Hz' in r.reason and 'max_frequency_hz' in r.reason
        assert wing(4.0).success, 'a refused change left the old limit (5 Hz) in force'
        assert wing(0.0).success
        wait_for(lambda: states[-1].mode == WingState.IDLE, 60, 'IDLE')
        # accepted at rest, and in force at once
        r = set_param(probe, 'max_frequency_hz', 2.0)
        assert r.successful, r.reason
        resp = wing(3.0)
        assert not resp.success and 'max_frequency_hz = 2.0' in resp.message
        assert wing(1.5).success
        assert wing(0.0).success
        # start-time parameters are read-only
        for name, value in (('backend', 'galil'), ('kinematics', 'sinusoid'),
                            ('state_rate_hz', 200.0), ('pitch_settle_s', 1.0)):
            r = set_param(probe, name, value)
            assert not r.successful and 'read-only' in r.reason.lower(), (name, r.reason)

        # manual pitch arm: the angle is the operator's confirmation, never the setpoint
        pitch = lambda deg: probe.call(SetPitch, '/motor/set_pitch',  # noqa: E731
                                       SetPitch.Request(pitch_rad=math.radians(deg)))
        confirm = lambda: probe.call(Trigger, '/motor/confirm_pitch', Trigger.Request())  # noqa: E731
        assert not confirm().success, 'nothing to confirm yet'
        assert pitch(10.0).success
        wait_for(lambda: 'MOVE THE PITCH ARM by hand to 10.00 deg' in node.log(), 60, 'the prompt')
        wait_for(lambda: abs(math.degrees(states[-1].pitch_setpoint_rad) - 10) < 1e-9, 60,
                 'the setpoint published')
        assert math.isnan(states[-1].pitch_rad) and not states[-1].at_setpoint
        # a pitch limit the current setpoint violates is refused
        r = set_param(probe, 'pitch_max_deg', 5.0)
        assert not r.successful and 'pitch' in r.reason
        resp = confirm()
        assert resp.success, resp.message
        wait_for(lambda: abs(math.degrees(states[-1].pitch_rad) - 10) < 1e-9, 60,
                 'the confirmed angle')
        wait_for(lambda: states[-1].at_setpoint, 60, 'at setpoint once confirmed')
        assert pitch(0.0).success
        assert confirm().success
        r = set_param(probe, 'pitch_max_deg', 5.0)
        assert r.successful, r.reason
        resp = pitch(10.0)
        assert not resp.success and 'pitch_max_deg' in resp.message
