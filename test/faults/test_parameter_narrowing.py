"""Over the network, set_parameters may narrow the motor's and the tunnel's limits, never widen
them past the start-up values (issue 24: a host on the subnet could set pitch_max_deg to 45)."""
import pytest

from rosproc import NodeProcess, Probe

pytest.importorskip('flap_msgs.msg')
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402


def set_param(probe, node, name, value):
    pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    resp = probe.call(SetParameters, f'/{node}/set_parameters',
                      SetParameters.Request(parameters=[Parameter(name=name, value=pv)]), timeout=60)
    return resp.results[0]


def test_the_motor_limits_only_narrow(tmp_path):
    with NodeProcess('flap_motor', 'motor_node', {}, log_dir=tmp_path) as node, Probe('stranger') as probe:
        r = set_param(probe, 'motor_node', 'pitch_max_deg', 45.0)
        assert not r.successful and 'start-up value 16' in r.reason, r.reason
        r = set_param(probe, 'motor_node', 'pitch_min_deg', -45.0)
        assert not r.successful and 'start-up value -16' in r.reason, r.reason
        r = set_param(probe, 'motor_node', 'pitch_max_deg', 10.0)
        assert r.successful, r.reason
        r = set_param(probe, 'motor_node', 'pitch_max_deg', 16.0)     # back to the start-up value
        assert r.successful, r.reason
        r = set_param(probe, 'motor_node', 'max_frequency_hz', 5.0)
        assert r.successful, r.reason
        r = set_param(probe, 'motor_node', 'estop_deceleration_hzps', 1.0)
        assert not r.successful and 'below its start-up value' in r.reason
        assert node.alive()


def test_the_wind_limit_only_narrows(tmp_path):
    with NodeProcess('flap_motor', 'tunnel_node', {'max_wind_speed_mps': 3.0}, log_dir=tmp_path) as node, \
            Probe('stranger') as probe:
        r = set_param(probe, 'tunnel_node', 'max_wind_speed_mps', 5.0)
        assert not r.successful and 'start-up value 3' in r.reason, r.reason
        r = set_param(probe, 'tunnel_node', 'max_wind_speed_mps', 2.0)
        assert r.successful, r.reason
        assert node.alive()
